// Checkerboards only partly in view (checkerboard_detector.cc): numbered from the board edges and
// the colour of the squares the image shows, or refused when that numbering is not unique.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "acquire/detect/grid_orientation.h"
#include "acquire/detect/grower.h"
#include "acquire/detector.h"
#include "acquire/render/ground_truth.h"
#include "acquire/render/renderer.h"
#include "calib/synthetic/analytic_camera.h"
#include "calib/synthetic/synthetic_rig.h"

namespace raycal {
namespace {

// A board and one of the synthetic rig's cameras (calib/synthetic/analytic_camera.h), 640 x 480.
struct Rig {
  Board board;
  std::unique_ptr<AnalyticCamera> camera;
};

Rig MakeRig(const std::string& camera_name, const std::string& board_spec) {
  Rig rig;
  std::string error;
  EXPECT_TRUE(ParseBoardSpec(board_spec, &rig.board, &error)) << error;
  rig.camera = MakeAnalyticCamera(camera_name, 0, 0, &error);
  EXPECT_TRUE(rig.camera) << error;
  return rig;
}

// The board facing the camera from `distance` (metres), turned by `roll` about the optical axis,
// with the board point `anchor` (in squares: col, row) on the ray of `pixel`.
Eigen::Isometry3d PoseThrough(const AnalyticCamera& camera, const Board& board,
                              const Eigen::Vector2d& anchor, const Eigen::Vector2d& pixel,
                              double distance, double roll) {
  Ray ray;
  EXPECT_TRUE(camera.Unproject(pixel, &ray));
  Eigen::Isometry3d cam_from_board = Eigen::Isometry3d::Identity();
  cam_from_board.linear() = Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d anchor_in_board(anchor.x() * board.square_m, anchor.y() * board.square_m,
                                        0.0);
  cam_from_board.translation() = ray.origin + distance * ray.direction.normalized() -
                                 cam_from_board.linear() * anchor_in_board;
  return cam_from_board;
}

// Two supersamples per pixel and axis, no blur or noise (as detector_test.cc's fast renders).
cv::Mat Render(const AnalyticCamera& camera, const Board& board,
               const Eigen::Isometry3d& cam_from_board) {
  RenderOptions options;
  options.supersample = 2;
  options.blur_sigma_px = 0.0;
  options.noise_sigma = 0.0;
  std::string error;
  const auto renderer = BoardRenderer::Create(camera, board, options, &error);
  EXPECT_TRUE(renderer) << error;
  return renderer ? renderer->Render(cam_from_board, 0) : cv::Mat();
}

Detection Detect(const Board& board, const cv::Mat& image) {
  std::string error;
  auto detector = MakeDetector(board, {}, &error);
  EXPECT_TRUE(detector) << error;
  Detection detection;
  EXPECT_TRUE(detector->Detect(image, &detection, &error)) << error;
  return detection;
}

GroundTruthFrame Truth(const AnalyticCamera& camera, const Board& board,
                       const Eigen::Isometry3d& cam_from_board) {
  SyntheticView view;
  view.cam_from_board = cam_from_board;
  return MakeGroundTruthFrame(camera, board, view);
}

// Board points the image shows, checking that the view was set up as the test means it: none of
// them within `margin_px` of the image border (a corner cut by the border cannot be detected) and
// at least one point out of view.
int VisiblePoints(const GroundTruthFrame& truth, int width, int height, double margin_px) {
  int visible = 0;
  for (const GroundTruthPoint& p : truth.points) {
    if (!p.visible) continue;
    ++visible;
    EXPECT_TRUE(p.pixel.x() > margin_px && p.pixel.y() > margin_px &&
                p.pixel.x() < width - 1 - margin_px && p.pixel.y() < height - 1 - margin_px)
        << "point " << p.id << " at " << p.pixel.transpose() << " is too near the border";
  }
  EXPECT_LT(visible, static_cast<int>(truth.points.size())) << "the whole board is in view";
  return visible;
}

void ExpectEveryVisibleCornerWithItsId(const Board& board, const GroundTruthFrame& truth,
                                       const Detection& detection, int visible) {
  EXPECT_EQ(static_cast<int>(detection.points.size()), visible);
  const DetectionScore score = ScoreDetection(board, truth, detection);
  EXPECT_EQ(score.unseen, 0);
  // A point numbered one row or column off is a square (40 px and more here) away.
  for (size_t k = 0; k < score.errors_px.size(); ++k)
    EXPECT_LT(score.errors_px[k], 0.5) << "point " << detection.points[k].point_id;
}

// Cut by the image border on one side, the three other board edges in view, in every direction
// and turned by 180 degrees: along the cut axis the seen edge (and the colour of the squares
// beside it) fixes the numbering.
TEST(PartialCheckerboard, BoardCutByTheImageBorderOnOneSideIsNumbered) {
  const Rig rig = MakeRig("pinhole", "checkerboard:9x6:0.04");
  const Board& board = rig.board;
  const AnalyticCamera& camera = *rig.camera;
  const struct {
    const char* name;
    Eigen::Vector2d anchor, pixel;  // board (col, row) in squares, on the ray of this pixel
    double roll;
  } cases[] = {
      {"right border cuts columns 6 to 8", {5.5, 2.5}, {639.0, 240.0}, 0.0},
      {"bottom border cuts rows 4 and 5", {4.0, 3.5}, {320.0, 479.0}, 0.05},
      {"turned by 180 degrees, left border cuts columns 6 to 8", {5.5, 2.5}, {0.0, 240.0}, M_PI},
      {"turned by 180 degrees, top border cuts rows 3 to 5", {4.0, 2.5}, {320.0, 0.0}, M_PI - 0.05},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    const Eigen::Isometry3d pose = PoseThrough(camera, board, c.anchor, c.pixel, 0.5, c.roll);
    const GroundTruthFrame truth = Truth(camera, board, pose);
    const int visible = VisiblePoints(truth, camera.Width(), camera.Height(), 5.0);
    ExpectEveryVisibleCornerWithItsId(board, truth, Detect(board, Render(camera, board, pose)),
                                      visible);
  }
}

// The board upright (columns along the image's v axis, turned by `roll`) with its columns 1 to 7
// in view: column 0, and the end of the squares beyond column 7, out of view at the top and
// bottom; its row edges in view.
Eigen::Isometry3d ColumnsOneToSevenInView(const AnalyticCamera& camera, const Board& board,
                                          double roll, GroundTruthFrame* truth) {
  const Eigen::Isometry3d pose = PoseThrough(camera, board, {4.0, 2.5}, {320.0, 240.0}, 0.29, roll);
  *truth = Truth(camera, board, pose);
  EXPECT_EQ(VisiblePoints(*truth, camera.Width(), camera.Height(), 5.0), 7 * board.PointRows())
      << "columns 1 to 7 should be in view";
  return pose;
}

// Columns cut at both ends: seven of the eight in view, no column edge seen. Only the colour of the
// squares (the board's first square is black) tells columns 1 to 7 from 0 to 6: with eight
// columns and six rows no mirror of the board turns the colours round.
TEST(PartialCheckerboard, ColourOfTheSquaresPlacesABoardCutOnTwoSides) {
  const Rig rig = MakeRig("pinhole", "checkerboard:8x6:0.04");
  for (const double roll : {M_PI / 2, -M_PI / 2}) {
    SCOPED_TRACE(roll);
    GroundTruthFrame truth;
    const Eigen::Isometry3d pose = ColumnsOneToSevenInView(*rig.camera, rig.board, roll, &truth);
    const Detection detection = Detect(rig.board, Render(*rig.camera, rig.board, pose));
    ExpectEveryVisibleCornerWithItsId(rig.board, truth, detection, 42);
  }
}

// The same view of a board of nine columns: columns 1 to 7 look like columns 0 to 6 or 2 to 8 seen
// in a mirror (with nine columns a mirror turns the colours round), so the board is not detected.
TEST(PartialCheckerboard, BoardCutOnTwoOppositeSidesIsRefused) {
  const Rig rig = MakeRig("pinhole", "checkerboard:9x6:0.04");
  const Board& board = rig.board;
  GroundTruthFrame truth;
  const Eigen::Isometry3d pose = ColumnsOneToSevenInView(*rig.camera, board, M_PI / 2, &truth);
  const cv::Mat image = Render(*rig.camera, board, pose);

  const Lattice lattice = GrowLattice(FindSaddlePoints(image), 11, board.NumPoints());
  ASSERT_EQ(lattice.size(), 42u);
  const LatticeEvidence evidence = ExamineCheckerboardLattice(image, lattice);
  // The row edges are seen, the cut sides are not: the lattice runs 7 one way and 6 the other.
  const bool i_runs_along_columns =
      std::count_if(lattice.begin(), lattice.end(), [&](const auto& p) {
        return p.first.second == lattice.begin()->first.second;
      }) == 7;
  for (int side = 0; side < 4; ++side) {
    const bool along_i = side < 2;
    EXPECT_EQ(evidence.board_edge[side], along_i != i_runs_along_columns) << "side " << side;
  }
  EXPECT_NE(evidence.black_parity, -1);
  Detection detection;
  EXPECT_FALSE(PartialLatticeToDetection(board, lattice, evidence, &detection));
  EXPECT_FALSE(Detect(board, image).found());
}

// Boards cut by a fisheye's image circle: the views of `raycal eval-detect`'s fisheye plan (the
// synthetic rig's defaults) that show part of the board, 4 of 20. Before partial boards, 3 of them
// were not found here (and none of them at eval-detect's 6 x 6 supersamples).
TEST(PartialCheckerboard, BoardsCutByAFisheyeImageCircleAreNumbered) {
  const Rig rig = MakeRig("fisheye", "checkerboard:9x6:0.04");
  std::vector<SyntheticView> views;
  std::string error;
  ASSERT_TRUE(MakeSyntheticViews(*rig.camera, rig.board, SyntheticRigOptions(), &views, &error))
      << error;
  int partial_views = 0;
  for (size_t i = 0; i < views.size(); ++i) {
    const GroundTruthFrame truth = MakeGroundTruthFrame(*rig.camera, rig.board, views[i]);
    if (std::all_of(truth.points.begin(), truth.points.end(),
                    [](const GroundTruthPoint& p) { return p.visible; }))
      continue;
    ++partial_views;
    SCOPED_TRACE("view " + std::to_string(i));
    const Detection detection =
        Detect(rig.board, Render(*rig.camera, rig.board, views[i].cam_from_board));
    EXPECT_GT(detection.points.size(), 40u);
    const DetectionScore score = ScoreDetection(rig.board, truth, detection);
    EXPECT_EQ(score.unseen, 0);
    for (size_t k = 0; k < score.errors_px.size(); ++k)
      EXPECT_LT(score.errors_px[k], 0.5) << "point " << detection.points[k].point_id;
  }
  EXPECT_EQ(partial_views, 4);
}

// A full board: the partial numbering sees its four edges and agrees with the full one.
TEST(PartialCheckerboard, FullBoardIsUnchanged) {
  const Rig rig = MakeRig("pinhole", "checkerboard:9x6:0.04");
  const Board& board = rig.board;
  const AnalyticCamera& camera = *rig.camera;
  const Eigen::Isometry3d pose = PoseThrough(camera, board, {4.0, 2.5}, {320.0, 240.0}, 0.6, 0.15);
  const cv::Mat image = Render(camera, board, pose);
  const Lattice lattice = GrowLattice(FindSaddlePoints(image), 11, board.NumPoints());
  Detection full, partial;
  ASSERT_TRUE(LatticeToDetection(board, lattice, &full));
  const LatticeEvidence evidence = ExamineCheckerboardLattice(image, lattice);
  for (int side = 0; side < 4; ++side) EXPECT_TRUE(evidence.board_edge[side]) << "side " << side;
  ASSERT_TRUE(PartialLatticeToDetection(board, lattice, evidence, &partial));
  ASSERT_EQ(partial.points.size(), full.points.size());
  for (size_t k = 0; k < full.points.size(); ++k) {
    EXPECT_EQ(partial.points[k].point_id, full.points[k].point_id);
    EXPECT_EQ(partial.points[k].pixel, full.points[k].pixel);
  }
  const Detection detected = Detect(board, image);
  ASSERT_EQ(detected.points.size(), 54u);
  const DetectionScore score = ScoreDetection(board, Truth(camera, board, pose), detected);
  EXPECT_LT(*std::max_element(score.errors_px.begin(), score.errors_px.end()), 0.5);
}

// A lattice of every second row or column of a board (OpenCV's sector detector fits a SPEC
// smaller than the board seen so, on real images) shows X-junctions between its points.
TEST(PartialCheckerboard, LatticeSkippingRowsOrColumnsShowsCornersBetween) {
  const Rig rig = MakeRig("pinhole", "checkerboard:9x6:0.04");
  const Eigen::Isometry3d pose =
      PoseThrough(*rig.camera, rig.board, {4.0, 2.5}, {320.0, 240.0}, 0.6, 0.15);
  const cv::Mat image = Render(*rig.camera, rig.board, pose);
  const Lattice lattice = GrowLattice(FindSaddlePoints(image), 11, rig.board.NumPoints());
  ASSERT_EQ(static_cast<int>(lattice.size()), rig.board.NumPoints());
  EXPECT_FALSE(ExamineCheckerboardLattice(image, lattice).corners_between);
  const std::array<int, 4> extent = LatticeExtent(lattice);
  for (const bool skip_i : {true, false}) {
    Lattice skipping;
    for (const auto& [ij, pixel] : lattice) {
      const int i = ij.first - extent[0], j = ij.second - extent[2];
      if ((skip_i ? i : j) % 2 == 0)
        skipping[skip_i ? std::pair{i / 2, j} : std::pair{i, j / 2}] = pixel;
    }
    EXPECT_TRUE(ExamineCheckerboardLattice(image, skipping).corners_between) << skip_i;
  }
}

}  // namespace
}  // namespace raycal
