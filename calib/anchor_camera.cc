#include "calib/anchor_camera.h"

#include <ceres/ceres.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

#include "calib/pose_block.h"

namespace raycal {

std::string AnchorFamilyName(AnchorFamily family) {
  return family == AnchorFamily::kUnified ? "unified" : "kannala-brandt";
}

bool ParseAnchorFamily(const std::string& name, AnchorFamily* family) {
  for (AnchorFamily f : {AnchorFamily::kUnified, AnchorFamily::kKannalaBrandt}) {
    if (name == AnchorFamilyName(f)) {
      *family = f;
      return true;
    }
  }
  return false;
}

namespace {

constexpr int kNumParams = 10;

// The unified family's distortion of the plane point m (params as AnchorCamera::params).
template <typename T>
void DistortUnified(const T* p, const T& mx, const T& my, T* xd, T* yd) {
  const T r2 = mx * mx + my * my;
  const T radial = T(1.0) + r2 * (p[5] + r2 * (p[6] + r2 * p[9]));
  *xd = mx * radial + T(2.0) * p[7] * mx * my + p[8] * (r2 + T(2.0) * mx * mx);
  *yd = my * radial + p[7] * (r2 + T(2.0) * my * my) + T(2.0) * p[8] * mx * my;
}

// The Kannala-Brandt family's distorted angle theta_d(theta).
template <typename T>
T KannalaBrandtThetaD(const T* p, const T& theta) {
  const T t2 = theta * theta;
  return theta * (T(1.0) + t2 * (p[4] + t2 * (p[5] + t2 * (p[6] + t2 * p[7]))));
}

// The family's projection of x_in_cam (header comment); params as AnchorCamera::params.
template <typename T>
bool ProjectWith(AnchorFamily family, const T* p, const Eigen::Matrix<T, 3, 1>& x, T* pixel) {
  T xd, yd;
  if (family == AnchorFamily::kUnified) {
    const T norm = x.norm();
    const T den = x.z() + p[4] * norm;
    if (!(den > T(1e-9) * norm)) return false;
    DistortUnified(p, T(x.x() / den), T(x.y() / den), &xd, &yd);
  } else {
    const T r2 = x.x() * x.x() + x.y() * x.y();
    if (r2 < T(1e-24) * x.squaredNorm()) {  // on the axis: theta / r tends to 1 / z
      if (!(x.z() > T(0.0))) return false;
      xd = x.x() / x.z();
      yd = x.y() / x.z();
    } else {
      using std::atan2;
      using std::sqrt;
      const T r = sqrt(r2);
      const T theta_d = KannalaBrandtThetaD(p, T(atan2(r, x.z())));
      xd = theta_d * x.x() / r;
      yd = theta_d * x.y() / r;
    }
  }
  pixel[0] = p[0] * xd + p[2];
  pixel[1] = p[1] * yd + p[3];
  return true;
}

struct AnchorCost {
  AnchorCost(AnchorFamily family, const Eigen::Vector2d& pixel, const Eigen::Vector3d& x_in_board)
      : family(family), pixel(pixel), x_in_board(x_in_board) {}

  template <typename T>
  bool operator()(const T* params, const T* cam_from_board, T* residual) const {
    T projected[2];
    if (!ProjectWith(family, params, TransformPoint(cam_from_board, x_in_board), projected)) {
      return false;
    }
    residual[0] = projected[0] - T(pixel.x());
    residual[1] = projected[1] - T(pixel.y());
    return true;
  }

  AnchorFamily family;
  Eigen::Vector2d pixel;
  Eigen::Vector3d x_in_board;
};

// Least squares of value = a * feature + b; the RMS residual in *rms.
Eigen::Vector2d FitLine(const std::vector<double>& feature, const std::vector<double>& value,
                        double* sum_squares) {
  Eigen::Matrix2d normal = Eigen::Matrix2d::Zero();
  Eigen::Vector2d rhs = Eigen::Vector2d::Zero();
  for (size_t i = 0; i < feature.size(); ++i) {
    const Eigen::Vector2d row(feature[i], 1.0);
    normal += row * row.transpose();
    rhs += row * value[i];
  }
  const Eigen::Vector2d ab = normal.ldlt().solve(rhs);
  for (size_t i = 0; i < feature.size(); ++i) {
    const double r = ab[0] * feature[i] + ab[1] - value[i];
    *sum_squares += r * r;
  }
  return ab;
}

// Initial fx, fy, cx, cy without distortion, for the family and `xi` (unified only), from the
// observations' directions; the sum of squared pixel residuals in *sum_squares. False when a
// direction has no projection.
bool InitialIntrinsics(AnchorFamily family, double xi,
                       const std::vector<PixelObservation>& observations,
                       const std::vector<Eigen::Vector3d>& directions, AnchorCamera* camera,
                       double* sum_squares) {
  std::vector<double> fu, fv, u, v;
  for (size_t i = 0; i < observations.size(); ++i) {
    const Eigen::Vector3d& d = directions[i];
    Eigen::Vector2d m;
    if (family == AnchorFamily::kUnified) {
      if (!(d.z() + xi > 0.05)) return false;
      m = d.head<2>() / (d.z() + xi);
    } else {
      const double r = d.head<2>().norm();
      m = r > 1e-12 ? Eigen::Vector2d(std::atan2(r, d.z()) * d.head<2>() / r)
                    : Eigen::Vector2d::Zero();
    }
    fu.push_back(m.x());
    fv.push_back(m.y());
    u.push_back(observations[i].pixel.x());
    v.push_back(observations[i].pixel.y());
  }
  *sum_squares = 0.0;
  const Eigen::Vector2d fx_cx = FitLine(fu, u, sum_squares);
  const Eigen::Vector2d fy_cy = FitLine(fv, v, sum_squares);
  camera->family = family;
  camera->params.fill(0.0);
  camera->params[0] = fx_cx[0];
  camera->params[1] = fy_cy[0];
  camera->params[2] = fx_cx[1];
  camera->params[3] = fy_cy[1];
  if (family == AnchorFamily::kUnified) camera->params[4] = xi;
  return camera->params[0] > 0.0 && camera->params[1] > 0.0;
}

}  // namespace

bool RefineAnchorFit(const std::vector<PixelObservation>& observations, AnchorFit* fit) {
  std::vector<PoseBlock> poses(fit->cam_from_board.size());
  for (size_t g = 0; g < poses.size(); ++g) poses[g] = ToBlock(fit->cam_from_board[g]);
  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  std::unique_ptr<ceres::Manifold> pose_manifold(NewPoseManifold());
  double* params = fit->camera.params.data();
  std::vector<bool> seen(poses.size(), false);
  for (const PixelObservation& obs : observations) {
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<AnchorCost, 2, kNumParams, 7>(
                                 new AnchorCost(fit->camera.family, obs.pixel, obs.x_in_board)),
                             nullptr, params, poses[obs.grid].data());
    if (!seen[obs.grid]) {
      seen[obs.grid] = true;
      problem.SetManifold(poses[obs.grid].data(), pose_manifold.get());
    }
  }
  // The Kannala-Brandt family has 8 parameters; its ninth and tenth stay 0.
  std::unique_ptr<ceres::Manifold> subset;
  if (fit->camera.family == AnchorFamily::kKannalaBrandt) {
    subset = std::make_unique<ceres::SubsetManifold>(kNumParams, std::vector<int>{8, 9});
    problem.SetManifold(params, subset.get());
  }
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_SCHUR;
  options.max_num_iterations = 100;
  options.function_tolerance = 1e-12;
  options.num_threads = 1;
  options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  if (!summary.IsSolutionUsable() || !(params[0] > 0.0) || !(params[1] > 0.0)) return false;
  for (size_t g = 0; g < poses.size(); ++g) {
    if (seen[g]) fit->cam_from_board[g] = FromBlock(poses[g]);
  }
  fit->rms_px = std::sqrt(2.0 * summary.final_cost / observations.size());
  return true;
}

namespace {

// The Bayesian information criterion of a fit, n ln(RSS / n) + k ln n over the n residual values:
// the two families often fit equally well, and then the one with fewer parameters is preferred
// (on the synthetic equidistant fisheye the unified model's extra parameter bought a residual
// 0.08% lower and poses three times as far off).
double Bic(const AnchorFit& fit, size_t num_observations) {
  const double n = 2.0 * num_observations;
  const int k = fit.camera.family == AnchorFamily::kUnified ? 10 : 8;  // the poses are common
  return n * std::log(fit.rms_px * fit.rms_px / 2.0) + k * std::log(n);
}

}  // namespace

bool AnchorCamera::Project(const Eigen::Vector3d& x_in_cam, Eigen::Vector2d* pixel) const {
  return ProjectWith(family, params.data(), x_in_cam, pixel->data());
}

bool AnchorCamera::Unproject(const Eigen::Vector2d& pixel, Eigen::Vector3d* direction) const {
  const double* p = params.data();
  const Eigen::Vector2d distorted((pixel.x() - p[2]) / p[0], (pixel.y() - p[3]) / p[1]);
  if (family == AnchorFamily::kKannalaBrandt) {
    const double theta_d = distorted.norm();
    double theta = theta_d;
    for (int i = 0; i < 20; ++i) {
      const double t2 = theta * theta;
      const double slope =
          1.0 + t2 * (3.0 * p[4] + t2 * (5.0 * p[5] + t2 * (7.0 * p[6] + t2 * 9.0 * p[7])));
      if (!(slope > 0.0)) return false;
      theta -= (KannalaBrandtThetaD(p, theta) - theta_d) / slope;
    }
    const Eigen::Vector2d unit =
        theta_d > 1e-12 ? Eigen::Vector2d(distorted / theta_d) : Eigen::Vector2d::Zero();
    *direction =
        Eigen::Vector3d(std::sin(theta) * unit.x(), std::sin(theta) * unit.y(), std::cos(theta));
  } else {
    // Undistort m by Newton's method on the distortion map (numeric Jacobian), then lift it onto
    // the sphere: eta = (xi + sqrt(1 + (1 - xi^2) r^2)) / (r^2 + 1), d = (eta m, eta - xi).
    auto distort = [p](const Eigen::Vector2d& m) {
      Eigen::Vector2d d;
      DistortUnified(p, m.x(), m.y(), &d.x(), &d.y());
      return d;
    };
    Eigen::Vector2d m = distorted;
    for (int i = 0; i < 20; ++i) {
      constexpr double kStep = 1e-7;
      Eigen::Matrix2d jacobian;
      for (int axis = 0; axis < 2; ++axis) {
        const Eigen::Vector2d delta = kStep * Eigen::Vector2d::Unit(axis);
        jacobian.col(axis) = (distort(m + delta) - distort(m - delta)) / (2.0 * kStep);
      }
      m -= jacobian.partialPivLu().solve(distort(m) - distorted);
    }
    const double xi = p[4];
    const double r2 = m.squaredNorm();
    const double discriminant = 1.0 + (1.0 - xi * xi) * r2;
    if (!m.allFinite() || !(discriminant >= 0.0)) return false;
    const double eta = (xi + std::sqrt(discriminant)) / (r2 + 1.0);
    *direction = Eigen::Vector3d(eta * m.x(), eta * m.y(), eta - xi).normalized();
  }
  Eigen::Vector2d back;
  return direction->allFinite() && Project(*direction, &back) && (back - pixel).norm() < 1e-6;
}

bool FitAnchorCamera(const std::vector<PixelObservation>& observations,
                     const std::vector<Eigen::Isometry3d>& cam_from_board, AnchorFit* fit,
                     std::string* error) {
  std::vector<Eigen::Vector3d> directions;
  for (const PixelObservation& obs : observations) {
    if (obs.grid < 0 || static_cast<size_t>(obs.grid) >= cam_from_board.size()) {
      *error = "a pixel observation names a grid that does not exist";
      return false;
    }
    directions.push_back((cam_from_board[obs.grid] * obs.x_in_board).normalized());
  }
  bool any = false;
  double best_criterion = 0.0;
  for (AnchorFamily family : {AnchorFamily::kUnified, AnchorFamily::kKannalaBrandt}) {
    // The unified model's xi from a few candidates, by the linear fit's residual.
    AnchorFit candidate;
    double best = std::numeric_limits<double>::infinity();
    const std::vector<double> xis = family == AnchorFamily::kUnified
                                        ? std::vector<double>{0.0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0}
                                        : std::vector<double>{0.0};
    for (double xi : xis) {
      AnchorCamera camera;
      double sum_squares = 0.0;
      if (InitialIntrinsics(family, xi, observations, directions, &camera, &sum_squares) &&
          sum_squares < best) {
        best = sum_squares;
        candidate.camera = camera;
      }
    }
    if (!std::isfinite(best)) continue;
    candidate.cam_from_board = cam_from_board;
    if (!RefineAnchorFit(observations, &candidate)) continue;
    const double criterion = Bic(candidate, observations.size());
    if (!any || criterion < best_criterion) {
      *fit = candidate;
      best_criterion = criterion;
    }
    any = true;
  }
  if (!any) {
    *error = "neither the unified nor the Kannala-Brandt model could be fitted to the points";
    return false;
  }
  return true;
}

}  // namespace raycal
