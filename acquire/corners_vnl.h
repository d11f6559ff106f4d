// mrcal's corners.vnl: the detections of one board in a set of images, as text
// (docs/corners-vnl.md).
//
//   # filename x y level
//   0000.png 412.25 230.5 0      one row per board point, row-major ids (calib/board.h)
//   0000.png - - -               a point of a found board that was not seen
//   0001.png - - -               the only row of an image where the board was not found
//
// x y are pixels with integer values at pixel centres (OpenCV's convention, as mrcal's). level is
// mrcal's decimation level, 0 for every point raycal detects; on reading, a level of '-' or below 0
// marks a point as not seen. Images keep the order of their first row.
#ifndef RAYCAL_ACQUIRE_CORNERS_VNL_H_
#define RAYCAL_ACQUIRE_CORNERS_VNL_H_

#include <string>
#include <vector>

#include "acquire/detection.h"
#include "calib/board.h"

namespace raycal {

struct ImageDetection {
  std::string filename;  // as written in the file: relative to the set folder
  Detection detection;   // empty: board not found
};

// The file's text for `images` of `board`.
std::string FormatCornersVnl(const Board& board, const std::vector<ImageDetection>& images);
// Writes it atomically (calib/atomic_file.h). False and a sentence in *error on failure.
[[nodiscard]] bool WriteCornersVnl(const std::string& path, const Board& board,
                                   const std::vector<ImageDetection>& images, std::string* error);

// Parses corners.vnl text for `board` and an image of image_width x image_height pixels. Each image
// must have one row (not found) or exactly board.NumPoints() rows, and every seen point must lie on
// the image (PixelOnImage, acquire/detection.h). False and a sentence naming the line and the
// problem in *error. Memory: the seen points and each name once, linear in the file.
[[nodiscard]] bool ParseCornersVnl(const std::string& text, const Board& board, int image_width,
                                   int image_height, std::vector<ImageDetection>* images,
                                   std::string* error);
// Reads the file (a regular file of at most kMaxReadFileBytes, calib/atomic_file.h) and parses it;
// errors start with `path`.
[[nodiscard]] bool ReadCornersVnl(const std::string& path, const Board& board, int image_width,
                                  int image_height, std::vector<ImageDetection>* images,
                                  std::string* error);

}  // namespace raycal

#endif  // RAYCAL_ACQUIRE_CORNERS_VNL_H_
