#include "calib/board_interpolation.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>

namespace raycal {
namespace {

constexpr int kCorners = 4;
// Cell corner offsets (row, col) in the order of Cell::corner_pixel.
constexpr int kCornerRow[kCorners] = {0, 0, 1, 1};
constexpr int kCornerCol[kCorners] = {0, 1, 1, 0};

int NumMonomials(int degree) { return (degree + 1) * (degree + 2) / 2; }

// The monomials x^i y^j, i + j <= degree, of a normalised pixel.
Eigen::VectorXd Lift(const Eigen::Vector2d& x, int degree) {
  Eigen::VectorXd chi(NumMonomials(degree));
  int k = 0;
  for (int total = 0; total <= degree; ++total)
    for (int j = 0; j <= total; ++j) chi[k++] = std::pow(x.x(), total - j) * std::pow(x.y(), j);
  return chi;
}

double Cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}

bool InTriangle(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                const Eigen::Vector2d& c) {
  const double d1 = Cross(b - a, p - a), d2 = Cross(c - b, p - b), d3 = Cross(a - c, p - c);
  const bool has_negative = d1 < 0 || d2 < 0 || d3 < 0;
  const bool has_positive = d1 > 0 || d2 > 0 || d3 > 0;
  return !(has_negative && has_positive);
}

// Fits x_in_board ~ M * Lift(normalised pixel) by the direct linear transform on normalised pixels
// and board points; false when the points do not determine M (too few, degenerate layout).
bool FitRationalMap(const std::vector<Eigen::Vector2d>& pixels,
                    const std::vector<Eigen::Vector2d>& boards, int degree,
                    Eigen::Matrix<double, 3, Eigen::Dynamic>* board_from_lifted,
                    Eigen::Vector2d* pixel_center, double* pixel_scale) {
  const int n = static_cast<int>(pixels.size());
  const int k = NumMonomials(degree);
  if (n * 2 < 3 * k - 1) return false;
  auto normaliser = [](const std::vector<Eigen::Vector2d>& points, Eigen::Vector2d* center,
                       double* scale) {
    *center = Eigen::Vector2d::Zero();
    for (const auto& p : points) *center += p;
    *center /= static_cast<double>(points.size());
    double spread = 0.0;
    for (const auto& p : points) spread += (p - *center).norm();
    spread /= static_cast<double>(points.size());
    if (!(spread > 0.0)) return false;
    *scale = 1.0 / spread;
    return true;
  };
  Eigen::Vector2d board_center;
  double board_scale;
  if (!normaliser(pixels, pixel_center, pixel_scale) ||
      !normaliser(boards, &board_center, &board_scale))
    return false;

  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(2 * n, 3 * k);
  for (int i = 0; i < n; ++i) {
    const Eigen::VectorXd chi = Lift((pixels[i] - *pixel_center) * *pixel_scale, degree);
    const Eigen::Vector2d b = (boards[i] - board_center) * board_scale;
    a.block(2 * i, 0, 1, k) = chi.transpose();
    a.block(2 * i, 2 * k, 1, k) = -b.x() * chi.transpose();
    a.block(2 * i + 1, k, 1, k) = chi.transpose();
    a.block(2 * i + 1, 2 * k, 1, k) = -b.y() * chi.transpose();
  }
  // A square system gets a zero row so that the SVD exposes the whole null space.
  if (a.rows() < a.cols()) a.conservativeResizeLike(Eigen::MatrixXd::Zero(a.cols(), a.cols()));
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeFullV);
  const Eigen::VectorXd& sigma = svd.singularValues();
  const int last = static_cast<int>(sigma.size()) - 1;
  // A second (near) null vector means the points leave M undetermined.
  if (!(sigma[last - 1] > 1e-9 * sigma[0])) return false;
  const Eigen::VectorXd m = svd.matrixV().col(last);
  Eigen::Matrix<double, 3, Eigen::Dynamic> normalised(3, k);
  for (int r = 0; r < 3; ++r) normalised.row(r) = m.segment(r * k, k).transpose();
  // Undo the board normalisation: x_in_board = board_center + normalised_board / board_scale.
  Eigen::Matrix3d board_from_normalised;
  board_from_normalised << 1.0 / board_scale, 0.0, board_center.x(), 0.0, 1.0 / board_scale,
      board_center.y(), 0.0, 0.0, 1.0;
  *board_from_lifted = board_from_normalised * normalised;
  return board_from_lifted->allFinite();
}

}  // namespace

BoardInterpolator::BoardInterpolator(const Board& board, const ImageMatches& detected)
    : board_(board) {
  const int cols = board.PointCols(), rows = board.PointRows();
  if (cols < 2 || rows < 2) return;
  std::vector<int> match_of_point(board.NumPoints(), -1);
  for (int i = 0; i < static_cast<int>(detected.matches.size()); ++i) {
    const int id = detected.matches[i].point_id;
    if (id >= 0 && id < board.NumPoints() && match_of_point[id] < 0 &&
        detected.matches[i].pixel.allFinite())
      match_of_point[id] = i;
  }
  auto pixel_of = [&](int row, int col) -> const Eigen::Vector2d* {
    if (row < 0 || row >= rows || col < 0 || col >= cols) return nullptr;
    const int m = match_of_point[row * cols + col];
    return m < 0 ? nullptr : &detected.matches[m].pixel;
  };

  for (int row = 0; row + 1 < rows; ++row) {
    for (int col = 0; col + 1 < cols; ++col) {
      Cell cell;
      cell.row = row;
      cell.col = col;
      std::vector<Eigen::Vector2d> pixels, units;
      bool complete = true;
      for (int c = 0; c < kCorners && complete; ++c) {
        const Eigen::Vector2d* pixel = pixel_of(row + kCornerRow[c], col + kCornerCol[c]);
        if (pixel == nullptr) {
          complete = false;
          break;
        }
        cell.corner_pixel[c] = *pixel;
        cell.corner_board[c] =
            board.PointInBoard((row + kCornerRow[c]) * cols + col + kCornerCol[c]);
        pixels.push_back(*pixel);
        units.emplace_back(kCornerCol[c], kCornerRow[c]);
      }
      if (!complete) continue;
      Eigen::Matrix<double, 3, Eigen::Dynamic> unit_from_lifted;
      Eigen::Vector2d center;
      double scale;
      if (!FitRationalMap(pixels, units, 1, &unit_from_lifted, &center, &scale)) continue;
      // Lift() of degree 1 is (1, x, y): fold the normalisation into a plain pixel homography.
      Eigen::Matrix3d lifted_from_pixel;
      lifted_from_pixel << 0.0, 0.0, 1.0, scale, 0.0, -scale * center.x(), 0.0, scale,
          -scale * center.y();
      cell.unit_from_pixel = unit_from_lifted * lifted_from_pixel;
      cells_.push_back(cell);
    }
  }
  if (cells_.empty()) return;

  // Bucket grid: buckets about one cell wide.
  bounds_min_ = Eigen::Vector2d::Constant(std::numeric_limits<double>::max());
  bounds_max_ = Eigen::Vector2d::Constant(std::numeric_limits<double>::lowest());
  double extent_sum = 0.0;
  for (const Cell& cell : cells_) {
    Eigen::Vector2d lo = cell.corner_pixel[0], hi = cell.corner_pixel[0];
    for (const auto& p : cell.corner_pixel) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    bounds_min_ = bounds_min_.cwiseMin(lo);
    bounds_max_ = bounds_max_.cwiseMax(hi);
    extent_sum += (hi - lo).maxCoeff();
  }
  const Eigen::Vector2d span = bounds_max_ - bounds_min_;
  bucket_size_ = std::max(extent_sum / static_cast<double>(cells_.size()), 1e-6);
  // Bounded so that a few huge cells (a wild detection) cannot exhaust memory.
  bucket_size_ = std::max(bucket_size_, span.maxCoeff() / 1024.0);
  buckets_x_ = static_cast<int>(span.x() / bucket_size_) + 1;
  buckets_y_ = static_cast<int>(span.y() / bucket_size_) + 1;
  buckets_.assign(static_cast<size_t>(buckets_x_) * buckets_y_, {});
  for (int i = 0; i < static_cast<int>(cells_.size()); ++i) {
    Eigen::Vector2d lo = cells_[i].corner_pixel[0], hi = lo;
    for (const auto& p : cells_[i].corner_pixel) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    const int x0 = static_cast<int>((lo.x() - bounds_min_.x()) / bucket_size_);
    const int x1 = static_cast<int>((hi.x() - bounds_min_.x()) / bucket_size_);
    const int y0 = static_cast<int>((lo.y() - bounds_min_.y()) / bucket_size_);
    const int y1 = static_cast<int>((hi.y() - bounds_min_.y()) / bucket_size_);
    for (int by = y0; by <= std::min(y1, buckets_y_ - 1); ++by)
      for (int bx = x0; bx <= std::min(x1, buckets_x_ - 1); ++bx)
        buckets_[static_cast<size_t>(by) * buckets_x_ + bx].push_back(i);
  }
}

bool BoardInterpolator::InCell(const Cell& cell, const Eigen::Vector2d& pixel) const {
  const auto& p = cell.corner_pixel;
  return InTriangle(pixel, p[0], p[1], p[2]) || InTriangle(pixel, p[0], p[2], p[3]);
}

bool BoardInterpolator::CellCoordinates(const Cell& cell, const Eigen::Vector2d& pixel,
                                        Eigen::Vector2d* x_in_board) const {
  const Eigen::Vector3d h = cell.unit_from_pixel * Eigen::Vector3d(pixel.x(), pixel.y(), 1.0);
  if (!(std::abs(h.z()) > 0.0)) return false;
  const double s = h.x() / h.z(), t = h.y() / h.z();
  const auto& b = cell.corner_board;
  const Eigen::Vector2d x = b[0] + s * (b[1] - b[0]) + t * (b[3] - b[0]);
  if (!x.allFinite()) return false;
  *x_in_board = x;
  return true;
}

bool BoardInterpolator::Interpolate(const Eigen::Vector2d& pixel,
                                    Eigen::Vector2d* x_in_board) const {
  if (cells_.empty() || !pixel.allFinite()) return false;
  const Eigen::Vector2d offset = pixel - bounds_min_;
  if ((offset.array() < 0.0).any() || (pixel.array() > bounds_max_.array()).any()) return false;
  const int bx = std::min(static_cast<int>(offset.x() / bucket_size_), buckets_x_ - 1);
  const int by = std::min(static_cast<int>(offset.y() / bucket_size_), buckets_y_ - 1);
  const std::vector<int>& candidates = buckets_[static_cast<size_t>(by) * buckets_x_ + bx];
  // Cells were appended in row-major order, so the first hit is the first cell in that order.
  for (int i : candidates)
    if (InCell(cells_[i], pixel)) return CellCoordinates(cells_[i], pixel, x_in_board);
  return false;
}

}  // namespace raycal
