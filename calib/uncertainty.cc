#include "calib/uncertainty.h"

#include <Eigen/CholmodSupport>
#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <algorithm>
#include <cmath>
#include <random>

#include "calib/generic_camera.h"

namespace raycal {
namespace {

constexpr double kDegPerRad = 180.0 / M_PI;
// Random probes of Hutchinson's trace estimator for the effective parameter count.
constexpr int kTraceProbes = 24;
// Cells whose tangent Jacobians are solved for at once.
constexpr int kCellsPerBatch = 64;

// The tangent basis (t1, t2) of the unit direction `d`, and the Jacobian rows of d's tangent
// components by the control points at `pixel`: t_k^T (I - d d^T) / |s| W = t_k^T W / |s|.
// Calls add(row_k, control_component, value).
template <typename Add>
void TangentRows(const PixelSpline& spline, const Eigen::Vector2d& pixel, const Eigen::Vector3d& s,
                 Add&& add) {
  const double norm = s.norm();
  const Eigen::Vector3d d = s / norm;
  const Eigen::Vector3d t1 = d.unitOrthogonal();
  const Eigen::Vector3d t[2] = {t1, d.cross(t1)};
  const PixelSpline::Support support = spline.SupportAt(pixel);
  for (int j = 0; j < 4; ++j) {
    for (int i = 0; i < 4; ++i) {
      const int index = spline.Index(support.col0 + i, support.row0 + j);
      const double weight = support.weight[j * 4 + i] / norm;
      for (int r = 0; r < 2; ++r) {
        for (int k = 0; k < 3; ++k) add(r, 3 * index + k, weight * t[r][k]);
      }
    }
  }
}

}  // namespace

int RayUncertainty::CellOf(const Eigen::Vector2d& pixel) const {
  if (cell_px <= 0) return -1;
  const double cx = std::floor((pixel.x() + 0.5) / cell_px);
  const double cy = std::floor((pixel.y() + 0.5) / cell_px);
  if (!(cx >= 0 && cy >= 0 && cx < cols && cy < rows)) return -1;
  return static_cast<int>(cy) * cols + static_cast<int>(cx);
}

Eigen::Vector2d RayUncertainty::CellCentre(int cx, int cy, int width, int height) const {
  return {std::min((cx + 0.5) * cell_px - 0.5, width - 0.5),
          std::min((cy + 0.5) * cell_px - 0.5, height - 0.5)};
}

double RayUncertainty::RegionFraction() const {
  if (region.empty()) return 0.0;
  return static_cast<double>(std::count(region.begin(), region.end(), uint8_t{1})) / region.size();
}

bool RayUncertainty::IsValid(int width, int height, std::string* error) const {
  auto fail = [&](const std::string& message) {
    *error = message;
    return false;
  };
  if (cell_px <= 0 || cols <= 0 || rows <= 0 || static_cast<int64_t>(cols) * cell_px < width ||
      static_cast<int64_t>(rows) * cell_px < height ||
      static_cast<int64_t>(cols - 1) * cell_px >= width ||
      static_cast<int64_t>(rows - 1) * cell_px >= height) {
    return fail("the uncertainty map's cells do not cover the image size");
  }
  const size_t cells = static_cast<size_t>(cols) * rows;
  if (std_deg.size() != cells || region.size() != cells) {
    return fail("the uncertainty map has " + std::to_string(std_deg.size()) + " values and " +
                std::to_string(region.size()) +
                " region cells, expected cols x rows = " + std::to_string(cells));
  }
  if (!(std::isfinite(noise_deg) && noise_deg >= 0.0 && noise_deg <= 180.0)) {
    return fail("the uncertainty's noise_deg is not an angle from 0 to 180 degrees");
  }
  for (size_t i = 0; i < cells; ++i) {
    if (!(std::isfinite(std_deg[i]) && std_deg[i] >= 0.0)) {
      return fail("the uncertainty map's value " + std::to_string(i) +
                  " is not a finite angle of 0 degrees or more");
    }
    if (region[i] > 1 || (region[i] == 1 && !(std_deg[i] < noise_deg))) {
      return fail("the uncertainty region's cell " + std::to_string(i) +
                  " is not 0 or 1, or is 1 where the map is not below noise_deg");
    }
  }
  return true;
}

bool ComputeRayUncertainty(const std::vector<DirectionObservation>& observations,
                           const GenericCamera& camera, RayUncertainty* uncertainty,
                           std::string* error) {
  const PixelSpline& spline = camera.directions;
  const int n = 3 * static_cast<int>(spline.control.size());
  if (spline.empty() || camera.mask.cell_px <= 0) {
    *error = "the model has no direction interpolant or validity mask";
    return false;
  }
  // J: the angle rows (two per observation); the gauge rows fix the scale of s, which angles do
  // not see (one per observation, the relative change of |s|, without noise).
  std::vector<Eigen::Triplet<double>> angle, gauge;
  angle.reserve(observations.size() * 96);
  gauge.reserve(observations.size() * 48);
  double residual_sum = 0.0;
  int used = 0;
  for (const DirectionObservation& o : observations) {
    const Eigen::Vector3d s = spline.Evaluate(o.pixel);
    if (!(s.norm() > 1e-12) || !s.allFinite() || !o.direction.allFinite()) continue;
    const Eigen::Vector3d d = s.normalized();
    const Eigen::Vector3d observed = o.direction.normalized();
    residual_sum += (observed - d * d.dot(observed)).squaredNorm();
    TangentRows(spline, o.pixel, s, [&](int r, int column, double value) {
      angle.emplace_back(2 * used + r, column, value);
    });
    const PixelSpline::Support support = spline.SupportAt(o.pixel);
    for (int j = 0; j < 4; ++j) {
      for (int i = 0; i < 4; ++i) {
        const int index = spline.Index(support.col0 + i, support.row0 + j);
        const double weight = kLiftingWeight * support.weight[j * 4 + i] / s.norm();
        for (int k = 0; k < 3; ++k) gauge.emplace_back(used, 3 * index + k, weight * d[k]);
      }
    }
    ++used;
  }
  if (used == 0) {
    *error = "no observation has a ray in the model";
    return false;
  }
  Eigen::SparseMatrix<double> j_angle(2 * used, n), j_gauge(used, n);
  j_angle.setFromTriplets(angle.begin(), angle.end());
  j_gauge.setFromTriplets(gauge.begin(), gauge.end());
  const Eigen::SparseMatrix<double> data = j_angle.transpose() * j_angle;
  std::vector<Eigen::Triplet<double>> curvature;
  ForEachCurvatureTerm(spline, [&](const auto& indices, const auto& coefficients) {
    for (size_t p = 0; p < indices.size(); ++p) {
      for (size_t q = 0; q < indices.size(); ++q) {
        for (int k = 0; k < 3; ++k) {
          curvature.emplace_back(3 * indices[p] + k, 3 * indices[q] + k,
                                 coefficients[p] * coefficients[q]);
        }
      }
    }
  });
  Eigen::SparseMatrix<double> penalty(n, n), identity(n, n);
  penalty.setFromTriplets(curvature.begin(), curvature.end());
  identity.setIdentity();
  Eigen::SparseMatrix<double> normal = data +
                                       Eigen::SparseMatrix<double>(j_gauge.transpose() * j_gauge) +
                                       camera.curvature_penalty * penalty;
  normal += 1e-10 * std::max(1.0, normal.diagonal().mean()) * identity;
  Eigen::CholmodSupernodalLLT<Eigen::SparseMatrix<double>> solver;
  solver.compute(normal);
  if (solver.info() != Eigen::Success) {
    *error = "the interpolant's normal equations cannot be factorised for the uncertainty";
    return false;
  }

  // The effective parameter count p_eff = trace(A^-1 J^T J), E[z^T A^-1 J^T J z] over Rademacher z.
  std::mt19937 random(20261218);
  std::bernoulli_distribution coin(0.5);
  Eigen::MatrixXd probes(n, kTraceProbes);
  for (int c = 0; c < kTraceProbes; ++c) {
    for (int r = 0; r < n; ++r) probes(r, c) = coin(random) ? 1.0 : -1.0;
  }
  const Eigen::MatrixXd data_probes = data * probes;
  const Eigen::MatrixXd solved = solver.solve(data_probes);
  const double effective = (probes.cwiseProduct(solved)).sum() / kTraceProbes;
  const double dof = 2.0 * used - effective;
  if (!(dof >= 1.0)) {
    *error = "too few observations (" + std::to_string(used) + ") for the " +
             std::to_string(static_cast<int>(std::lround(effective))) +
             " effective parameters of the interpolant to estimate their noise";
    return false;
  }
  const double sigma2 = residual_sum / dof;  // per tangent component, radians^2

  RayUncertainty out;
  const int mask_cells = camera.mask.cols * camera.mask.rows;
  int factor = 1;
  while (static_cast<int64_t>(mask_cells) >
         static_cast<int64_t>(kMaxUncertaintyCells) * factor * factor) {
    ++factor;
  }
  out.cell_px = camera.mask.cell_px * factor;
  out.cols = (camera.width + out.cell_px - 1) / out.cell_px;
  out.rows = (camera.height + out.cell_px - 1) / out.cell_px;
  out.noise_deg = std::sqrt(2.0 * sigma2) * kDegPerRad;
  const int cells = out.cols * out.rows;
  out.std_deg.assign(cells, 0.0);
  out.region.assign(cells, 0);
  for (int first = 0; first < cells; first += kCellsPerBatch) {
    const int count = std::min(kCellsPerBatch, cells - first);
    // G^T of every cell of the batch, two columns per cell.
    std::vector<Eigen::Triplet<double>> rows;
    std::vector<bool> has_ray(count, false);
    for (int c = 0; c < count; ++c) {
      const int cell = first + c;
      const Eigen::Vector2d centre =
          out.CellCentre(cell % out.cols, cell / out.cols, camera.width, camera.height);
      const Eigen::Vector3d s = spline.Evaluate(centre);
      if (!(s.norm() > 1e-12) || !s.allFinite()) continue;
      has_ray[c] = true;
      TangentRows(spline, centre, s, [&](int r, int column, double value) {
        rows.emplace_back(column, 2 * c + r, value);
      });
    }
    Eigen::SparseMatrix<double> g_t(n, 2 * count);
    g_t.setFromTriplets(rows.begin(), rows.end());
    const Eigen::MatrixXd y = solver.solve(Eigen::MatrixXd(g_t));  // A^-1 G^T
    const Eigen::MatrixXd data_y = data * y;
    for (int c = 0; c < count; ++c) {
      const int cell = first + c;
      if (!has_ray[c]) {  // no ray: nothing known, outside the region
        out.std_deg[cell] = 180.0;
        continue;
      }
      const double variance = sigma2 * (y.col(2 * c).dot(data_y.col(2 * c)) +
                                        y.col(2 * c + 1).dot(data_y.col(2 * c + 1)));
      out.std_deg[cell] = std::sqrt(std::max(0.0, variance)) * kDegPerRad;
      const Eigen::Vector2d centre =
          out.CellCentre(cell % out.cols, cell / out.cols, camera.width, camera.height);
      out.region[cell] = camera.mask.Contains(centre) && out.std_deg[cell] < out.noise_deg;
    }
  }
  *uncertainty = std::move(out);
  return true;
}

}  // namespace raycal
