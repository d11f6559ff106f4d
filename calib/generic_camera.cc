#include "calib/generic_camera.h"

#include <Eigen/CholmodSupport>
#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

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

Eigen::Vector3d DirectionBase::Value(const Eigen::Vector2d& pixel) const {
  Eigen::Vector3d d;
  if (!camera.Unproject(pixel, &d)) return Eigen::Vector3d::Zero();
  const double scale = d.z() + lifting_xi;
  if (!(scale > 1e-6)) return Eigen::Vector3d::Zero();
  return spline_from_camera * (d / scale);
}

Eigen::Vector3d DirectionBase::Value(const Eigen::Vector2d& pixel, Eigen::Vector3d* d_b_d_u,
                                     Eigen::Vector3d* d_b_d_v) const {
  constexpr double kStep = 1e-3;  // pixels
  const Eigen::Vector2d du(kStep, 0.0), dv(0.0, kStep);
  *d_b_d_u = (Value(pixel + du) - Value(pixel - du)) / (2.0 * kStep);
  *d_b_d_v = (Value(pixel + dv) - Value(pixel - dv)) / (2.0 * kStep);
  return Value(pixel);
}

void PixelSpline::Rotate(const Eigen::Matrix3d& rotation) {
  for (Eigen::Vector3d& c : control) c = rotation * c;
  if (base) {
    auto turned = std::make_shared<DirectionBase>(*base);
    turned->spline_from_camera = rotation * base->spline_from_camera;
    base = std::move(turned);
  }
}

Eigen::Vector3d PixelSpline::Evaluate(const Eigen::Vector2d& pixel) const {
  return EvaluateControls(pixel) + BaseAt(pixel);
}

Eigen::Vector3d PixelSpline::EvaluateControls(const Eigen::Vector2d& pixel) const {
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
  if (base) value = base->Value(pixel, d_s_d_u, d_s_d_v);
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

bool GenericCamera::Answers(const Eigen::Vector2d& pixel, Reach reach) const {
  if (!(pixel.x() >= -0.5 && pixel.y() >= -0.5 && pixel.x() <= width - 0.5 &&
        pixel.y() <= height - 0.5) ||
      directions.empty()) {
    return false;
  }
  return mask.Contains(pixel) || (reach == Reach::kExtended && Extends());
}

bool GenericCamera::Unproject(const Eigen::Vector2d& pixel, Ray* ray_in_cam, Reach reach) const {
  if (!Answers(pixel, reach)) return false;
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
// from the pixel's ray origin to the point. False where the field value vanishes.
bool SearchResidual(const Eigen::Vector3d& s, const Eigen::Vector3d& o,
                    const Eigen::Vector3d& x_in_cam, Eigen::Vector3d* residual) {
  const Eigen::Vector3d to_point = x_in_cam - o;
  if (!(s.norm() > 1e-12) || !(to_point.norm() > 1e-12)) return false;
  *residual = s.normalized() - to_point.normalized();
  return true;
}

}  // namespace

bool GenericCamera::Project(const Eigen::Vector3d& x_in_cam, const ProjectOptions& options,
                            Eigen::Vector2d* pixel) const {
  if (samples.empty() || directions.empty() || !x_in_cam.allFinite()) return false;
  // A central camera sees only the point's direction: scaled so that its largest coordinate is 1,
  // the norms below neither overflow (1e160) nor underflow (1e-160).
  auto project = [&](const Eigen::Vector3d& x) {
    if (ProjectPoint(x, options, pixel)) return true;
    if (!options.start_pixel.allFinite()) return false;
    ProjectOptions from_rays = options;
    from_rays.start_pixel.setConstant(std::numeric_limits<double>::quiet_NaN());
    return ProjectPoint(x, from_rays, pixel);
  };
  if (origins.empty()) {
    const double largest = x_in_cam.cwiseAbs().maxCoeff();
    if (!(largest > 0.0)) return false;
    return project(x_in_cam / largest);
  }
  return project(x_in_cam);
}

bool GenericCamera::ProjectPoint(const Eigen::Vector3d& x_in_cam, const ProjectOptions& options,
                                 Eigen::Vector2d* pixel) const {
  auto residual_at = [&](const Eigen::Vector2d& p, Eigen::Vector3d* r) {
    return SearchResidual(directions.Evaluate(p),
                          origins.empty() ? Eigen::Vector3d::Zero() : origins.Evaluate(p), x_in_cam,
                          r);
  };
  // The start: the caller's, or the sample whose ray points closest to x_in_cam.
  Eigen::Vector2d p = options.start_pixel;
  if (!p.allFinite()) {
    double best_cos = -2.0;
    p = samples.front().pixel;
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
  }

  Eigen::Vector3d r;
  if (!residual_at(p, &r)) return false;
  double cost = r.squaredNorm();
  constexpr double kStep = 1e-3;  // pixels, for the numeric Jacobian (the spline is a polynomial)
  bool converged = std::sqrt(cost) < options.tolerance_rad;
  for (int iteration = 0; iteration < options.max_iterations && !converged; ++iteration) {
    Eigen::Matrix<double, 3, 2> jacobian;
    for (int axis = 0; axis < 2; ++axis) {
      Eigen::Vector2d delta = Eigen::Vector2d::Zero();
      delta[axis] = kStep;
      Eigen::Vector3d r_plus, r_minus;
      if (!residual_at(p + delta, &r_plus) || !residual_at(p - delta, &r_minus)) {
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
      if (inside && residual_at(next, &r_new) && r_new.squaredNorm() < cost) {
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
  if (!Answers(p, options.reach)) return false;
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
  if (!spline_ok(directions))
    return fail("the model's direction interpolant is missing or malformed");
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

bool LiftingAdmissible(const std::vector<DirectionObservation>& observations, double xi) {
  return std::all_of(observations.begin(), observations.end(), [xi](const DirectionObservation& o) {
    return o.direction.normalized().z() + xi >= 0.5;
  });
}

struct DirectionSplineSystem::Impl {
  int num_observations = 0;
  Eigen::SparseMatrix<double> data, curvature, identity;  // normal-equation parts
  Eigen::VectorXd rhs;
  Eigen::CholmodSupernodalLLT<Eigen::SparseMatrix<double>> solver;
  bool pattern_analysed = false;
};

DirectionSplineSystem::DirectionSplineSystem(const std::vector<DirectionObservation>& observations,
                                             double lifting_xi, const PixelSpline& layout)
    : impl_(std::make_unique<Impl>()) {
  // Unknown 3 * i + k is component k of control point i.
  const int n = 3 * static_cast<int>(layout.control.size());
  impl_->num_observations = static_cast<int>(observations.size());
  // The data part as a sparse Jacobian, 3 rows per observation over its 16 control points:
  // |(I - d d^T) s|^2 = (t1 . s)^2 + (t2 . s)^2 with t1, t2 orthonormal and perpendicular to d,
  // and the lifting row w (a . s - 1) with a = e_z + xi d. Then data = J^T J, rhs = J^T (0, 0, w).
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(observations.size() * 3 * 48);
  Eigen::VectorXd target = Eigen::VectorXd::Zero(3 * observations.size());
  for (size_t o = 0; o < observations.size(); ++o) {
    const Eigen::Vector3d d = observations[o].direction.normalized();
    const Eigen::Vector3d t1 = d.unitOrthogonal();
    const Eigen::Vector3d rows[3] = {t1, d.cross(t1),
                                     kLiftingWeight * (Eigen::Vector3d::UnitZ() + lifting_xi * d)};
    // The control points correct the base b: rows . (b + c) = (0, 0, w) for c.
    const Eigen::Vector3d& b = observations[o].base;
    target[3 * o] = -rows[0].dot(b);
    target[3 * o + 1] = -rows[1].dot(b);
    target[3 * o + 2] = kLiftingWeight - rows[2].dot(b);
    const PixelSpline::Support support = layout.SupportAt(observations[o].pixel);
    for (int j = 0; j < 4; ++j) {
      for (int i = 0; i < 4; ++i) {
        const int index = layout.Index(support.col0 + i, support.row0 + j);
        const double weight = support.weight[j * 4 + i];
        for (int r = 0; r < 3; ++r) {
          for (int k = 0; k < 3; ++k) {
            triplets.emplace_back(static_cast<int>(3 * o) + r, 3 * index + k, weight * rows[r][k]);
          }
        }
      }
    }
  }
  Eigen::SparseMatrix<double> jacobian(static_cast<int>(3 * observations.size()), n);
  jacobian.setFromTriplets(triplets.begin(), triplets.end());
  triplets.clear();
  const Eigen::SparseMatrix<double> jacobian_t = jacobian.transpose();
  impl_->data = jacobian_t * jacobian;
  impl_->rhs = jacobian_t * target;
  ForEachCurvatureTerm(layout, [&](const auto& indices, const auto& coefficients) {
    for (size_t p = 0; p < indices.size(); ++p) {
      for (size_t q = 0; q < indices.size(); ++q) {
        for (int k = 0; k < 3; ++k) {
          triplets.emplace_back(3 * indices[p] + k, 3 * indices[q] + k,
                                coefficients[p] * coefficients[q]);
        }
      }
    }
  });
  impl_->curvature.resize(n, n);
  impl_->curvature.setFromTriplets(triplets.begin(), triplets.end());
  impl_->identity.resize(n, n);
  impl_->identity.setIdentity();
}

DirectionSplineSystem::~DirectionSplineSystem() = default;

DirectionSplineSystem::DirectionSplineSystem(const DirectionSplineSystem& other)
    : impl_(std::make_unique<Impl>()) {
  impl_->num_observations = other.impl_->num_observations;
  impl_->data = other.impl_->data;
  impl_->curvature = other.impl_->curvature;
  impl_->identity = other.impl_->identity;
  impl_->rhs = other.impl_->rhs;
}

DirectionSplineSystem& DirectionSplineSystem::operator+=(const DirectionSplineSystem& other) {
  impl_->num_observations += other.impl_->num_observations;
  impl_->data += other.impl_->data;
  impl_->rhs += other.impl_->rhs;
  impl_->pattern_analysed = false;
  return *this;
}

bool DirectionSplineSystem::Solve(double curvature_penalty, PixelSpline* spline,
                                  std::string* error) {
  if (impl_->num_observations == 0) {
    *error = "no observations to fit the interpolant to";
    return false;
  }
  // A tiny ridge keeps control points far from the data defined. Every penalty gives the same
  // pattern (the union of the three parts), so it is analysed once.
  Eigen::SparseMatrix<double> normal = impl_->data + curvature_penalty * impl_->curvature;
  const double ridge = 1e-10 * std::max(1.0, normal.diagonal().mean());
  normal += ridge * impl_->identity;
  if (!impl_->pattern_analysed) {
    impl_->solver.analyzePattern(normal);
    impl_->pattern_analysed = true;
  }
  impl_->solver.factorize(normal);
  if (impl_->solver.info() != Eigen::Success) {
    *error = "the interpolant's least-squares system is singular";
    return false;
  }
  const Eigen::VectorXd solution = impl_->solver.solve(impl_->rhs);
  if (impl_->solver.info() != Eigen::Success || !solution.allFinite()) {
    *error = "the interpolant's least-squares system could not be solved";
    return false;
  }
  for (size_t i = 0; i < spline->control.size(); ++i) {
    spline->control[i] = solution.segment<3>(3 * i);
  }
  return true;
}

bool FitDirectionSpline(const std::vector<DirectionObservation>& observations,
                        double curvature_penalty, double lifting_xi, PixelSpline* spline,
                        std::string* error) {
  return DirectionSplineSystem(observations, lifting_xi, *spline)
      .Solve(curvature_penalty, spline, error);
}

bool FitOriginSpline(const std::vector<OriginObservation>& observations, double curvature_penalty,
                     PixelSpline* spline, std::string* error) {
  if (observations.empty()) {
    *error = "no observations to fit the origin interpolant to";
    return false;
  }
  // One scalar system for the three coordinates: unknown i is control point i.
  const int n = static_cast<int>(spline->control.size());
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(observations.size() * 256);
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(n, 3);
  for (const OriginObservation& o : observations) {
    const PixelSpline::Support support = spline->SupportAt(o.pixel);
    for (int a = 0; a < 16; ++a) {
      const int ia = spline->Index(support.col0 + a % 4, support.row0 + a / 4);
      rhs.row(ia) += support.weight[a] * o.origin.transpose();
      for (int b = 0; b < 16; ++b) {
        const int ib = spline->Index(support.col0 + b % 4, support.row0 + b / 4);
        triplets.emplace_back(ia, ib, support.weight[a] * support.weight[b]);
      }
    }
  }
  ForEachCurvatureTerm(*spline, [&](const auto& indices, const auto& coefficients) {
    for (size_t p = 0; p < indices.size(); ++p) {
      for (size_t q = 0; q < indices.size(); ++q) {
        triplets.emplace_back(indices[p], indices[q],
                              curvature_penalty * coefficients[p] * coefficients[q]);
      }
    }
  });
  Eigen::SparseMatrix<double> normal(n, n);
  normal.setFromTriplets(triplets.begin(), triplets.end());
  const double ridge = 1e-10 * std::max(1.0, normal.diagonal().mean());
  for (int i = 0; i < n; ++i) normal.coeffRef(i, i) += ridge;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(normal);
  if (solver.info() != Eigen::Success) {
    *error = "the origin interpolant's least-squares system is singular";
    return false;
  }
  const Eigen::MatrixXd solution = solver.solve(rhs);
  if (solver.info() != Eigen::Success || !solution.allFinite()) {
    *error = "the origin interpolant's least-squares system could not be solved";
    return false;
  }
  for (int i = 0; i < n; ++i) spline->control[i] = solution.row(i).transpose();
  return true;
}

}  // namespace raycal
