// Corrections by hand to detections: reject an image's detection, drop wrong points, move or add
// points. A small JSON file (format: docs/corrections.md), applied by `raycal detect` and
// `raycal calibrate --corrections FILE`:
//   {"version": 1,
//    "images": {"0003.png": {"reject": true},
//               "0007.png": {"drop": [12, 13], "move": {"20": [412.5, 233.25]}}}}
// Images are named as in the set (the frame's file, or the corners.vnl filename).
#ifndef RAYCAL_ACQUIRE_DETECTION_CORRECTIONS_H_
#define RAYCAL_ACQUIRE_DETECTION_CORRECTIONS_H_

#include <Eigen/Core>
#include <cstddef>
#include <map>
#include <string>
#include <vector>

#include "acquire/detection.h"
#include "calib/board.h"

namespace raycal {

inline constexpr int kCorrectionsVersion = 1;
// The largest corrections file ReadDetectionCorrections reads: 16 MiB.
inline constexpr size_t kMaxCorrectionsFileBytes = size_t{16} << 20;

struct ImageCorrection {
  bool reject = false;                  // the whole detection is discarded
  std::vector<int> drop;                // point ids removed
  std::map<int, Eigen::Vector2d> move;  // point id -> pixel (u, v); adds the point if missing
};

struct DetectionCorrections {
  std::map<std::string, ImageCorrection> images;
};

// Parses the JSON text. False and a sentence in *error naming the field by its path (unknown
// version, wrong field types, e.g. 'images["0007.png"].move["20"][0] (u, pixels) is "x", expected
// a number').
[[nodiscard]] bool ParseDetectionCorrections(const std::string& text,
                                             DetectionCorrections* corrections, std::string* error);
// Reads a regular file of at most kMaxCorrectionsFileBytes; errors name the file.
[[nodiscard]] bool ReadDetectionCorrections(const std::string& path,
                                            DetectionCorrections* corrections, std::string* error);

// Applies the correction for image `name` (if any) to its detection of `board` in an image of
// image_width x image_height pixels. False and a sentence in *error when it names a point id the
// board does not have or moves a point off the image (PixelOnImage, acquire/detection.h).
[[nodiscard]] bool ApplyDetectionCorrections(const DetectionCorrections& corrections,
                                             const Board& board, const std::string& name,
                                             int image_width, int image_height,
                                             Detection* detection, std::string* error);

}  // namespace raycal

#endif  // RAYCAL_ACQUIRE_DETECTION_CORRECTIONS_H_
