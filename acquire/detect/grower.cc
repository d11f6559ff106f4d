#include "acquire/detect/grower.h"

#include <Eigen/LU>
#include <algorithm>
#include <climits>
#include <cmath>
#include <functional>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <optional>

namespace raycal {
namespace {

// Nearest-feature queries on a bucket grid.
class FeatureIndex {
 public:
  FeatureIndex(const std::vector<Eigen::Vector2d>& features, double cell)
      : features_(features), cell_(cell) {
    for (int i = 0; i < static_cast<int>(features.size()); ++i)
      buckets_[Key(features[i])].push_back(i);
  }
  // Nearest feature to `p` within `radius` that is not used; -1 when none.
  int Nearest(const Eigen::Vector2d& p, double radius, const std::vector<char>& used) const {
    const int reach = static_cast<int>(std::ceil(radius / cell_));
    const auto [kx, ky] = Key(p);
    int best = -1;
    double best_d = radius;
    for (int dy = -reach; dy <= reach; ++dy) {
      for (int dx = -reach; dx <= reach; ++dx) {
        const auto it = buckets_.find({kx + dx, ky + dy});
        if (it == buckets_.end()) continue;
        for (int i : it->second) {
          const double d = (features_[i] - p).norm();
          if (d < best_d && !used[i]) {
            best_d = d;
            best = i;
          }
        }
      }
    }
    return best;
  }
  // The k nearest features of feature `i` (excluding itself), nearest first.
  std::vector<int> Neighbours(int i, int k, double radius) const {
    std::vector<std::pair<double, int>> found;
    const int reach = static_cast<int>(std::ceil(radius / cell_));
    const auto [kx, ky] = Key(features_[i]);
    for (int dy = -reach; dy <= reach; ++dy)
      for (int dx = -reach; dx <= reach; ++dx) {
        const auto it = buckets_.find({kx + dx, ky + dy});
        if (it == buckets_.end()) continue;
        for (int j : it->second)
          if (j != i) found.push_back({(features_[j] - features_[i]).norm(), j});
      }
    std::sort(found.begin(), found.end());
    std::vector<int> result;
    for (int n = 0; n < std::min<int>(k, found.size()); ++n) result.push_back(found[n].second);
    return result;
  }

 private:
  std::pair<int, int> Key(const Eigen::Vector2d& p) const {
    return {static_cast<int>(std::floor(p.x() / cell_)),
            static_cast<int>(std::floor(p.y() / cell_))};
  }
  const std::vector<Eigen::Vector2d>& features_;
  double cell_;
  std::map<std::pair<int, int>, std::vector<int>> buckets_;
};

double Angle(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return std::atan2(std::abs(a.x() * b.y() - a.y() * b.x()), a.dot(b));
}

// Homography image_from_lattice of the unit cell with lower corner (i, j), from its four pixels.
std::optional<Eigen::Matrix3d> CellHomography(const Lattice& lattice, int i, int j) {
  Eigen::Matrix<double, 8, 9> a = Eigen::Matrix<double, 8, 9>::Zero();
  int row = 0;
  for (int dj = 0; dj <= 1; ++dj) {
    for (int di = 0; di <= 1; ++di) {
      const auto it = lattice.find({i + di, j + dj});
      if (it == lattice.end()) return std::nullopt;
      const double x = di, y = dj, u = it->second.x(), v = it->second.y();
      a.row(row++) << x, y, 1, 0, 0, 0, -u * x, -u * y, -u;
      a.row(row++) << 0, 0, 0, x, y, 1, -v * x, -v * y, -v;
    }
  }
  // With the corners at the unit square, fixing h33 = 1 is safe for any non-degenerate cell.
  const Eigen::Matrix<double, 8, 8> m = a.leftCols<8>();
  Eigen::FullPivLU<Eigen::Matrix<double, 8, 8>> lu(m);
  if (!lu.isInvertible()) return std::nullopt;
  const Eigen::Matrix<double, 8, 1> h = lu.solve(-a.col(8));
  Eigen::Matrix3d image_from_lattice;
  image_from_lattice << h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0;
  return image_from_lattice;
}

class Grower {
 public:
  Grower(const std::vector<Eigen::Vector2d>& features, const FeatureIndex& index, int max_extent,
         const GrowerOptions& options)
      : features_(features),
        index_(index),
        max_extent_(max_extent),
        options_(options),
        used_(features.size(), 0) {}

  Lattice Grow(int p, int a, int b, int d) {
    Add({0, 0}, p);
    Add({1, 0}, a);
    Add({0, 1}, b);
    Add({1, 1}, d);
    for (bool grew = true; grew;) {
      grew = false;
      // Frontier positions with the most filled neighbours first: they are the best constrained.
      std::map<std::pair<int, int>, int> frontier;
      for (const auto& [ij, pixel] : lattice_)
        for (const auto& step : kSteps) {
          const std::pair<int, int> q{ij.first + step.first, ij.second + step.second};
          if (!lattice_.count(q)) ++frontier[q];
        }
      std::vector<std::pair<int, std::pair<int, int>>> order;
      for (const auto& [q, n] : frontier) order.push_back({-n, q});
      std::sort(order.begin(), order.end());
      for (const auto& [n, q] : order)
        if (!lattice_.count(q) && TryAdd(q)) grew = true;
    }
    return lattice_;
  }

 private:
  static constexpr std::pair<int, int> kSteps[4] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};

  void Add(std::pair<int, int> ij, int feature) {
    lattice_[ij] = features_[feature];
    used_[feature] = 1;
    i_min_ = std::min(i_min_, ij.first);
    i_max_ = std::max(i_max_, ij.first);
    j_min_ = std::min(j_min_, ij.second);
    j_max_ = std::max(j_max_, ij.second);
  }
  const Eigen::Vector2d* At(int i, int j) const {
    const auto it = lattice_.find({i, j});
    return it == lattice_.end() ? nullptr : &it->second;
  }

  // Predicted pixel of q from the nearest complete cell (local 4-point homography), and the local
  // grid spacing there.
  bool Predict(std::pair<int, int> q, Eigen::Vector2d* prediction, double* spacing) const {
    double best = INFINITY;
    for (int j = q.second - 2; j <= q.second + 1; ++j) {
      for (int i = q.first - 2; i <= q.first + 1; ++i) {
        const double distance = std::abs(i + 0.5 - q.first) + std::abs(j + 0.5 - q.second);
        if (distance >= best) continue;
        const auto h = CellHomography(lattice_, i, j);
        if (!h) continue;
        // The cell's homography is in cell-local coordinates: (i, j) is its origin.
        const Eigen::Vector3d x = *h * Eigen::Vector3d(q.first - i, q.second - j, 1.0);
        if (!(x.z() > 1e-9 * x.head<2>().norm())) continue;
        *prediction = x.head<2>() / x.z();
        // The spacing from the cell corner nearest q, so that shrinking grids get small radii.
        const int ci = std::clamp(q.first - i, 0, 1), cj = std::clamp(q.second - j, 0, 1);
        const Eigen::Vector3d c = *h * Eigen::Vector3d(ci, cj, 1.0);
        const Eigen::Vector3d ca = *h * Eigen::Vector3d(1 - ci, cj, 1.0);
        const Eigen::Vector3d cb = *h * Eigen::Vector3d(ci, 1 - cj, 1.0);
        const Eigen::Vector2d corner = c.head<2>() / c.z();
        *spacing = std::min({(ca.head<2>() / ca.z() - corner).norm(),
                             (cb.head<2>() / cb.z() - corner).norm(),
                             (*prediction - corner).norm() * 2.0});
        best = distance;
      }
    }
    return best < INFINITY;
  }

  // Collinearity and spacing along each grid line through q, and the crossing angle at q.
  bool Consistent(std::pair<int, int> q, const Eigen::Vector2d& p) const {
    Eigen::Vector2d direction[2];
    bool has_direction[2] = {false, false};
    for (const auto& step : kSteps) {
      const Eigen::Vector2d* p1 = At(q.first - step.first, q.second - step.second);
      if (p1 == nullptr) continue;
      const Eigen::Vector2d s1 = p - *p1;
      const int axis = step.first != 0 ? 0 : 1;
      direction[axis] = s1;
      has_direction[axis] = true;
      const Eigen::Vector2d* p2 = At(q.first - 2 * step.first, q.second - 2 * step.second);
      if (p2 == nullptr) continue;
      const Eigen::Vector2d s2 = *p1 - *p2;
      if (Angle(s1, s2) > options_.max_turn_rad) return false;
      const double ratio = s1.norm() / s2.norm();
      if (!(ratio < options_.max_spacing_ratio && ratio > 1.0 / options_.max_spacing_ratio))
        return false;
    }
    if (has_direction[0] && has_direction[1]) {
      const double crossing = Angle(direction[0], direction[1]);
      if (crossing < options_.min_crossing_rad || crossing > M_PI - options_.min_crossing_rad)
        return false;
    }
    return true;
  }

  bool TryAdd(std::pair<int, int> q) {
    if (std::max(i_max_, q.first) - std::min(i_min_, q.first) + 1 > max_extent_ ||
        std::max(j_max_, q.second) - std::min(j_min_, q.second) + 1 > max_extent_)
      return false;
    Eigen::Vector2d prediction;
    double spacing = 0.0;
    if (!Predict(q, &prediction, &spacing) || !(spacing > 1.0)) return false;
    const int found = index_.Nearest(prediction, options_.search_radius * spacing, used_);
    if (found < 0 || !Consistent(q, features_[found])) return false;
    Add(q, found);
    return true;
  }

  const std::vector<Eigen::Vector2d>& features_;
  const FeatureIndex& index_;
  const int max_extent_;
  const GrowerOptions& options_;
  std::vector<char> used_;
  Lattice lattice_;
  int i_min_ = 0, i_max_ = 0, j_min_ = 0, j_max_ = 0;
};

constexpr float kMinContrast = 20.0f;  // grey levels

// An X-junction of a checkerboard: on a small circle around it the intensity crosses its mean
// exactly four times, with contrast, and is nearly point-symmetric. Tried at two radii so small and
// large squares both pass.
bool LooksLikeXCorner(const cv::Mat& smooth, const Eigen::Vector2d& p,
                      std::initializer_list<double> radii = {3.0, 5.0}) {
  constexpr int kSamples = 24;
  for (double radius : radii) {
    if (p.x() - radius < 0 || p.y() - radius < 0 || p.x() + radius + 1 >= smooth.cols ||
        p.y() + radius + 1 >= smooth.rows)
      continue;
    float values[kSamples];
    float lo = 1e9f, hi = -1e9f, mean = 0.0f;
    for (int k = 0; k < kSamples; ++k) {
      const double a = 2.0 * M_PI * k / kSamples;
      const double u = p.x() + radius * std::cos(a), v = p.y() + radius * std::sin(a);
      const int u0 = static_cast<int>(u), v0 = static_cast<int>(v);
      const float fu = static_cast<float>(u - u0), fv = static_cast<float>(v - v0);
      values[k] =
          (1 - fv) * ((1 - fu) * smooth.at<float>(v0, u0) + fu * smooth.at<float>(v0, u0 + 1)) +
          fv * ((1 - fu) * smooth.at<float>(v0 + 1, u0) + fu * smooth.at<float>(v0 + 1, u0 + 1));
      lo = std::min(lo, values[k]);
      hi = std::max(hi, values[k]);
      mean += values[k] / kSamples;
    }
    if (hi - lo < kMinContrast) continue;
    int changes = 0, asymmetric = 0;
    for (int k = 0; k < kSamples; ++k) {
      changes += (values[k] > mean) != (values[(k + 1) % kSamples] > mean);
      // Point symmetry: opposite samples of an X-junction are on the same side of the mean,
      // unlike the T- and L-junctions at a board's border.
      asymmetric += (values[k] > mean) != (values[(k + kSamples / 2) % kSamples] > mean);
    }
    if (changes == 4 && asymmetric <= 4) return true;
  }
  return false;
}

// A complete cell of a lattice, with lower corner (i, j), and its homography image_from_lattice,
// used also beyond the cell to extrapolate the grid.
struct CellMap {
  int i = 0, j = 0;
  Eigen::Matrix3d image_from_lattice;

  std::optional<Eigen::Vector2d> Pixel(double lattice_i, double lattice_j) const {
    const Eigen::Vector3d x =
        image_from_lattice * Eigen::Vector3d(lattice_i - i, lattice_j - j, 1.0);
    if (!(x.z() > 1e-9 * x.head<2>().norm())) return std::nullopt;
    return Eigen::Vector2d(x.head<2>() / x.z());
  }

  // Mean grey level over the middle half of the lattice square centred at (lattice_i, lattice_j):
  // 3 x 3 bilinear samples at offsets of up to a quarter of a cell, following the perspective.
  std::optional<float> Shade(const cv::Mat& gray, double lattice_i, double lattice_j) const {
    float sum = 0.0f;
    for (int dj = -1; dj <= 1; ++dj) {
      for (int di = -1; di <= 1; ++di) {
        const std::optional<Eigen::Vector2d> p =
            Pixel(lattice_i + 0.25 * di, lattice_j + 0.25 * dj);
        if (!p || !(p->x() >= 0 && p->y() >= 0 && p->x() < gray.cols - 1 && p->y() < gray.rows - 1))
          return std::nullopt;
        const int u0 = static_cast<int>(p->x()), v0 = static_cast<int>(p->y());
        const float fu = static_cast<float>(p->x() - u0), fv = static_cast<float>(p->y() - v0);
        const uchar* row0 = gray.ptr<uchar>(v0);
        const uchar* row1 = gray.ptr<uchar>(v0 + 1);
        sum += (1 - fv) * ((1 - fu) * row0[u0] + fu * row0[u0 + 1]) +
               fv * ((1 - fu) * row1[u0] + fu * row1[u0 + 1]);
      }
    }
    return sum / 9.0f;
  }
};

bool InImage(const cv::Mat& gray, const Eigen::Vector2d& p, double margin) {
  return p.x() >= margin && p.y() >= margin && p.x() <= gray.cols - 1 - margin &&
         p.y() <= gray.rows - 1 - margin;
}

// One cell of a lattice side, as SideIsBoardEdge and SideContinues test it: the cell `a` along
// the side, the pixels of the two lattice points one cell beyond the side, the lattice spacing
// there, and the cell's shade at t cells outwards from the side's line.
struct SideCell {
  const CellMap& cell;
  int a;
  Eigen::Vector2d next0, next1;
  double spacing;
  std::function<std::optional<float>(double t)> shade;
};

// Calls visit(SideCell) for each complete cell along `side` (sides 0 and 1 bound i, and their
// cells run along j) whose two points beyond the side are on the image, at least `spacing` from
// its border, with a spacing above 4 px. Stops when visit returns false, and returns false then.
template <typename Visit>
bool VisitSideCells(const cv::Mat& gray, const std::map<std::pair<int, int>, CellMap>& cells,
                    int side, const std::array<int, 4>& extent, Visit visit) {
  const bool runs_along_j = side < 2;
  const int outwards = side % 2 == 0 ? -1 : 1;
  const int edge = extent[side];  // the side's lattice line; t counts cells outwards from it
  const int first = extent[runs_along_j ? 2 : 0], last = extent[runs_along_j ? 3 : 1];
  const int cell_normal =
      outwards > 0 ? edge - 1 : edge;  // the side's cells' lower corner across it
  for (int a = first; a < last; ++a) {
    const auto it =
        cells.find(runs_along_j ? std::pair{cell_normal, a} : std::pair{a, cell_normal});
    if (it == cells.end()) continue;
    const CellMap& cell = it->second;
    auto pixel = [&](double t, double along) {
      const double normal = edge + outwards * t;
      return runs_along_j ? cell.Pixel(normal, along) : cell.Pixel(along, normal);
    };
    const auto side0 = pixel(0, a), side1 = pixel(0, a + 1), next0 = pixel(1, a),
               next1 = pixel(1, a + 1);
    if (!side0 || !side1 || !next0 || !next1) continue;
    const double spacing =
        std::min({(*side1 - *side0).norm(), (*next0 - *side0).norm(), (*next1 - *side1).norm()});
    if (!(spacing > 4.0) || !InImage(gray, *next0, spacing) || !InImage(gray, *next1, spacing))
      continue;
    auto shade = [&](double t) {
      const double normal = edge + outwards * t;
      return runs_along_j ? cell.Shade(gray, normal, a + 0.5) : cell.Shade(gray, a + 0.5, normal);
    };
    if (!visit(SideCell{cell, a, *next0, *next1, spacing, shade})) return false;
  }
  return true;
}

// The number of cells along `side` of a lattice of the given extent.
int CellsOnSide(int side, const std::array<int, 4>& extent) {
  return side < 2 ? extent[3] - extent[2] : extent[1] - extent[0];
}

// LatticeEvidence::board_edge[side] for a lattice of the given complete cells and extent.
bool SideIsBoardEdge(const cv::Mat& gray, const std::map<std::pair<int, int>, CellMap>& cells,
                     int side, const std::array<int, 4>& extent, int black_parity) {
  int tested = 0;
  const bool edge = VisitSideCells(gray, cells, side, extent, [&](const SideCell& c) {
    const auto inside = c.shade(-0.5), beyond = c.shade(0.5), margin = c.shade(1.5);
    if (!inside || !beyond || !margin) return true;
    ++tested;
    const bool inside_is_black = ((c.cell.i + c.cell.j) & 1) == black_parity;
    const float black = inside_is_black ? *inside : *beyond,
                white = inside_is_black ? *beyond : *inside;
    const double radius = std::max(2.5, 0.25 * c.spacing);
    return !(white - black < kMinContrast || *margin < white - 0.25f * (white - black) ||
             IsCheckerboardCorner(gray, c.next0, radius) ||
             IsCheckerboardCorner(gray, c.next1, radius));
  });
  return edge && tested >= 2 && 2 * tested >= CellsOnSide(side, extent);
}

// True when an X-junction lies near `predicted`, a lattice point extrapolated `spacing` px from its
// neighbours: at it, or where cornerSubPix moves it by less than a quarter of the spacing.
bool CornerNear(const cv::Mat& gray, const Eigen::Vector2d& predicted, double spacing,
                double radius) {
  if (IsCheckerboardCorner(gray, predicted, radius)) return true;
  const int half = std::max(2, static_cast<int>(0.25 * spacing));
  std::vector<cv::Point2f> corner = {cv::Point2f(predicted.x(), predicted.y())};
  cv::cornerSubPix(gray, corner, cv::Size(half, half), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 20, 0.01));
  const Eigen::Vector2d refined(corner[0].x, corner[0].y);
  return (refined - predicted).norm() < 0.25 * spacing &&
         IsCheckerboardCorner(gray, refined, radius);
}

// LatticeEvidence::continues[side], tested like SideIsBoardEdge.
bool SideContinues(const cv::Mat& gray, const std::map<std::pair<int, int>, CellMap>& cells,
                   int side, const std::array<int, 4>& extent) {
  int tested = 0, continued = 0;
  VisitSideCells(gray, cells, side, extent, [&](const SideCell& c) {
    ++tested;
    const double radius = std::max(2.5, 0.25 * c.spacing);
    continued += CornerNear(gray, c.next0, c.spacing, radius) &&
                 CornerNear(gray, c.next1, c.spacing, radius);
    return true;
  });
  return tested >= 2 && 2 * continued > tested;
}

// LatticeEvidence::corners_between for a lattice of the given complete cells.
bool CornersBetween(const cv::Mat& gray, const std::map<std::pair<int, int>, CellMap>& cells) {
  // Per position in a cell: 0 the middle of its edge along i, 1 along j, 2 its centre.
  int tested[3] = {0, 0, 0}, corners[3] = {0, 0, 0};
  for (const auto& [ij, cell] : cells) {
    const auto [i, j] = ij;
    const auto corner = cell.Pixel(i, j), along_i = cell.Pixel(i + 1, j),
               along_j = cell.Pixel(i, j + 1);
    if (!corner || !along_i || !along_j) continue;
    const double spacing = std::min((*along_i - *corner).norm(), (*along_j - *corner).norm());
    if (!(spacing >= 10.0)) continue;
    const double radius = 0.25 * spacing;
    const std::optional<Eigen::Vector2d> between[3] = {
        cell.Pixel(i + 0.5, j), cell.Pixel(i, j + 0.5), cell.Pixel(i + 0.5, j + 0.5)};
    for (int k = 0; k < 3; ++k) {
      if (!between[k] || !InImage(gray, *between[k], radius + 3.0)) continue;
      ++tested[k];
      corners[k] += IsCheckerboardCorner(gray, *between[k], radius);
    }
  }
  for (int k = 0; k < 3; ++k)
    if (tested[k] >= 2 && 2 * corners[k] > tested[k]) return true;
  return false;
}

}  // namespace

Lattice GrowLattice(const std::vector<Eigen::Vector2d>& features, int max_extent, int target,
                    const GrowerOptions& options) {
  if (features.size() < 4) return {};
  // Bucket size from the typical nearest-neighbour distance.
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
  Eigen::Vector2d lo = features[0], hi = features[0];
  for (const auto& f : features) {
    centroid += f;
    lo = lo.cwiseMin(f);
    hi = hi.cwiseMax(f);
  }
  centroid /= static_cast<double>(features.size());
  const double area = std::max((hi - lo).prod(), 1.0);
  const double cell = std::max(2.0, std::sqrt(area / static_cast<double>(features.size())));
  const FeatureIndex index(features, cell);

  std::vector<int> seeds(features.size());
  std::iota(seeds.begin(), seeds.end(), 0);
  std::sort(seeds.begin(), seeds.end(), [&](int a, int b) {
    return (features[a] - centroid).squaredNorm() < (features[b] - centroid).squaredNorm();
  });
  Lattice best;
  int tried = 0;
  std::vector<char> seed_used(features.size(), 0);
  for (int p : seeds) {
    if (tried >= options.max_seeds) break;
    if (seed_used[p]) continue;
    const std::vector<int> near = index.Neighbours(p, 6, 6.0 * cell);
    // Every seed square at p is tried, not only the first: two of p's nearest neighbours may span
    // a diagonal of the grid (a board foreshortened near a fisheye's rim), whose sheared lattice
    // outgrows the board's extent before it holds every point.
    for (size_t x = 0; x < near.size() && tried < options.max_seeds; ++x) {
      for (size_t y = x + 1; y < near.size() && tried < options.max_seeds; ++y) {
        const Eigen::Vector2d ea = features[near[x]] - features[p],
                              eb = features[near[y]] - features[p];
        const double crossing = Angle(ea, eb);
        const double ratio = ea.norm() / eb.norm();
        if (crossing < 0.6 || crossing > M_PI - 0.6 || ratio > 2.0 || ratio < 0.5) continue;
        const Eigen::Vector2d predicted = features[p] + ea + eb;
        std::vector<char> none(features.size(), 0);
        none[p] = none[near[x]] = none[near[y]] = 1;
        const int d =
            index.Nearest(predicted, options.search_radius * std::min(ea.norm(), eb.norm()), none);
        if (d < 0) continue;
        ++tried;
        Grower grower(features, index, max_extent, options);
        Lattice lattice = grower.Grow(p, near[x], near[y], d);
        for (const auto& [ij, pixel] : lattice) {
          (void)ij;
          // Features of a grown lattice would only regrow the same lattice.
          for (size_t f = 0; f < features.size(); ++f)
            if (features[f] == pixel) seed_used[f] = 1;
        }
        if (lattice.size() > best.size()) best = std::move(lattice);
        if (static_cast<int>(best.size()) >= target) return best;
      }
    }
  }
  return best;
}

std::vector<Eigen::Vector2d> FindSaddlePoints(const cv::Mat& gray, int max_points) {
  cv::Mat grey_float, smooth, lightly_smoothed, fxx, fyy, fxy;
  gray.convertTo(grey_float, CV_32F);
  cv::GaussianBlur(grey_float, smooth, cv::Size(0, 0), 1.5);
  cv::GaussianBlur(grey_float, lightly_smoothed, cv::Size(0, 0), 0.7);
  cv::Sobel(smooth, fxx, CV_32F, 2, 0, 3);
  cv::Sobel(smooth, fyy, CV_32F, 0, 2, 3);
  cv::Sobel(smooth, fxy, CV_32F, 1, 1, 3);
  // Saddle strength: minus the Hessian determinant, positive only at saddles.
  cv::Mat response = fxy.mul(fxy) - fxx.mul(fyy);
  cv::Mat dilated;
  cv::dilate(response, dilated, cv::Mat(), cv::Point(-1, -1), 2);
  double max_response;
  cv::minMaxLoc(response, nullptr, &max_response);
  if (!(max_response > 0)) return {};
  const float threshold = static_cast<float>(0.01 * max_response);
  std::vector<std::pair<float, cv::Point2f>> peaks;
  const int border = 4;
  for (int v = border; v < response.rows - border; ++v) {
    const float* r = response.ptr<float>(v);
    const float* d = dilated.ptr<float>(v);
    for (int u = border; u < response.cols - border; ++u)
      if (r[u] > threshold && r[u] >= d[u]) peaks.push_back({r[u], cv::Point2f(u, v)});
  }
  std::sort(peaks.begin(), peaks.end(),
            [](const auto& a, const auto& b) { return a.first > b.first; });
  if (static_cast<int>(peaks.size()) > max_points) peaks.resize(max_points);
  if (peaks.empty()) return {};
  // Each peak refined with a 7x7 and a 5x5 window: the larger one is steadier on large squares,
  // but on squares of 4 to 5 pixels (a distant board foreshortened in a catadioptric view) it
  // reaches the neighbouring corners and drifts off the junction.
  std::vector<cv::Point2f> corners[2];
  for (int w = 0; w < 2; ++w) {
    for (const auto& peak : peaks) corners[w].push_back(peak.second);
    cv::cornerSubPix(gray, corners[w], cv::Size(3 - w, 3 - w), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 20, 0.01));
  }
  std::vector<Eigen::Vector2d> result;
  for (size_t i = 0; i < peaks.size(); ++i) {
    // cornerSubPix may drift off a weak candidate; keep the first refinement that stayed near its
    // peak on an X-junction, and merge candidates that converged to the same corner.
    auto is_corner = [&](const cv::Point2f& c) {
      return cv::norm(c - peaks[i].second) <= 2.5 &&
             LooksLikeXCorner(lightly_smoothed, Eigen::Vector2d(c.x, c.y));
    };
    const cv::Point2f* kept = is_corner(corners[0][i])   ? &corners[0][i]
                              : is_corner(corners[1][i]) ? &corners[1][i]
                                                         : nullptr;
    if (kept == nullptr) continue;
    const Eigen::Vector2d p(kept->x, kept->y);
    bool duplicate = false;
    for (const auto& q : result)
      if ((q - p).squaredNorm() < 1.0) {
        duplicate = true;
        break;
      }
    if (!duplicate) result.push_back(p);
  }
  return result;
}

}  // namespace raycal

namespace raycal {

bool IsCheckerboardCorner(const cv::Mat& gray, const Eigen::Vector2d& pixel, double radius) {
  const int half = static_cast<int>(std::ceil(radius)) + 2;
  const cv::Rect window(static_cast<int>(pixel.x()) - half, static_cast<int>(pixel.y()) - half,
                        2 * half + 1, 2 * half + 1);
  if ((window & cv::Rect(0, 0, gray.cols, gray.rows)) != window) return false;
  cv::Mat patch;
  gray(window).convertTo(patch, CV_32F);
  return LooksLikeXCorner(patch, pixel - Eigen::Vector2d(window.x, window.y), {radius});
}

std::array<int, 4> LatticeExtent(const Lattice& lattice) {
  std::array<int, 4> extent = {INT_MAX, INT_MIN, INT_MAX, INT_MIN};
  for (const auto& [ij, pixel] : lattice) {
    (void)pixel;
    extent[0] = std::min(extent[0], ij.first);
    extent[1] = std::max(extent[1], ij.first);
    extent[2] = std::min(extent[2], ij.second);
    extent[3] = std::max(extent[3], ij.second);
  }
  return extent;
}

LatticeEvidence ExamineCheckerboardLattice(const cv::Mat& gray, const Lattice& lattice) {
  LatticeEvidence evidence;
  if (lattice.empty()) return evidence;
  const std::array<int, 4> extent = LatticeExtent(lattice);
  std::map<std::pair<int, int>, CellMap> cells;
  for (const auto& [ij, pixel] : lattice) {
    (void)pixel;
    if (const auto h = CellHomography(lattice, ij.first, ij.second))
      cells[ij] = CellMap{ij.first, ij.second, *h};
  }
  for (int side = 0; side < 4; ++side)
    evidence.continues[side] = SideContinues(gray, cells, side, extent);
  evidence.corners_between = CornersBetween(gray, cells);
  // The cells' shades by parity of i + j: two clearly different levels, nearly every cell on its
  // parity's side of the level between them (a checkerboard, not saddles of some other pattern).
  std::vector<float> shades[2];
  std::vector<std::pair<int, float>> shade_of_cell;
  for (const auto& [ij, cell] : cells) {
    if (const auto shade = cell.Shade(gray, ij.first + 0.5, ij.second + 0.5)) {
      const int parity = (ij.first + ij.second) & 1;
      shades[parity].push_back(*shade);
      shade_of_cell.push_back({parity, *shade});
    }
  }
  if (shades[0].empty() || shades[1].empty()) return evidence;
  float median[2];
  for (int parity = 0; parity < 2; ++parity) {
    std::vector<float>& s = shades[parity];
    std::nth_element(s.begin(), s.begin() + s.size() / 2, s.end());
    median[parity] = s[s.size() / 2];
  }
  if (std::abs(median[0] - median[1]) < kMinContrast) return evidence;
  const int black_parity = median[0] < median[1] ? 0 : 1;
  const float middle = 0.5f * (median[0] + median[1]);
  const auto misplaced = std::count_if(
      shade_of_cell.begin(), shade_of_cell.end(),
      [&](const auto& cell) { return (cell.second < middle) != (cell.first == black_parity); });
  if (10 * misplaced > static_cast<long>(shade_of_cell.size())) return evidence;
  evidence.black_parity = black_parity;
  for (int side = 0; side < 4; ++side)
    evidence.board_edge[side] = SideIsBoardEdge(gray, cells, side, extent, black_parity);
  return evidence;
}

}  // namespace raycal
