// The printed patterns of the boards the renderer draws (renderer.h), in the board frame of
// calib/board.h (metres). Which kind uses which pattern is acquire/board_kinds.cc's table.
//   checkerboard  squares of side SQUARE with corners at the points, the square before point 0
//                 black, a white margin of one square around the squares;
//   circles       black disks of radius RADIUS (a fraction of SPACING given by the kind) centred
//                 on the points, on white, a margin of one spacing around the points' outline
//                 plus the radius;
//   charuco       the squares and markers of OpenCV's cv::aruco::CharucoBoard (its marker corners
//                 and the dictionary's bits, border of one bit), black squares where it has no
//                 marker, a white margin of one square.
#ifndef RAYCAL_ACQUIRE_RENDER_BOARD_PATTERN_H_
#define RAYCAL_ACQUIRE_RENDER_BOARD_PATTERN_H_

#include <memory>
#include <string>

#include "calib/board.h"

namespace raycal {

class BoardPattern {
 public:
  virtual ~BoardPattern() = default;
  // The board's shade at (x, y) on its plane: 0 black .. 1 white, or negative off the board
  // (beyond its margin).
  virtual float Shade(double x, double y) const = 0;
};

std::unique_ptr<BoardPattern> MakeCheckerboardPattern(const Board& board);
// Disks of radius radius_in_squares * board.square_m at board.PointsInBoard().
std::unique_ptr<BoardPattern> MakeCirclePattern(const Board& board, double radius_in_squares);
// nullptr and a sentence in *error for a dictionary OpenCV does not know.
std::unique_ptr<BoardPattern> MakeCharucoPattern(const Board& board, std::string* error);

}  // namespace raycal

#endif  // RAYCAL_ACQUIRE_RENDER_BOARD_PATTERN_H_
