// Dense pixel-to-board matching for the calibrator: the matches (pixel, board point) of a
// detection, for its grid points and for interpolated points at chosen pixels (a regular pixel
// lattice, or given pixels), through calib/board_interpolation.h.
//
// Units: pixels (u, v) with integer values at pixel centres; board coordinates in metres.
#ifndef RAYCAL_ACQUIRE_DENSE_MATCHING_H_
#define RAYCAL_ACQUIRE_DENSE_MATCHING_H_

#include <string>
#include <vector>

#include <Eigen/Core>

#include "acquire/detection.h"
#include "calib/board.h"
#include "calib/board_interpolation.h"
#include "calib/match.h"

namespace raycal {

struct DenseMatchingOptions {
  BoardInterpolationOptions interpolation;
  // Also return the detected grid points themselves (point_id >= 0).
  bool include_grid_points = true;
};

// Pixel centres (u, v) = (x0 + i * step, y0 + j * step) inside a width x height image, with the
// lattice centred in the image. step must be positive (pixels).
std::vector<Eigen::Vector2d> PixelLattice(int width, int height, double step);

// Matches of `detection` at `pixels`: every pixel inside the image of a complete grid cell gets a
// Match with point_id -1 and its interpolated board coordinates; pixels outside are left out.
// Preceded by the grid points when options.include_grid_points.
ImageMatches DenseMatches(const Board& board, const Detection& detection, const std::vector<Eigen::Vector2d>& pixels,
                          const std::string& name, const DenseMatchingOptions& options = {});

}  // namespace raycal

#endif  // RAYCAL_ACQUIRE_DENSE_MATCHING_H_
