#include "calib/board_interpolation.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <functional>
#include <string>

namespace raycal {
namespace {

using Projection = std::function<Eigen::Vector2d(const Eigen::Vector3d& x_in_cam)>;

Board MakeBoard(const std::string& spec) {
  Board board;
  std::string error;
  EXPECT_TRUE(ParseBoardSpec(spec, &board, &error)) << error;
  return board;
}

Eigen::Vector3d OnBoard(const Eigen::Vector2d& x_in_board) {
  return {x_in_board.x(), x_in_board.y(), 0.0};
}

// A board 0.5 m in front of the camera, tilted about both image axes.
Eigen::Isometry3d TiltedPose(const Board& board) {
  Eigen::Isometry3d cam_from_board = Eigen::Isometry3d::Identity();
  cam_from_board.linear() = (Eigen::AngleAxisd(0.35, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(-0.25, Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  const Eigen::Vector2d middle =
      0.5 * (board.PointInBoard(0) + board.PointInBoard(board.NumPoints() - 1));
  cam_from_board.translation() =
      Eigen::Vector3d(0.0, 0.0, 0.5) - cam_from_board.linear() * OnBoard(middle);
  return cam_from_board;
}

Eigen::Vector2d Pinhole(const Eigen::Vector3d& x_in_cam) {
  return Eigen::Vector2d(800.0 * x_in_cam.x() / x_in_cam.z() + 640.0,
                         800.0 * x_in_cam.y() / x_in_cam.z() + 512.0);
}

// Equidistant fisheye, 300 px per radian: strong distortion across the board.
Eigen::Vector2d Fisheye(const Eigen::Vector3d& x_in_cam) {
  const double r = x_in_cam.head<2>().norm();
  const double theta = std::atan2(r, x_in_cam.z());
  const Eigen::Vector2d direction =
      r > 0 ? Eigen::Vector2d(x_in_cam.head<2>() / r) : Eigen::Vector2d::Zero();
  return Eigen::Vector2d(640.0, 512.0) + 300.0 * theta * direction;
}

ImageMatches Detect(const Board& board, const Eigen::Isometry3d& cam_from_board,
                    const Projection& project) {
  ImageMatches image;
  image.name = "synthetic";
  for (int id = 0; id < board.NumPoints(); ++id) {
    const Eigen::Vector2d x_in_board = board.PointInBoard(id);
    image.matches.push_back({project(cam_from_board * OnBoard(x_in_board)), x_in_board, id});
  }
  return image;
}

// RMS error (metres) of the interpolated board coordinates at the images of a dense lattice of
// board points strictly inside the board; *outside counts lattice points the interpolator refused.
double InterpolationRms(const Board& board, const Eigen::Isometry3d& cam_from_board,
                        const Projection& project, const BoardInterpolator& interpolator,
                        int* outside) {
  const Eigen::Vector2d lo = board.PointInBoard(0), hi = board.PointInBoard(board.NumPoints() - 1);
  double sum = 0.0;
  int n = 0;
  *outside = 0;
  constexpr int kSteps = 60;
  for (int i = 1; i < kSteps; ++i) {
    for (int j = 1; j < kSteps; ++j) {
      const Eigen::Vector2d truth = lo + (hi - lo).cwiseProduct(Eigen::Vector2d(i, j) / kSteps);
      Eigen::Vector2d x;
      if (!interpolator.Interpolate(project(cam_from_board * OnBoard(truth)), &x)) {
        ++*outside;
        continue;
      }
      sum += (x - truth).squaredNorm();
      ++n;
    }
  }
  return n > 0 ? std::sqrt(sum / n) : INFINITY;
}

TEST(BoardInterpolation, ExactForPinholeWithoutDistortion) {
  for (const std::string spec : {"checkerboard:9x6:0.025", "acircles:4x11:0.02"}) {
    const Board board = MakeBoard(spec);
    const Eigen::Isometry3d pose = TiltedPose(board);
    const BoardInterpolator interpolator(board, Detect(board, pose, Pinhole));
    EXPECT_EQ(interpolator.NumCells(), (board.PointCols() - 1) * (board.PointRows() - 1));
    int outside = 0;
    EXPECT_LT(InterpolationRms(board, pose, Pinhole, interpolator, &outside), 1e-9) << spec;
    // The asymmetric grid's cells are parallelograms: only the checkerboard fills its bounding box.
    if (board.kind == BoardKind::kCheckerboard) {
      EXPECT_EQ(outside, 0) << spec;
    }
  }
}

TEST(BoardInterpolation, ReproducesDetectedPoints) {
  const Board board = MakeBoard("checkerboard:9x6:0.025");
  const Eigen::Isometry3d pose = TiltedPose(board);
  const ImageMatches detected = Detect(board, pose, Fisheye);
  const BoardInterpolator interpolator(board, detected);
  for (const Match& match : detected.matches) {
    Eigen::Vector2d x;
    // Corners of the board belong to a cell too; every detected point is inside some cell.
    ASSERT_TRUE(interpolator.Interpolate(match.pixel, &x)) << match.point_id;
    EXPECT_LT((x - match.x_in_board).norm(), 1e-9) << match.point_id;
  }
}

TEST(BoardInterpolation, FindsTheCellAndRefusesPixelsOutsideCells) {
  const Board board = MakeBoard("checkerboard:9x6:0.025");
  const Eigen::Isometry3d pose = TiltedPose(board);
  ImageMatches detected = Detect(board, pose, Pinhole);
  // Drop point (row 2, col 4): the four cells around it disappear.
  const int dropped = 2 * board.PointCols() + 4;
  detected.matches.erase(detected.matches.begin() + dropped);
  const BoardInterpolator interpolator(board, detected);
  EXPECT_EQ(interpolator.NumCells(), 8 * 5 - 4);

  auto pixel_of = [&](double col, double row) {
    return Pinhole(pose * Eigen::Vector3d(col * board.square_m, row * board.square_m, 0.0));
  };
  Eigen::Vector2d x;
  EXPECT_FALSE(interpolator.Interpolate(pixel_of(4.3, 2.2), &x));   // a cell touching the hole
  EXPECT_FALSE(interpolator.Interpolate(pixel_of(-0.2, 1.5), &x));  // beyond the board's edge
  EXPECT_FALSE(interpolator.Interpolate(pixel_of(9.5, 7.0), &x));
  EXPECT_FALSE(interpolator.Interpolate(Eigen::Vector2d(NAN, 3.0), &x));
  ASSERT_TRUE(interpolator.Interpolate(pixel_of(6.5, 4.25), &x));
  EXPECT_NEAR(x.x(), 6.5 * board.square_m, 1e-9);
  EXPECT_NEAR(x.y(), 4.25 * board.square_m, 1e-9);
}

TEST(BoardInterpolation, EmptyAndDegenerateDetections) {
  const Board board = MakeBoard("checkerboard:9x6:0.025");
  Eigen::Vector2d x;
  const BoardInterpolator empty(board, ImageMatches{});
  EXPECT_EQ(empty.NumCells(), 0);
  EXPECT_FALSE(empty.Interpolate(Eigen::Vector2d(10, 10), &x));
  // Every point on one pixel: no cell has an area, nothing may come out non-finite.
  ImageMatches collapsed;
  for (int id = 0; id < board.NumPoints(); ++id)
    collapsed.matches.push_back({Eigen::Vector2d(5, 5), board.PointInBoard(id), id});
  const BoardInterpolator interpolator(board, collapsed);
  if (interpolator.Interpolate(Eigen::Vector2d(5, 5), &x)) {
    EXPECT_TRUE(x.allFinite());
  }
}

}  // namespace
}  // namespace raycal
