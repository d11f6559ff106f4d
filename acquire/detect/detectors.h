// Private to acquire/: the detectors behind MakeDetector (acquire/detector.h), one per board kind
// family, chosen by acquire/board_kinds.cc, and the image helpers they share.
#ifndef RAYCAL_ACQUIRE_DETECT_DETECTORS_H_
#define RAYCAL_ACQUIRE_DETECT_DETECTORS_H_

#include <memory>
#include <opencv2/core/mat.hpp>
#include <string>

#include "acquire/detector.h"

namespace raycal {

// `image` as CV_8UC1 (CV_16UC1 scaled by its maximum, BGR converted to grey). False and a sentence
// in *error for an empty image or another type.
[[nodiscard]] bool ToGray8(const cv::Mat& image, cv::Mat* gray, std::string* error);

// Re-runs cornerSubPix on each detected checkerboard corner, on a lightly blurred patch, with a
// window that follows the local grid spacing (a third of the distance to its nearest detected
// neighbour, 2 to 10 pixels half-width). A corner that would move by more than half the window,
// or whose window does not fit in the image, keeps its position. Interior corners of large cells
// whose 3x3 neighbourhood bends away from a homography (fisheye, catadioptric) are then refined
// again on a patch resampled onto the board plane through that neighbourhood's biquadratic map.
void RefineCheckerboardCorners(const cv::Mat& gray, const Board& board, Detection* detection);

// Removes the points that do not lie on an image of width x height pixels (PixelOnImage), as the
// captured set, corners.vnl and the corrections require.
void DropPointsOffImage(int width, int height, Detection* detection);

// The board kind's own detector (acquire/board_kinds.h), full or live search (no tracking), its
// points on the image; MakeDetector's checks are the caller's.
std::unique_ptr<Detector> MakeKindDetector(const Board& board, const DetectorOptions& options,
                                           std::string* error);

std::unique_ptr<Detector> MakeCheckerboardDetector(const Board& board,
                                                   const DetectorOptions& options);
enum class CircleGridLayout { kSymmetric, kAsymmetric };
std::unique_ptr<Detector> MakeCircleGridDetector(const Board& board, const DetectorOptions& options,
                                                 CircleGridLayout layout);
// nullptr and a sentence in *error for an unknown dictionary name.
std::unique_ptr<Detector> MakeCharucoDetector(const Board& board, const DetectorOptions& options,
                                              std::string* error);

}  // namespace raycal

#endif  // RAYCAL_ACQUIRE_DETECT_DETECTORS_H_
