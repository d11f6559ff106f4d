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
                          "charuco:5x7:0.04:0.05:DICT_6X6_250", "charuco:5x7:0.04:0.02:six",
                          "charuco:5x7:0.04:0.02:DICT_6X6_251", "checkerboard:1001x6:0.02"}) {
    error.clear();
    EXPECT_FALSE(ParseBoardSpec(bad, &board, &error)) << bad;
    EXPECT_FALSE(error.empty()) << bad;
  }
}

TEST(Board, EveryKindHasOneDescriptorThatRoundTrips) {
  ASSERT_EQ(BoardKindSpecs().size(), 4u);
  const char* examples[] = {"checkerboard:9x6:0.025", "circles:7x5:0.03", "acircles:4x11:0.02",
                            "charuco:5x7:0.04:0.02:DICT_6X6_250"};
  for (const BoardKindSpec& kind : BoardKindSpecs()) {
    EXPECT_EQ(&KindSpec(kind.kind), &kind) << kind.name;
    Board board;
    std::string error;
    const std::string example = examples[static_cast<int>(kind.kind)];
    ASSERT_TRUE(ParseBoardSpec(example, &board, &error)) << error;
    EXPECT_EQ(board.kind, kind.kind) << example;
    EXPECT_EQ(board.ToSpec(), example);
    // The SPEC's form starts with the kind's name, and the usage lists every form.
    EXPECT_EQ(kind.form.substr(0, kind.name.size()), kind.name);
    EXPECT_FALSE(ParseBoardSpec("hexagons:9x6:0.02", &board, &error));
    EXPECT_NE(error.find(kind.form), std::string::npos) << error;
  }
}

// Each kind refuses sizes below its smallest, naming the smallest board that works; that board
// parses (acquire/detect/detector_test.cc detects it on a render).
TEST(Board, RefusesBoardsTooSmallToDetectNamingTheSmallest) {
  struct Case {
    const char* spec;
    const char* smallest;
  };
  for (const Case& c :
       {Case{"checkerboard:2x2:0.03", "checkerboard:3x3:0.03"},
        Case{"checkerboard:3x2:0.03", "checkerboard:3x3:0.03"},
        Case{"checkerboard:2x3:0.03", "checkerboard:3x3:0.03"},
        Case{"checkerboard:1x6:0.02", "checkerboard:3x3:0.02"},
        Case{"circles:2x2:0.03", "circles:3x3:0.03"}, Case{"circles:2x5:0.03", "circles:3x3:0.03"},
        Case{"acircles:2x11:0.02", "acircles:3x3:0.02"},
        Case{"charuco:2x7:0.04:0.02:DICT_6X6_250", "charuco:3x3:0.04:0.02:DICT_6X6_250"}}) {
    Board board;
    std::string error;
    EXPECT_FALSE(ParseBoardSpec(c.spec, &board, &error)) << c.spec;
    EXPECT_NE(error.find(c.spec), std::string::npos) << error;
    EXPECT_NE(error.find("e.g. " + std::string(c.smallest)), std::string::npos) << error;
    EXPECT_TRUE(ParseBoardSpec(c.smallest, &board, &error)) << error;
  }
}

TEST(Board, RefusesAChArUcoBoardWithMoreMarkersThanItsDictionary) {
  Board board;
  std::string error;
  // 500 x 700 squares carry 175000 markers; DICT_4X4_50 has 50.
  ASSERT_FALSE(ParseBoardSpec("charuco:500x700:0.04:0.02:DICT_4X4_50", &board, &error));
  EXPECT_NE(error.find("needs 175000 markers"), std::string::npos) << error;
  EXPECT_NE(error.find("DICT_4X4_50 has 50"), std::string::npos) << error;
  // 10 x 10 squares need exactly the 50 markers; 11 x 10 need 55.
  EXPECT_TRUE(ParseBoardSpec("charuco:10x10:0.04:0.02:DICT_4X4_50", &board, &error)) << error;
  EXPECT_FALSE(ParseBoardSpec("charuco:11x10:0.04:0.02:DICT_4X4_50", &board, &error));
  EXPECT_NE(error.find("needs 55 markers"), std::string::npos) << error;
  EXPECT_TRUE(ParseBoardSpec("charuco:11x10:0.04:0.02:DICT_4X4_100", &board, &error)) << error;
}

}  // namespace
}  // namespace raycal
