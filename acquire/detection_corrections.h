// Corrections by hand to detections: reject an image's detection, drop wrong points, move or add
// points. A small JSON file (format: docs/corrections.md), applied by `raycal detect` and
// `raycal calibrate --corrections FILE`:
//   {"version": 1,
//    "images": {"0003.png": {"reject": true},
//               "0007.png": {"drop": [12, 13], "move": {"20": [412.5, 233.25]}}}}
// Images are named as in the set (the frame's file, or the corners.vnl filename).
#ifndef RAYCAL_ACQUIRE_DETECTION_CORRECTIONS_H_
#define RAYCAL_ACQUIRE_DETECTION_CORRECTIONS_H_

#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "acquire/detection.h"
#include "calib/board.h"

namespace raycal {

inline constexpr int kCorrectionsVersion = 1;

struct ImageCorrection {
  bool reject = false;                         // the whole detection is discarded
  std::vector<int> drop;                       // point ids removed
  std::map<int, Eigen::Vector2d> move;         // point id -> pixel (u, v); adds the point if missing
};

struct DetectionCorrections {
  std::map<std::string, ImageCorrection> images;
};

// Parses the JSON text. False and a sentence in *error (unknown version, wrong field types).
bool ParseDetectionCorrections(const std::string& text, DetectionCorrections* corrections, std::string* error);
bool ReadDetectionCorrections(const std::string& path, DetectionCorrections* corrections, std::string* error);

// Applies the correction for image `name` (if any) to its detection of `board`. False and a
// sentence in *error when it names a point id the board does not have.
bool ApplyDetectionCorrections(const DetectionCorrections& corrections, const Board& board, const std::string& name,
                               Detection* detection, std::string* error);

}  // namespace raycal

#endif  // RAYCAL_ACQUIRE_DETECTION_CORRECTIONS_H_
