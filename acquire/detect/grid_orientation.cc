#include "acquire/detect/grid_orientation.h"

#include <algorithm>
#include <climits>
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
  const int refs[3] = {0, std::min(1, board.NumPoints() - 1), std::min(cols, board.NumPoints() - 1)};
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
  if (board.kind == BoardKind::kCharuco || detection->points.empty()) return;
  const int rows = board.PointRows(), cols = board.PointCols();
  std::vector<const Eigen::Vector2d*> pixel_of(board.NumPoints(), nullptr);
  for (const DetectedPoint& p : detection->points) pixel_of[p.point_id] = &p.pixel;
  Eigen::Vector2d x_axis = Eigen::Vector2d::Zero(), y_axis = Eigen::Vector2d::Zero();
  for (int row = 0; row < rows; ++row) {
    for (int col = 0; col < cols; ++col) {
      const Eigen::Vector2d* p = pixel_of[row * cols + col];
      if (p == nullptr) continue;
      if (col + 1 < cols && pixel_of[row * cols + col + 1]) x_axis += *pixel_of[row * cols + col + 1] - *p;
      if (row + 1 < rows && pixel_of[(row + 1) * cols + col]) y_axis += *pixel_of[(row + 1) * cols + col] - *p;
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
  int i_min = INT_MAX, i_max = INT_MIN, j_min = INT_MAX, j_max = INT_MIN;
  for (const auto& [ij, pixel] : lattice) {
    i_min = std::min(i_min, ij.first);
    i_max = std::max(i_max, ij.first);
    j_min = std::min(j_min, ij.second);
    j_max = std::max(j_max, ij.second);
  }
  const int cols = board.PointCols(), rows = board.PointRows();
  // The board-sized window (either way round) holding the most lattice points; it must hold them all.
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

}  // namespace raycal
