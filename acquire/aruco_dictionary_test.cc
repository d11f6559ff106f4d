#include "acquire/aruco_dictionary.h"

#include <gtest/gtest.h>

#include <opencv2/aruco/dictionary.hpp>

#include "calib/board.h"

namespace raycal {
namespace {

TEST(ArucoDictionary, NamesMapToOpenCvsDictionaries) {
  std::string error;
  int id = -1;
  ASSERT_TRUE(ArucoDictionaryId("DICT_6X6_250", &id, &error)) << error;
  EXPECT_EQ(id, cv::aruco::DICT_6X6_250);
  ASSERT_TRUE(ArucoDictionaryId("DICT_4X4_50", &id, &error)) << error;
  EXPECT_EQ(id, cv::aruco::DICT_4X4_50);
  ASSERT_TRUE(ArucoDictionaryId("DICT_APRILTAG_36h11", &id, &error)) << error;
  EXPECT_EQ(id, cv::aruco::DICT_APRILTAG_36h11);
  // The id reaches OpenCV's own table: 250 markers of 6 x 6 bits.
  ASSERT_TRUE(ArucoDictionaryId("DICT_6X6_250", &id, &error));
  const cv::Ptr<cv::aruco::Dictionary> dictionary = cv::aruco::getPredefinedDictionary(id);
  EXPECT_EQ(dictionary->markerSize, 6);
  EXPECT_EQ(dictionary->bytesList.rows, 250);
}

// calib's table of names and sizes (which the SPEC parser checks a board's markers against) is
// OpenCV's: every name reaches the dictionary of its size and, for DICT_NXN_*, of its bits.
TEST(ArucoDictionary, CalibsTableIsOpenCvs) {
  for (const ArucoDictionarySpec& spec : kArucoDictionaries) {
    std::string error;
    int id = -1;
    ASSERT_TRUE(ArucoDictionaryId(std::string(spec.name), &id, &error)) << error;
    const cv::Ptr<cv::aruco::Dictionary> dictionary = cv::aruco::getPredefinedDictionary(id);
    EXPECT_EQ(dictionary->bytesList.rows, spec.markers) << spec.name;
    if (spec.name.substr(0, 5) == "DICT_" && spec.name[6] == 'X') {
      EXPECT_EQ(dictionary->markerSize, spec.name[5] - '0') << spec.name;
    }
  }
  std::string error;
  int id = -1;
  ASSERT_TRUE(ArucoDictionaryId("DICT_ARUCO_ORIGINAL", &id, &error));
  EXPECT_EQ(id, cv::aruco::DICT_ARUCO_ORIGINAL);
}

TEST(ArucoDictionary, UnknownNameIsReportedWithTheValidOnes) {
  std::string error;
  int id = 7;
  for (const char* name : {"DICT_6X6_251", "dict_6x6_250", ""}) {
    EXPECT_FALSE(ArucoDictionaryId(name, &id, &error)) << name;
    EXPECT_NE(error.find("'" + std::string(name) + "'"), std::string::npos) << error;
    EXPECT_NE(error.find("DICT_4X4_50"), std::string::npos) << error;
  }
  EXPECT_EQ(id, 7) << "left alone on failure";
}

}  // namespace
}  // namespace raycal
