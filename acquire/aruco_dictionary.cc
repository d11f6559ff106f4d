#include "acquire/aruco_dictionary.h"

#include <iterator>
#include <opencv2/aruco/dictionary.hpp>

#include "calib/board.h"

namespace raycal {

// calib lists the names in the order of OpenCV's enum, from 0: a name's index is its id.
static_assert(std::size(kArucoDictionaries) == cv::aruco::DICT_APRILTAG_36h11 + 1);

bool ArucoDictionaryId(const std::string& name, int* id, std::string* error) {
  for (int i = 0; i < static_cast<int>(std::size(kArucoDictionaries)); ++i) {
    if (name == kArucoDictionaries[i].name) {
      *id = i;
      return true;
    }
  }
  *error =
      "unknown aruco dictionary '" + name +
      "' (use one of DICT_4X4_50 ... DICT_7X7_1000, DICT_ARUCO_ORIGINAL, DICT_APRILTAG_16h5 ... "
      "DICT_APRILTAG_36h11)";
  return false;
}

}  // namespace raycal
