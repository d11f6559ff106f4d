#include "calib/generic_camera.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>

namespace raycal {

std::string CameraKindName(CameraKind kind) {
  switch (kind) {
    case CameraKind::kCentral:
      return "central";
    case CameraKind::kAxial:
      return "axial";
    case CameraKind::kNonCentral:
      return "noncentral";
  }
  return "central";
}

bool ParseCameraKind(const std::string& name, CameraKind* kind) {
  for (CameraKind k : {CameraKind::kCentral, CameraKind::kAxial, CameraKind::kNonCentral}) {
    if (name == CameraKindName(k)) {
      *kind = k;
      return true;
    }
  }
  return false;
}

PixelSpline PixelSpline::Layout(int width, int height, double knot_spacing_px) {
  PixelSpline spline;
  spline.knot_spacing_px = knot_spacing_px;
  spline.cols = static_cast<int>(std::ceil(width / knot_spacing_px)) + 3;
  spline.rows = static_cast<int>(std::ceil(height / knot_spacing_px)) + 3;
  spline.control.assign(static_cast<size_t>(spline.cols) * spline.rows, Eigen::Vector3d::Zero());
  return spline;
}

namespace {

// Uniform cubic B-spline basis on a span, t in [0, 1) (extrapolated outside), and d/dt.
void CubicBasis(double t, double b[4], double db[4]) {
  const double t2 = t * t;
  const double t3 = t2 * t;
  const double s = 1.0 - t;
  b[0] = s * s * s / 6.0;
  b[1] = (3.0 * t3 - 6.0 * t2 + 4.0) / 6.0;
  b[2] = (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) / 6.0;
  b[3] = t3 / 6.0;
  db[0] = -0.5 * s * s;
  db[1] = 0.5 * (3.0 * t2 - 4.0 * t);
  db[2] = 0.5 * (-3.0 * t2 + 2.0 * t + 1.0);
  db[3] = 0.5 * t2;
}

// Span index and local parameter along one axis with `spans` spans.
void Span(double x, double spacing, int spans, int* span, double* t) {
  const double s = (x + 0.5) / spacing;
  *span = std::clamp(static_cast<int>(std::floor(s)), 0, spans - 1);
  *t = s - *span;
}

}  // namespace

PixelSpline::Support PixelSpline::SupportAt(const Eigen::Vector2d& pixel) const {
  Support support;
  double tu, tv;
  Span(pixel.x(), knot_spacing_px, cols - 3, &support.col0, &tu);
  Span(pixel.y(), knot_spacing_px, rows - 3, &support.row0, &tv);
  double bu[4], dbu[4], bv[4], dbv[4];
  CubicBasis(tu, bu, dbu);
  CubicBasis(tv, bv, dbv);
  const double inv_h = 1.0 / knot_spacing_px;
  for (int j = 0; j < 4; ++j) {
    for (int i = 0; i < 4; ++i) {
      support.weight[j * 4 + i] = bu[i] * bv[j];
      support.d_weight_d_u[j * 4 + i] = dbu[i] * bv[j] * inv_h;
      support.d_weight_d_v[j * 4 + i] = bu[i] * dbv[j] * inv_h;
    }
  }
  return support;
}

Eigen::Vector3d PixelSpline::Evaluate(const Eigen::Vector2d& pixel) const {
  const Support support = SupportAt(pixel);
  Eigen::Vector3d value = Eigen::Vector3d::Zero();
  for (int j = 0; j < 4; ++j) {
    for (int i = 0; i < 4; ++i) {
      value += support.weight[j * 4 + i] * control[Index(support.col0 + i, support.row0 + j)];
    }
  }
  return value;
}

Eigen::Vector3d PixelSpline::Evaluate(const Eigen::Vector2d& pixel, Eigen::Vector3d* d_s_d_u,
                                      Eigen::Vector3d* d_s_d_v) const {
  const Support support = SupportAt(pixel);
  Eigen::Vector3d value = Eigen::Vector3d::Zero();
  d_s_d_u->setZero();
  d_s_d_v->setZero();
  for (int j = 0; j < 4; ++j) {
    for (int i = 0; i < 4; ++i) {
      const Eigen::Vector3d& c = control[Index(support.col0 + i, support.row0 + j)];
      value += support.weight[j * 4 + i] * c;
      *d_s_d_u += support.d_weight_d_u[j * 4 + i] * c;
      *d_s_d_v += support.d_weight_d_v[j * 4 + i] * c;
    }
  }
  return value;
}

bool ValidityMask::Contains(const Eigen::Vector2d& pixel) const {
  if (cell_px <= 0) return false;
  const double cx = std::floor((pixel.x() + 0.5) / cell_px);
  const double cy = std::floor((pixel.y() + 0.5) / cell_px);
  if (!(cx >= 0 && cy >= 0 && cx < cols && cy < rows)) return false;
  return cells[static_cast<size_t>(cy) * cols + static_cast<size_t>(cx)] != 0;
}

double ValidityMask::CalibratedFraction() const {
  if (cells.empty()) return 0.0;
  return static_cast<double>(std::count(cells.begin(), cells.end(), uint8_t{1})) / cells.size();
}

bool GenericCamera::Unproject(const Eigen::Vector2d& pixel, Ray* ray_in_cam) const {
  if (!(pixel.x() >= -0.5 && pixel.y() >= -0.5 && pixel.x() <= width - 0.5 &&
        pixel.y() <= height - 0.5) ||
      !mask.Contains(pixel) || directions.empty()) {
    return false;
  }
  const Eigen::Vector3d s = directions.Evaluate(pixel);
  const double norm = s.norm();
  if (!(norm > 1e-12)) return false;
  ray_in_cam->direction = s / norm;
  ray_in_cam->origin.setZero();
  if (!origins.empty()) {
    const Eigen::Vector3d o = origins.Evaluate(pixel);
    ray_in_cam->origin = o - o.dot(ray_in_cam->direction) * ray_in_cam->direction;
  }
  return true;
}

namespace {

// Direction residual of the inverse search: the pixel's ray direction minus the unit direction
// from the pixel's ray origin to the point. False where the spline value vanishes.
bool SearchResidual(const GenericCamera& camera, const Eigen::Vector3d& x_in_cam,
                    const Eigen::Vector2d& pixel, Eigen::Vector3d* residual) {
  const Eigen::Vector3d s = camera.directions.Evaluate(pixel);
  const Eigen::Vector3d o =
      camera.origins.empty() ? Eigen::Vector3d::Zero() : camera.origins.Evaluate(pixel);
  const Eigen::Vector3d to_point = x_in_cam - o;
  if (!(s.norm() > 1e-12) || !(to_point.norm() > 1e-12)) return false;
  *residual = s.normalized() - to_point.normalized();
  return true;
}

}  // namespace

bool GenericCamera::Project(const Eigen::Vector3d& x_in_cam, const ProjectOptions& options,
                            Eigen::Vector2d* pixel) const {
  if (samples.empty() || directions.empty() || !x_in_cam.allFinite()) return false;
  // The starting sample: the one whose ray points closest to x_in_cam.
  double best_cos = -2.0;
  Eigen::Vector2d p = samples.front().pixel;
  for (const RaySample& sample : samples) {
    const Eigen::Vector3d to_point = x_in_cam - sample.ray.origin;
    const double n = to_point.norm();
    if (!(n > 0.0)) continue;
    const double c = sample.ray.direction.dot(to_point) / n;
    if (c > best_cos) {
      best_cos = c;
      p = sample.pixel;
    }
  }
  if (best_cos <= 0.0) return false;

  Eigen::Vector3d r;
  if (!SearchResidual(*this, x_in_cam, p, &r)) return false;
  double cost = r.squaredNorm();
  constexpr double kStep = 1e-3;  // pixels, for the numeric Jacobian (the spline is a polynomial)
  bool converged = std::sqrt(cost) < options.tolerance_rad;
  for (int iteration = 0; iteration < options.max_iterations && !converged; ++iteration) {
    Eigen::Matrix<double, 3, 2> jacobian;
    for (int axis = 0; axis < 2; ++axis) {
      Eigen::Vector2d delta = Eigen::Vector2d::Zero();
      delta[axis] = kStep;
      Eigen::Vector3d r_plus, r_minus;
      if (!SearchResidual(*this, x_in_cam, p + delta, &r_plus) ||
          !SearchResidual(*this, x_in_cam, p - delta, &r_minus)) {
        return false;
      }
      jacobian.col(axis) = (r_plus - r_minus) / (2.0 * kStep);
    }
    const Eigen::Matrix2d normal = jacobian.transpose() * jacobian;
    if (!(std::abs(normal.determinant()) > 1e-300)) return false;
    Eigen::Vector2d step = -normal.ldlt().solve(jacobian.transpose() * r);
    // Step halving keeps the search from jumping across the image on a flat stretch.
    bool improved = false;
    for (int halving = 0; halving < 20 && !improved; ++halving, step *= 0.5) {
      Eigen::Vector3d r_new;
      const Eigen::Vector2d next = p + step;
      const double margin = directions.knot_spacing_px;  // no wandering into the extrapolation
      const bool inside = next.x() > -0.5 - margin && next.y() > -0.5 - margin &&
                          next.x() < width - 0.5 + margin && next.y() < height - 0.5 + margin;
      if (inside && SearchResidual(*this, x_in_cam, next, &r_new) && r_new.squaredNorm() < cost) {
        p += step;
        r = r_new;
        cost = r.squaredNorm();
        improved = true;
      }
    }
    converged = std::sqrt(cost) < options.tolerance_rad || (improved && step.norm() < 1e-10);
    if (!improved) break;
  }
  // Half-angle chord below tolerance: converged; a flat minimum away from zero is a point the
  // calibrated rays do not reach.
  if (!(std::sqrt(cost) < std::max(options.tolerance_rad, 1e-7))) return false;
  if (!(p.x() >= -0.5 && p.y() >= -0.5 && p.x() <= width - 0.5 && p.y() <= height - 0.5) ||
      !mask.Contains(p)) {
    return false;
  }
  *pixel = p;
  return true;
}

bool GenericCamera::IsValid(std::string* error) const {
  auto fail = [&](const std::string& message) {
    *error = message;
    return false;
  };
  if (width <= 0 || height <= 0) return fail("the model's image size is not positive");
  auto spline_ok = [&](const PixelSpline& s) {
    return s.knot_spacing_px > 0.0 && s.cols >= 4 && s.rows >= 4 &&
           s.control.size() == static_cast<size_t>(s.cols) * s.rows;
  };
  if (!spline_ok(directions)) return fail("the model's direction interpolant is missing or malformed");
  const PixelSpline expected = PixelSpline::Layout(width, height, directions.knot_spacing_px);
  if (expected.cols != directions.cols || expected.rows != directions.rows) {
    return fail("the model's direction interpolant does not cover the image size");
  }
  if (!origins.empty() && (origins.cols != directions.cols || origins.rows != directions.rows ||
                           origins.knot_spacing_px != directions.knot_spacing_px ||
                           origins.control.size() != directions.control.size())) {
    return fail("the model's origin interpolant does not match its direction interpolant");
  }
  if (kind == CameraKind::kCentral && !origins.empty()) {
    return fail("a central model has an origin interpolant");
  }
  if (mask.cell_px <= 0 || mask.cells.size() != static_cast<size_t>(mask.cols) * mask.rows ||
      mask.cols * mask.cell_px < width || mask.rows * mask.cell_px < height) {
    return fail("the model's validity mask does not cover the image size");
  }
  return true;
}

bool FitDirectionSpline(const std::vector<DirectionObservation>& observations,
                        double curvature_penalty, PixelSpline* spline, std::string* error) {
  const int n = static_cast<int>(spline->control.size());
  if (observations.empty()) {
    *error = "no observations to fit the interpolant to";
    return false;
  }
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(observations.size() * 256 + static_cast<size_t>(n) * 40);
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(n, 3);
  for (const DirectionObservation& obs : observations) {
    const PixelSpline::Support support = spline->SupportAt(obs.pixel);
    int index[16];
    for (int j = 0; j < 4; ++j) {
      for (int i = 0; i < 4; ++i) index[j * 4 + i] = spline->Index(support.col0 + i, support.row0 + j);
    }
    for (int a = 0; a < 16; ++a) {
      rhs.row(index[a]) += support.weight[a] * obs.direction.transpose();
      for (int b = 0; b < 16; ++b) {
        triplets.emplace_back(index[a], index[b], support.weight[a] * support.weight[b]);
      }
    }
  }
  auto add_term = [&](const auto& indices, const auto& coefficients) {
    for (size_t a = 0; a < indices.size(); ++a) {
      for (size_t b = 0; b < indices.size(); ++b) {
        triplets.emplace_back(indices[a], indices[b],
                              curvature_penalty * coefficients[a] * coefficients[b]);
      }
    }
  };
  if (curvature_penalty > 0.0) ForEachCurvatureTerm(*spline, add_term);
  Eigen::SparseMatrix<double> normal(n, n);
  normal.setFromTriplets(triplets.begin(), triplets.end());
  const double ridge = 1e-10 * std::max(1.0, normal.diagonal().mean());
  for (int i = 0; i < n; ++i) normal.coeffRef(i, i) += ridge;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(normal);
  if (solver.info() != Eigen::Success) {
    *error = "the interpolant's least-squares system is singular";
    return false;
  }
  const Eigen::MatrixXd solution = solver.solve(rhs);
  if (solver.info() != Eigen::Success || !solution.allFinite()) {
    *error = "the interpolant's least-squares system could not be solved";
    return false;
  }
  for (int i = 0; i < n; ++i) spline->control[i] = solution.row(i).transpose();
  return true;
}

}  // namespace raycal
