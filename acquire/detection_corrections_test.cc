#include "acquire/detection_corrections.h"

#include <gtest/gtest.h>

#include "calib/testing/small_board.h"

namespace raycal {
namespace {

Detection FullDetection() {
  Detection detection;
  for (int id = 0; id < 6; ++id) detection.points.push_back({id, Eigen::Vector2d(id, id)});
  return detection;
}

TEST(DetectionCorrections, RejectDropAndMove) {
  DetectionCorrections corrections;
  std::string error;
  ASSERT_TRUE(ParseDetectionCorrections(R"({"version": 1, "images": {
      "a.png": {"reject": true},
      "b.png": {"drop": [1, 4], "move": {"2": [20.5, 30.25]}}}})",
                                        &corrections, &error))
      << error;
  const Board board = SmallBoard();
  Detection a = FullDetection(), b = FullDetection(), c = FullDetection();
  ASSERT_TRUE(ApplyDetectionCorrections(corrections, board, "a.png", 64, 48, &a, &error));
  EXPECT_FALSE(a.found());
  ASSERT_TRUE(ApplyDetectionCorrections(corrections, board, "b.png", 64, 48, &b, &error));
  ASSERT_EQ(b.points.size(), 4u);
  EXPECT_EQ(b.points[0].point_id, 0);
  EXPECT_EQ(b.points[1].point_id, 2);
  EXPECT_DOUBLE_EQ(b.points[1].pixel.x(), 20.5);
  EXPECT_EQ(b.points[2].point_id, 3);
  EXPECT_EQ(b.points[3].point_id, 5);
  ASSERT_TRUE(ApplyDetectionCorrections(corrections, board, "c.png", 64, 48, &c, &error));
  EXPECT_EQ(c.points.size(), 6u);
}

TEST(DetectionCorrections, MoveAddsAMissedPoint) {
  DetectionCorrections corrections;
  std::string error;
  ASSERT_TRUE(ParseDetectionCorrections(
      R"({"version": 1, "images": {"a.png": {"move": {"3": [1, 2]}}}})", &corrections, &error));
  Detection detection = FullDetection();
  detection.points.erase(detection.points.begin() + 3);
  ASSERT_TRUE(
      ApplyDetectionCorrections(corrections, SmallBoard(), "a.png", 40, 30, &detection, &error));
  ASSERT_EQ(detection.points.size(), 6u);
  EXPECT_EQ(detection.points[3].point_id, 3);
  EXPECT_DOUBLE_EQ(detection.points[3].pixel.y(), 2.0);
}

TEST(DetectionCorrections, ErrorsNameTheProblem) {
  DetectionCorrections corrections;
  std::string error;
  EXPECT_FALSE(ParseDetectionCorrections("{not json", &corrections, &error));
  EXPECT_FALSE(ParseDetectionCorrections(R"({"version": 2})", &corrections, &error));
  EXPECT_NE(error.find("version"), std::string::npos);
  EXPECT_FALSE(ParseDetectionCorrections(R"({"version": 1, "images": {"a.png": {"drop": "all"}}})",
                                         &corrections, &error));
  EXPECT_NE(error.find("a.png"), std::string::npos);
  EXPECT_FALSE(ParseDetectionCorrections(
      R"({"version": 1, "images": {"a.png": {"move": {"x": [1, 2]}}}})", &corrections, &error));
  ASSERT_TRUE(ParseDetectionCorrections(R"({"version": 1, "images": {"a.png": {"drop": [6]}}})",
                                        &corrections, &error));
  Detection detection = FullDetection();
  EXPECT_FALSE(
      ApplyDetectionCorrections(corrections, SmallBoard(), "a.png", 40, 30, &detection, &error));
  EXPECT_NE(error.find("point 6"), std::string::npos) << error;
  EXPECT_EQ(detection.points.size(), 6u);  // untouched on error
}

TEST(DetectionCorrections, AMoveOffTheImageIsRefused) {
  DetectionCorrections corrections;
  std::string error;
  ASSERT_TRUE(ParseDetectionCorrections(
      R"({"version": 1, "images": {"a.png": {"move": {"2": [-50, 12]}}}})", &corrections, &error));
  Detection detection = FullDetection();
  EXPECT_FALSE(
      ApplyDetectionCorrections(corrections, SmallBoard(), "a.png", 40, 30, &detection, &error));
  EXPECT_EQ(error,
            "the correction of image 'a.png' moves point 2 to (-50.000000, 12.000000) px, off the "
            "40x30 image");
  EXPECT_EQ(detection.points.size(), 6u);
  EXPECT_DOUBLE_EQ(detection.points[2].pixel.x(), 2.0);  // untouched on error
}

TEST(DetectionCorrections, FieldsOfTheWrongTypeOrRangeAreNamed) {
  DetectionCorrections corrections;
  std::string error;
  EXPECT_FALSE(ParseDetectionCorrections(
      R"({"version": 1, "images": {"a.png": {"move": {"3": [1e999, 2]}}}})", &corrections, &error));
  EXPECT_EQ(
      error,
      R"(images["a.png"].move["3"][0] is 1e999, a number out of range (a double holds at most about 1.8e308))");
  EXPECT_FALSE(ParseDetectionCorrections(
      R"({"version": 1, "images": {"a.png": {"move": {"3": ["u", 2]}}}})", &corrections, &error));
  EXPECT_EQ(error, R"(images["a.png"].move["3"][0] (u, pixels) is "u", expected a number)");
  EXPECT_FALSE(ParseDetectionCorrections(
      R"({"version": 1, "images": {"a.png": {"drop": [1, -2]}}})", &corrections, &error));
  EXPECT_EQ(error, R"(images["a.png"].drop[1] is -2, expected an integer from 0 to 2147483647)");
  EXPECT_FALSE(ParseDetectionCorrections(R"({"version": 1, "images": {"a.png": {"reject": 1}}})",
                                         &corrections, &error));
  EXPECT_EQ(error, R"(images["a.png"].reject is 1, expected true or false)");
  EXPECT_FALSE(ParseDetectionCorrections(R"({"version": "1"})", &corrections, &error));
  EXPECT_EQ(error, R"(version is "1", expected an integer from 0 to 2147483647)");
  EXPECT_FALSE(ReadDetectionCorrections("/dev/zero", &corrections, &error));
  EXPECT_EQ(error,
            "cannot read '/dev/zero': it is a character device, not a regular file; give the path "
            "of a file");
}

}  // namespace
}  // namespace raycal
