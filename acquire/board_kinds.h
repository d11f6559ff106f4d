// What acquire adds to each board kind of calib/board.h (whose BoardKindSpec holds the SPEC, the
// smallest size and the point layout): how the board is drawn by the renderer and which detector
// finds it. One entry per BoardKind in board_kinds.cc; a new kind adds one there and one in
// calib/board.cc.
#ifndef RAYCAL_ACQUIRE_BOARD_KINDS_H_
#define RAYCAL_ACQUIRE_BOARD_KINDS_H_

#include <memory>
#include <string>

#include "acquire/detector.h"
#include "acquire/render/board_pattern.h"
#include "calib/board.h"

namespace raycal {

struct BoardKindSupport {
  BoardKind kind;
  // The printed pattern (acquire/render/board_pattern.h); nullptr and a sentence in *error when
  // the board cannot be drawn.
  std::unique_ptr<BoardPattern> (*make_pattern)(const Board& board, std::string* error);
  // The detector (acquire/detector.h); nullptr and a sentence in *error when there is none.
  std::unique_ptr<Detector> (*make_detector)(const Board& board, const DetectorOptions& options,
                                             std::string* error);
  // Circle grids: the disks' radius in units of the spacing (the renderer draws them so); 0 for
  // other kinds.
  double circle_radius_in_squares;
};

// The entry of `kind`.
const BoardKindSupport& KindSupport(BoardKind kind);

}  // namespace raycal

#endif  // RAYCAL_ACQUIRE_BOARD_KINDS_H_
