// A checkerboard of 3x2 points (6 rows a detection), for tests and fuzz targets of the files that
// carry detections (corners.vnl, corrections). ParseBoardSpec refuses it, since OpenCV's detectors
// need 3x3, but those files may carry any tool's detections of any board. Header only, so the fuzz
// configuration needs no library for it.
#ifndef RAYCAL_CALIB_TESTING_SMALL_BOARD_H_
#define RAYCAL_CALIB_TESTING_SMALL_BOARD_H_

#include "calib/board.h"

namespace raycal {

inline Board SmallBoard() {
  Board board;
  board.kind = BoardKind::kCheckerboard;
  board.cols = 3;
  board.rows = 2;
  board.square_m = 0.02;
  return board;
}

}  // namespace raycal

#endif  // RAYCAL_CALIB_TESTING_SMALL_BOARD_H_
