#include "acquire/detect/asymmetric_grower.h"

#include <algorithm>
#include <climits>
#include <cstdlib>
#include <utility>

#include "acquire/detect/grid_orientation.h"
#include "acquire/detect/grower.h"

namespace raycal {
namespace {

// A board is returned with up to a tenth of its points missing (circles the blob detector did not
// find), when the lattice places it unambiguously.
constexpr int kMaxMissingDivisor = 10;

// Board point `id` as a node (x, y) of the square lattice of spacing s: (2 * col + row % 2, row).
// Every node of the grid has x - y even.
Eigen::Vector2i NodeOf(const Board& board, int id) {
  const int col = id % board.PointCols(), row = id / board.PointCols();
  return {2 * col + row % 2, row};
}

// Numberings of the points of `lattice` whose axes step by `e1` and `e2` between nodes, one for
// every shift (keeping x - y even) of the board's nodes that puts at least `min_points` of them on
// lattice points; lattice points off the board are dropped. Appended to `numberings`, points sorted
// by id.
void Number(const Board& board, const Lattice& lattice, const Eigen::Vector2i& e1,
            const Eigen::Vector2i& e2, int min_points, std::vector<Detection>* numberings) {
  const int cols = board.PointCols(), rows = board.PointRows();
  const int x_max = NodeOf(board, cols - 1).x() + (rows > 1 ? 1 : 0), y_max = rows - 1;
  std::vector<std::pair<Eigen::Vector2i, Eigen::Vector2d>> nodes;
  Eigen::Vector2i lo(INT_MAX, INT_MAX), hi(INT_MIN, INT_MIN);
  for (const auto& [ij, pixel] : lattice) {
    const Eigen::Vector2i node = ij.first * e1 + ij.second * e2;
    nodes.push_back({node, pixel});
    lo = lo.cwiseMin(node);
    hi = hi.cwiseMax(node);
  }
  for (int shift_x = -hi.x(); shift_x <= x_max - lo.x(); ++shift_x) {
    for (int shift_y = -hi.y(); shift_y <= y_max - lo.y(); ++shift_y) {
      if ((shift_x - shift_y) % 2 != 0) continue;
      Detection numbering;
      for (const auto& [node, pixel] : nodes) {
        const int x = node.x() + shift_x, y = node.y() + shift_y;
        if (x >= 0 && x <= x_max && y >= 0 && y <= y_max)
          numbering.points.push_back({y * cols + x / 2, pixel});
      }
      if (static_cast<int>(numbering.points.size()) < min_points) continue;
      std::sort(
          numbering.points.begin(), numbering.points.end(),
          [](const DetectedPoint& a, const DetectedPoint& b) { return a.point_id < b.point_id; });
      numberings->push_back(std::move(numbering));
    }
  }
}

bool SameNumbering(const Detection& a, const Detection& b) {
  if (a.points.size() != b.points.size()) return false;
  for (size_t k = 0; k < a.points.size(); ++k)
    if (a.points[k].point_id != b.points[k].point_id || a.points[k].pixel != b.points[k].pixel)
      return false;
  return true;
}

}  // namespace

bool GrowAsymmetricGrid(const Board& board, const std::vector<Eigen::Vector2d>& features,
                        Detection* detection) {
  detection->points.clear();
  // The board's extent in the turned lattice, (i, j) = ((x + y) / 2, (x - y) / 2).
  Eigen::Vector2i lo(INT_MAX, INT_MAX), hi(INT_MIN, INT_MIN);
  for (int id = 0; id < board.NumPoints(); ++id) {
    const Eigen::Vector2i node = NodeOf(board, id);
    const Eigen::Vector2i ij((node.x() + node.y()) / 2, (node.x() - node.y()) / 2);
    lo = lo.cwiseMin(ij);
    hi = hi.cwiseMax(ij);
  }
  // Room for a stray blob or two beyond the board, which Number drops.
  const Lattice lattice = GrowLattice(features, (hi - lo).maxCoeff() + 3, board.NumPoints());
  const int min_points = board.NumPoints() - board.NumPoints() / kMaxMissingDivisor;
  if (static_cast<int>(lattice.size()) < min_points) return false;
  // The grower's axes are two steps between diagonal neighbours, in any of the 8 ways round; on a
  // strongly foreshortened grid its seed may instead pair a diagonal step with one along a row or
  // down a column (2 s), a sheared basis of the same lattice. Every basis of these steps is tried.
  static const Eigen::Vector2i kSteps[8] = {{1, 1}, {1, -1}, {-1, 1}, {-1, -1},
                                            {2, 0}, {-2, 0}, {0, 2},  {0, -2}};
  std::vector<Detection> numberings;
  for (const Eigen::Vector2i& e1 : kSteps)
    for (const Eigen::Vector2i& e2 : kSteps)
      if (std::abs(e1.x() * e2.y() - e1.y() * e2.x()) == 2)
        Number(board, lattice, e1, e2, min_points, &numberings);
  if (numberings.empty()) return false;
  // The numberings that keep the most points. Those of a board seen whole differ only by a
  // symmetry of its points, which the orientation rule resolves; a board missing points (a circle
  // merged with the dark beyond a fisheye's image circle) may fit the lattice in two places, say
  // one row apart: then its numbering is unknown and nothing is returned.
  size_t most = 0;
  for (const Detection& numbering : numberings) most = std::max(most, numbering.points.size());
  bool first = true;
  for (Detection& numbering : numberings) {
    if (numbering.points.size() != most) continue;
    OrientDetection(board, &numbering);
    if (first) {
      *detection = numbering;
      first = false;
    } else if (!SameNumbering(*detection, numbering)) {
      detection->points.clear();
      return false;
    }
  }
  return true;
}

}  // namespace raycal
