// OpenCV's predefined ArUco dictionaries for the `DICT` names of a ChArUco board SPEC (calib's
// kArucoDictionaries, calib/board.h), shared by the ChArUco detector and the renderer so both
// accept the same names.
#ifndef RAYCAL_ACQUIRE_ARUCO_DICTIONARY_H_
#define RAYCAL_ACQUIRE_ARUCO_DICTIONARY_H_

#include <string>

namespace raycal {

// The cv::aruco::PREDEFINED_DICTIONARY_NAME value of `name` ("DICT_6X6_250", ...: the enum's own
// spelling, case-sensitive), for cv::aruco::getPredefinedDictionary. Returns false and a
// sentence naming the dictionary and the valid names in *error for any other name.
[[nodiscard]] bool ArucoDictionaryId(const std::string& name, int* id, std::string* error);

}  // namespace raycal

#endif  // RAYCAL_ACQUIRE_ARUCO_DICTIONARY_H_
