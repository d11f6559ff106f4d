#include "calib/board.h"

#include <gtest/gtest.h>

namespace raycal {
namespace {

TEST(Board, ParsesCheckerboardAndNumbersRowMajor) {
  Board board;
  std::string error;
  ASSERT_TRUE(ParseBoardSpec("checkerboard:9x6:0.025", &board, &error)) << error;
  EXPECT_EQ(board.kind, BoardKind::kCheckerboard);
  EXPECT_EQ(board.NumPoints(), 54);
  EXPECT_TRUE(board.PointInBoard(10).isApprox(Eigen::Vector2d(0.025, 0.025)));
  EXPECT_TRUE(board.PointInBoard(53).isApprox(Eigen::Vector2d(8 * 0.025, 5 * 0.025)));
  EXPECT_NEAR(board.Diameter(), std::hypot(8 * 0.025, 5 * 0.025), 1e-12);
  EXPECT_EQ(board.ToSpec(), "checkerboard:9x6:0.025");
}

TEST(Board, AsymmetricCirclesFollowOpenCvLayout) {
  Board board;
  std::string error;
  ASSERT_TRUE(ParseBoardSpec("acircles:4x11:0.02", &board, &error)) << error;
  EXPECT_TRUE(board.PointInBoard(0).isApprox(Eigen::Vector2d(0.0, 0.0)));
  EXPECT_TRUE(board.PointInBoard(4).isApprox(Eigen::Vector2d(0.02, 0.02)));
  EXPECT_TRUE(board.PointInBoard(5).isApprox(Eigen::Vector2d(0.06, 0.02)));
}

TEST(Board, CharucoHasInnerCorners) {
  Board board;
  std::string error;
  ASSERT_TRUE(ParseBoardSpec("charuco:5x7:0.04:0.02:DICT_6X6_250", &board, &error)) << error;
  EXPECT_EQ(board.NumPoints(), 4 * 6);
  EXPECT_TRUE(board.PointInBoard(0).isApprox(Eigen::Vector2d(0.04, 0.04)));
  EXPECT_EQ(board.ToSpec(), "charuco:5x7:0.04:0.02:DICT_6X6_250");
}

TEST(Board, RejectsBadSpecsWithAReason) {
  Board board;
  std::string error;
  for (const char* bad : {"", "checkerboard", "checkerboard:9x6", "checkerboard:9by6:0.02",
                          "checkerboard:1x6:0.02", "checkerboard:9x6:-1", "hexagons:9x6:0.02",
                          "charuco:5x7:0.04:0.05:DICT_6X6_250", "charuco:5x7:0.04:0.02:six"}) {
    error.clear();
    EXPECT_FALSE(ParseBoardSpec(bad, &board, &error)) << bad;
    EXPECT_FALSE(error.empty()) << bad;
  }
}

}  // namespace
}  // namespace raycal
