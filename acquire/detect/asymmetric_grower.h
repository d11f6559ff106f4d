// Asymmetric circle grids grown by the paper's grower (grower.h). The centres of an asymmetric
// grid, ((2 * col + row % 2) * s, row * s) on the board (calib/board.h), are every other node of a
// square lattice of spacing s: each centre's four nearest neighbours are its diagonal ones, at
// sqrt(2) * s, and they form a square lattice turned by 45 degrees, which the grower follows cell
// by cell like a symmetric grid. Its (i, j) are then mapped back to board rows and columns.
#ifndef RAYCAL_ACQUIRE_DETECT_ASYMMETRIC_GROWER_H_
#define RAYCAL_ACQUIRE_DETECT_ASYMMETRIC_GROWER_H_

#include <Eigen/Core>
#include <vector>

#include "acquire/detection.h"
#include "calib/board.h"

namespace raycal {

// Grows a grid of `board` (an acircles board) on `features` (circle centres, pixels) and numbers
// it by the orientation rule (grid_orientation.h), so that its numbering is the one
// findCirclesGrid's detections get. Features off the board (a stray blob next to it) are dropped.
// False, with `detection` empty, when no grown lattice holds every point of the board.
bool GrowAsymmetricGrid(const Board& board, const std::vector<Eigen::Vector2d>& features,
                        Detection* detection);

}  // namespace raycal

#endif  // RAYCAL_ACQUIRE_DETECT_ASYMMETRIC_GROWER_H_
