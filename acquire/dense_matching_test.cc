#include "acquire/dense_matching.h"

#include <gtest/gtest.h>

namespace raycal {
namespace {

TEST(DenseMatching, PixelLatticeIsCentredAndInsideTheImage) {
  const std::vector<Eigen::Vector2d> pixels = PixelLattice(100, 50, 20.0);
  ASSERT_EQ(pixels.size(), 5u * 3u);
  EXPECT_DOUBLE_EQ(pixels.front().x(), 9.5);   // (99 - 80) / 2
  EXPECT_DOUBLE_EQ(pixels.front().y(), 4.5);   // (49 - 40) / 2
  EXPECT_DOUBLE_EQ(pixels.back().x(), 89.5);
  EXPECT_TRUE(PixelLattice(100, 50, 0.0).empty());
}

TEST(DenseMatching, InterpolatedMatchesFollowTheBoardHomography) {
  Board board;
  std::string error;
  ASSERT_TRUE(ParseBoardSpec("checkerboard:5x4:0.03", &board, &error)) << error;
  // A perspective view: pixel ~ image_from_board * (x, y, 1).
  Eigen::Matrix3d image_from_board;
  image_from_board << 4000, 300, 100, -200, 3800, 80, 0.8, 0.5, 1.0;
  auto project = [&](const Eigen::Vector2d& x) {
    const Eigen::Vector3d p = image_from_board * Eigen::Vector3d(x.x(), x.y(), 1.0);
    return Eigen::Vector2d(p.head<2>() / p.z());
  };
  Detection detection;
  for (int id = 0; id < board.NumPoints(); ++id) detection.points.push_back({id, project(board.PointInBoard(id))});
  const std::vector<Eigen::Vector2d> pixels = PixelLattice(640, 480, 7.0);
  const ImageMatches matches = DenseMatches(board, detection, pixels, "view");
  EXPECT_EQ(matches.name, "view");
  int grid = 0, interpolated = 0;
  for (const Match& m : matches.matches) {
    if (m.point_id >= 0) {
      ++grid;
      EXPECT_EQ(m.x_in_board, board.PointInBoard(m.point_id));
    } else {
      ++interpolated;
      EXPECT_LT((project(m.x_in_board) - m.pixel).norm(), 1e-6);
    }
  }
  EXPECT_EQ(grid, board.NumPoints());
  EXPECT_GT(interpolated, 100);
  EXPECT_LT(interpolated, static_cast<int>(pixels.size()));  // pixels off the board are left out

  DenseMatchingOptions only_dense;
  only_dense.include_grid_points = false;
  const ImageMatches dense = DenseMatches(board, detection, pixels, "view", only_dense);
  EXPECT_EQ(static_cast<int>(dense.matches.size()), interpolated);
}

}  // namespace
}  // namespace raycal
