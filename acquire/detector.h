// Board detectors, one interface, chosen by the board SPEC (calib/board.h):
//   checkerboard  OpenCV findChessboardCornersSB / findChessboardCorners + cornerSubPix, partial
//                 boards, and the grower of the paper's section 4 where those give up
//   circles, acircles  sub-pixel circle centres, refined for perspective bias
//   charuco       OpenCV 4.6 contrib aruco behind a wrapper
// Every detector numbers points as the board does (row-major, calib/board.h) and keeps one board
// orientation across images: the 180-degree ambiguity of symmetric boards never flips numbering.
#ifndef RAYCAL_ACQUIRE_DETECTOR_H_
#define RAYCAL_ACQUIRE_DETECTOR_H_

#include <memory>
#include <opencv2/core/mat.hpp>
#include <string>

#include "acquire/detection.h"
#include "calib/board.h"

namespace raycal {

struct DetectorOptions {
  // Live mode for the capture preview (acquire/live_detector.h): tracking from the previous frame
  // that checks itself, coarse-to-fine search, and the full mode where those find no board or only
  // part of it, at 30 frames/s or more on 1280x1024.
  bool live = false;
  // Live mode: the full mode runs on a background thread, so that Detect never waits for it (a
  // video: its result is tracked into a later frame); false: in Detect itself (independent frames,
  // each as reliable as in the full mode).
  bool background = false;
};

class Detector {
 public:
  virtual ~Detector() = default;
  // Detects the board in `image` (CV_8UC1, CV_16UC1 or CV_8UC3 BGR). Returns true with the points
  // found (possibly none: board not in view). Returns false with a sentence in *error only for an
  // input it cannot work on (empty image, unsupported type).
  [[nodiscard]] virtual bool Detect(const cv::Mat& image, Detection* detection,
                                    std::string* error) = 0;
};

std::unique_ptr<Detector> MakeDetector(const Board& board, const DetectorOptions& options,
                                       std::string* error);

}  // namespace raycal

#endif  // RAYCAL_ACQUIRE_DETECTOR_H_
