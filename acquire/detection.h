// The detection of one board in one image, as detectors produce it and captured sets store it.
#ifndef RAYCAL_ACQUIRE_DETECTION_H_
#define RAYCAL_ACQUIRE_DETECTION_H_

#include <Eigen/Core>
#include <vector>

#include "calib/board.h"
#include "calib/match.h"

namespace raycal {

struct DetectedPoint {
  int point_id = -1;                                // row-major board point index (calib/board.h)
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();  // (u, v), pixel centres at integers
};

struct Detection {
  // Points found, each id at most once, in increasing id order. Empty when the board was not found.
  std::vector<DetectedPoint> points;
  bool found() const { return !points.empty(); }
};

// Whether `pixel` lies on an image of width x height pixels: with pixel centres at integers the
// image covers [-0.5, width - 0.5] x [-0.5, height - 0.5]. False for a non-finite pixel.
inline bool PixelOnImage(const Eigen::Vector2d& pixel, int width, int height) {
  return pixel.x() >= -0.5 && pixel.x() <= width - 0.5 && pixel.y() >= -0.5 &&
         pixel.y() <= height - 0.5;
}

// The matches calib/ consumes for a detection of `board`.
ImageMatches ToImageMatches(const Board& board, const Detection& detection,
                            const std::string& name);

}  // namespace raycal

#endif  // RAYCAL_ACQUIRE_DETECTION_H_
