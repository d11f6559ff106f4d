#include "acquire/detect/grid_orientation.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace raycal {
namespace {

struct Relabelling {
  bool flip_cols = false, flip_rows = false, transpose = false;
};

// New (row, col) of the point at (row, col) under `r` (transpose only for square grids).
std::pair<int, int> Apply(const Relabelling& r, int rows, int cols, int row, int col) {
  if (r.flip_cols) col = cols - 1 - col;
  if (r.flip_rows) row = rows - 1 - row;
  if (r.transpose) std::swap(row, col);
  return {row, col};
}

// True when `r` maps the board's point layout onto itself (distances to three reference points
// preserved, which fixes a plane isometry).
bool IsSymmetry(const Board& board, const Relabelling& r) {
  const int rows = board.PointRows(), cols = board.PointCols();
  if (r.transpose && rows != cols) return false;
  auto mapped = [&](int id) {
    const auto [row, col] = Apply(r, rows, cols, id / cols, id % cols);
    return board.PointInBoard(row * cols + col);
  };
  const int refs[3] = {0, std::min(1, board.NumPoints() - 1),
                       std::min(cols, board.NumPoints() - 1)};
  for (int ref : refs) {
    for (int id = 0; id < board.NumPoints(); ++id) {
      const double before = (board.PointInBoard(ref) - board.PointInBoard(id)).norm();
      const double after = (mapped(ref) - mapped(id)).norm();
      if (std::abs(before - after) > 1e-9 * (1.0 + before)) return false;
    }
  }
  return true;
}

}  // namespace

void OrientDetection(const Board& board, Detection* detection) {
  if (board.Spec().numbered_by_markers || detection->points.empty()) return;
  const int rows = board.PointRows(), cols = board.PointCols();
  std::vector<const Eigen::Vector2d*> pixel_of(board.NumPoints(), nullptr);
  for (const DetectedPoint& p : detection->points) pixel_of[p.point_id] = &p.pixel;
  Eigen::Vector2d x_axis = Eigen::Vector2d::Zero(), y_axis = Eigen::Vector2d::Zero();
  for (int row = 0; row < rows; ++row) {
    for (int col = 0; col < cols; ++col) {
      const Eigen::Vector2d* p = pixel_of[row * cols + col];
      if (p == nullptr) continue;
      if (col + 1 < cols && pixel_of[row * cols + col + 1])
        x_axis += *pixel_of[row * cols + col + 1] - *p;
      if (row + 1 < rows && pixel_of[(row + 1) * cols + col])
        y_axis += *pixel_of[(row + 1) * cols + col] - *p;
    }
  }
  if (x_axis.norm() > 0) x_axis.normalize();
  if (y_axis.norm() > 0) y_axis.normalize();

  // Square grids: x nearest the image's right, y nearest down. Other grids cannot turn by 90
  // degrees, and a board turned upright (x along v) is common: x must point right or down and y
  // down or left, so that the choice changes only near the image diagonals.
  const bool square = rows == cols;
  auto score = [square](const Eigen::Vector2d& x, const Eigen::Vector2d& y) {
    return square ? x.x() + y.y() : x.x() + x.y() + y.y() - y.x();
  };
  Relabelling best;
  double best_score = score(x_axis, y_axis);
  for (int bits = 1; bits < 8; ++bits) {
    const Relabelling r{(bits & 1) != 0, (bits & 2) != 0, (bits & 4) != 0};
    if (!IsSymmetry(board, r)) continue;
    Eigen::Vector2d x = r.flip_cols ? -x_axis : x_axis;
    Eigen::Vector2d y = r.flip_rows ? -y_axis : y_axis;
    if (r.transpose) std::swap(x, y);
    // A margin keeps the detector's own numbering on (numerical) ties.
    if (score(x, y) > best_score + 1e-9) {
      best_score = score(x, y);
      best = r;
    }
  }
  if (!best.flip_cols && !best.flip_rows && !best.transpose) return;
  for (DetectedPoint& p : detection->points) {
    const auto [row, col] = Apply(best, rows, cols, p.point_id / cols, p.point_id % cols);
    p.point_id = row * cols + col;
  }
  std::sort(detection->points.begin(), detection->points.end(),
            [](const DetectedPoint& a, const DetectedPoint& b) { return a.point_id < b.point_id; });
}

bool LatticeToDetection(const Board& board, const Lattice& lattice, Detection* detection) {
  detection->points.clear();
  if (lattice.empty()) return false;
  const auto [i_min, i_max, j_min, j_max] = LatticeExtent(lattice);
  const int cols = board.PointCols(), rows = board.PointRows();
  // The board-sized window (either way round) holding the most lattice points; it must hold them
  // all.
  int best_count = -1, best_i = 0, best_j = 0;
  bool best_transpose = false;
  for (const bool transpose : {false, true}) {
    const int width = transpose ? rows : cols, height = transpose ? cols : rows;
    for (int i0 = i_min; i0 + width - 1 <= i_max; ++i0)
      for (int j0 = j_min; j0 + height - 1 <= j_max; ++j0) {
        int count = 0;
        for (int j = j0; j < j0 + height; ++j)
          for (int i = i0; i < i0 + width; ++i) count += lattice.count({i, j}) ? 1 : 0;
        if (count > best_count) {
          best_count = count;
          best_i = i0;
          best_j = j0;
          best_transpose = transpose;
        }
      }
  }
  if (best_count != board.NumPoints()) return false;
  for (const auto& [ij, pixel] : lattice) {
    int col = ij.first - best_i, row = ij.second - best_j;
    if (best_transpose) std::swap(col, row);
    if (col < 0 || row < 0 || col >= cols || row >= rows) continue;
    detection->points.push_back({row * cols + col, pixel});
  }
  std::sort(detection->points.begin(), detection->points.end(),
            [](const DetectedPoint& a, const DetectedPoint& b) { return a.point_id < b.point_id; });
  // The lattice's own axes may be any symmetry of the board, reflections included: the
  // orientation rule resolves them. A non-square board whose only symmetry is a 180-degree turn
  // (acircles with an even number of rows) cannot take a reflected lattice.
  OrientDetection(board, detection);
  return true;
}

bool PartialLatticeToDetection(const Board& board, const Lattice& lattice,
                               const LatticeEvidence& evidence, Detection* detection) {
  detection->points.clear();
  if (lattice.empty()) return false;
  const int cols = board.PointCols(), rows = board.PointRows();
  const std::array<int, 4> extent = LatticeExtent(lattice);  // i_min, i_max, j_min, j_max
  // A lattice point just beyond each side (the order of LatticeEvidence::board_edge).
  const std::pair<int, int> beyond[4] = {{extent[0] - 1, extent[2]},
                                         {extent[1] + 1, extent[2]},
                                         {extent[0], extent[2] - 1},
                                         {extent[0], extent[3] + 1}};
  std::vector<Relabelling> symmetries;
  for (int bits = 0; bits < 8; ++bits) {
    const Relabelling r{(bits & 1) != 0, (bits & 2) != 0, (bits & 4) != 0};
    if (IsSymmetry(board, r)) symmetries.push_back(r);
  }
  std::vector<int> numbering, canonical;
  // A placement: (col, row) = (col0 + col_step * a, row0 + row_step * b), with (a, b) = (i, j), or
  // (j, i) when transposed; the offsets keep every lattice point on the board.
  for (const bool transpose : {false, true}) {
    const int a_min = extent[transpose ? 2 : 0], a_max = extent[transpose ? 3 : 1];
    const int b_min = extent[transpose ? 0 : 2], b_max = extent[transpose ? 1 : 3];
    for (const int col_step : {1, -1}) {
      for (const int row_step : {1, -1}) {
        const int col0_lo = col_step > 0 ? -a_min : a_max,
                  col0_hi = col_step > 0 ? cols - 1 - a_max : cols - 1 + a_min;
        const int row0_lo = row_step > 0 ? -b_min : b_max,
                  row0_hi = row_step > 0 ? rows - 1 - b_max : rows - 1 + b_min;
        for (int col0 = col0_lo; col0 <= col0_hi; ++col0) {
          for (int row0 = row0_lo; row0 <= row0_hi; ++row0) {
            auto to_board = [&](std::pair<int, int> ij) {
              const int a = transpose ? ij.second : ij.first, b = transpose ? ij.first : ij.second;
              return std::pair<int, int>{col0 + col_step * a, row0 + row_step * b};  // (col, row)
            };
            bool fits = true;
            for (int side = 0; side < 4 && fits; ++side) {
              const auto [col, row] = to_board(beyond[side]);
              fits = !evidence.board_edge[side] || col < 0 || row < 0 || col >= cols || row >= rows;
            }
            if (evidence.black_parity >= 0) {
              // The cell with lower corner (i_min, j_min) on the square with lower corner (col,
              // row), black when col + row is even (calib/board.h's first square is black).
              const auto [col_a, row_a] = to_board({extent[0], extent[2]});
              const auto [col_b, row_b] = to_board({extent[0] + 1, extent[2] + 1});
              const bool board_black = ((std::min(col_a, col_b) + std::min(row_a, row_b)) & 1) == 0;
              const bool image_black = ((extent[0] + extent[2]) & 1) == evidence.black_parity;
              fits = fits && board_black == image_black;
            }
            if (!fits) continue;
            std::vector<int> ids;
            for (const auto& [ij, pixel] : lattice) {
              (void)pixel;
              const auto [col, row] = to_board(ij);
              ids.push_back(row * cols + col);
            }
            // The numbering up to the orientation rule's relabellings: the smallest of its images.
            std::vector<int> smallest;
            for (const Relabelling& r : symmetries) {
              std::vector<int> relabelled;
              for (const int id : ids) {
                const auto [row, col] = Apply(r, rows, cols, id / cols, id % cols);
                relabelled.push_back(row * cols + col);
              }
              if (smallest.empty() || relabelled < smallest) smallest = std::move(relabelled);
            }
            if (numbering.empty()) {
              numbering = std::move(ids);
              canonical = std::move(smallest);
            } else if (smallest != canonical) {
              return false;
            }
          }
        }
      }
    }
  }
  if (numbering.empty()) return false;
  size_t k = 0;
  for (const auto& [ij, pixel] : lattice) {
    (void)ij;
    detection->points.push_back({numbering[k++], pixel});
  }
  std::sort(detection->points.begin(), detection->points.end(),
            [](const DetectedPoint& a, const DetectedPoint& b) { return a.point_id < b.point_id; });
  OrientDetection(board, detection);
  return true;
}

}  // namespace raycal
