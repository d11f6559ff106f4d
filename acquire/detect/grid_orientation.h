// The numbering rule every detector applies, so that one board is numbered the same way in every
// image despite the symmetries of its point lattice (docs/corners-vnl.md repeats it for users).
//
// Rule: among the relabellings of the board's points that map the lattice onto itself (flipping the
// columns, flipping the rows, and for square grids the transpose; those that are isometries of
// the board's point layout, see calib/board.h), choose the one whose board x axis (from a point to
// its right-hand neighbour, averaged over the detection, unit length) and y axis (to the next row)
// best follow the image:
//   square grids: maximise x.u + y.v (x nearest the image's right, y nearest down);
//   other grids:  maximise (x.u + x.v) + (y.v - y.u): x points right or down, y down or left.
// So point 0 is the board corner nearest the image's top-left along the board's own axes for a
// board held level, and a board turned upright (common: x along v) still numbers the same way in
// every image and in both images of a stereo pair. The choice changes only where the board's x
// axis lies near an image diagonal (a board turned by about 45 degrees, or -135).
//
// Why reflections are allowed: a relabelling by a reflection of the board plane is the same point
// set seen from the board's back, a proper pose; calibration is unaffected, and it lets mirrored
// (catadioptric) views follow the same top-left rule. ChArUco boards are numbered by their markers
// and never relabelled.
#ifndef RAYCAL_ACQUIRE_DETECT_GRID_ORIENTATION_H_
#define RAYCAL_ACQUIRE_DETECT_GRID_ORIENTATION_H_

#include <Eigen/Core>
#include <map>
#include <utility>

#include "acquire/detect/grower.h"
#include "acquire/detection.h"
#include "calib/board.h"

namespace raycal {

// Applies the rule to `detection` (ids of `board`), in place; points stay sorted by id.
void OrientDetection(const Board& board, Detection* detection);

// A lattice found by the grower (grower.h), indexed by its own (i, j) coordinates. Converts it to a
// detection of `board` from the board-sized window (cols x rows, or rows x cols) holding the most
// lattice points, when that window is complete (points outside it, e.g. a stray row along the
// board's border, are dropped), then orients it; false when no window is complete.
bool LatticeToDetection(const Board& board, const Lattice& lattice, Detection* detection);

// A checkerboard lattice that is not a complete board (cut by the image border or a fisheye's image
// circle), numbered only when its place on the board is unique. A partial view of a checkerboard
// has no absolute reference: it is placed by what `evidence` (grower.h) shows. Every placement of
// the lattice on the board is tried (either lattice axis along the board's columns, either
// direction, every offset) and kept when
//   - every lattice point falls on the board,
//   - every lattice side seen as a board edge falls on one (so along an axis with fewer points
//     than the board one seen edge fixes the offset; along an axis with the board's full count
//     there is one offset anyway), and
//   - the lattice's black cells fall on the board's black squares (the square before point 0 is
//     black): this tells apart placements one square apart, and the two ends of a row of an even
//     number of squares (one black, the other white), which a mirror or a 180-degree turn of the
//     board would otherwise confuse (not applied when `evidence` found no clear colours).
// The detection is made, then oriented by the rule above, when all kept placements number the
// points the same way up to the relabellings of that rule; otherwise (no placement, or two that
// differ: for instance a board cut on two opposite sides) false and nothing is guessed. The points
// keep their board ids, so partial views mix with full ones in a set.
// Only for checkerboards: their partial views are numbered by their edges and square colours.
bool PartialLatticeToDetection(const Board& board, const Lattice& lattice,
                               const LatticeEvidence& evidence, Detection* detection);

}  // namespace raycal

#endif  // RAYCAL_ACQUIRE_DETECT_GRID_ORIENTATION_H_
