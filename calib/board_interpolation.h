// Board coordinates of any pixel inside the image of a detected board: the interpolation that turns
// a sparse detection into dense pixel-to-board matches (the paper's section 4, "dense image-to-grid
// matching").
//
// Frames and units: pixels (u, v), integer values at pixel centres (calib/match.h); board
// coordinates x_in_board in metres on the board plane (calib/board.h).
//
// Cells: a grid cell is the square of four board points (row, col), (row, col + 1),
// (row + 1, col + 1), (row + 1, col) that were all detected. Its image is the quadrilateral of
// their four pixels (straight edges, split along the diagonal from (row, col) into two triangles,
// so a non-convex but simple quadrilateral is handled). A pixel is interpolated from the cell whose
// quadrilateral contains it; where quadrilaterals overlap (a folded detection) the first cell in
// row-major order wins. Cell lookup uses a bucket grid over the detection's bounding box: O(1) per
// pixel for boards whose cells are of similar size.
//
// Interpolation: the cell's 4-point homography, exact at its four corners and for a pinhole camera
// without distortion (any board pose), first-order accurate under distortion. (The paper's
// collinearity-constrained interpolation, a rational map per image or per cell, was tried: it is
// better only on noise-free data; at 0.1 to 0.5 px of detection noise it follows the noise, and the
// calibrated rays were 10 times worse at 0.3 px, docs/calibration.md.) Interpolate never returns
// non-finite coordinates.
#ifndef RAYCAL_CALIB_BOARD_INTERPOLATION_H_
#define RAYCAL_CALIB_BOARD_INTERPOLATION_H_

#include <Eigen/Core>
#include <vector>

#include "calib/board.h"
#include "calib/match.h"

namespace raycal {

class BoardInterpolator {
 public:
  // `detected` holds the board's detected points (Match::point_id >= 0, row-major ids of `board`);
  // matches with point_id < 0 or out of range are ignored, a repeated id keeps its first match.
  BoardInterpolator(const Board& board, const ImageMatches& detected);

  // Board coordinates (metres) of the board point seen at `pixel`, from the grid cell (four
  // detected neighbouring points) whose image contains it; false outside every such cell.
  bool Interpolate(const Eigen::Vector2d& pixel, Eigen::Vector2d* x_in_board) const;

  // Number of complete cells (all four corners detected).
  int NumCells() const { return static_cast<int>(cells_.size()); }
  // Pixel bounding box of the complete cells (min, max); empty (min > max) without cells.
  Eigen::Vector2d BoundsMin() const { return bounds_min_; }
  Eigen::Vector2d BoundsMax() const { return bounds_max_; }

 private:
  struct Cell {
    int row = 0;
    int col = 0;
    Eigen::Vector2d corner_pixel[4];  // (row, col), (row, col+1), (row+1, col+1), (row+1, col)
    Eigen::Vector2d corner_board[4];  // the same corners on the board, metres
    // The cell's 4-point homography from pixels to the unit square (s, t) in [0, 1]^2, s along
    // the row, t along the column; board cells are parallelograms, so x_in_board is affine in (s,
    // t).
    Eigen::Matrix3d unit_from_pixel;
  };

  bool InCell(const Cell& cell, const Eigen::Vector2d& pixel) const;
  bool CellCoordinates(const Cell& cell, const Eigen::Vector2d& pixel, Eigen::Vector2d* x) const;

  Board board_;
  std::vector<Cell> cells_;
  // Bucket grid over [bounds_min_, bounds_max_]: bucket (bx, by) lists the cells whose pixel
  // bounding boxes touch it.
  Eigen::Vector2d bounds_min_ = Eigen::Vector2d::Constant(1.0);
  Eigen::Vector2d bounds_max_ = Eigen::Vector2d::Constant(0.0);
  double bucket_size_ = 1.0;
  int buckets_x_ = 0;
  int buckets_y_ = 0;
  std::vector<std::vector<int>> buckets_;
};

}  // namespace raycal

#endif  // RAYCAL_CALIB_BOARD_INTERPOLATION_H_
