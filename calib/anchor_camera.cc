#include "calib/anchor_camera.h"

#include <ceres/ceres.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

#include "calib/pose_block.h"

namespace raycal {

namespace {

constexpr int kNumParams = 10;

struct AnchorCost {
  AnchorCost(AnchorFamily family, const Eigen::Vector2d& pixel, const Eigen::Vector3d& x_in_board)
      : family(family), pixel(pixel), x_in_board(x_in_board) {}

  template <typename T>
  bool operator()(const T* params, const T* cam_from_board, T* residual) const {
    T projected[2];
    if (!parametric::ProjectWith(family, params, TransformPoint(cam_from_board, x_in_board),
                                 projected)) {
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
// pixels' directions; the sum of squared pixel residuals in *sum_squares. False when a direction
// has no projection.
bool InitialIntrinsics(AnchorFamily family, double xi, const std::vector<Eigen::Vector2d>& pixels,
                       const std::vector<Eigen::Vector3d>& directions, AnchorCamera* camera,
                       double* sum_squares) {
  std::vector<double> fu, fv, u, v;
  for (size_t i = 0; i < pixels.size(); ++i) {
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
    u.push_back(pixels[i].x());
    v.push_back(pixels[i].y());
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

bool InitialAnchorCamera(AnchorFamily family, const std::vector<Eigen::Vector2d>& pixels,
                         const std::vector<Eigen::Vector3d>& directions, const double* fixed_xi,
                         AnchorCamera* camera) {
  double best = std::numeric_limits<double>::infinity();
  const std::vector<double> xis = family != AnchorFamily::kUnified ? std::vector<double>{0.0}
                                  : fixed_xi != nullptr
                                      ? std::vector<double>{*fixed_xi}
                                      : std::vector<double>{0.0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0};
  for (double xi : xis) {
    AnchorCamera candidate;
    double sum_squares = 0.0;
    if (InitialIntrinsics(family, xi, pixels, directions, &candidate, &sum_squares) &&
        sum_squares < best) {
      best = sum_squares;
      *camera = candidate;
    }
  }
  return std::isfinite(best);
}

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

bool FitAnchorCamera(const std::vector<PixelObservation>& observations,
                     const std::vector<Eigen::Isometry3d>& cam_from_board, AnchorFit* fit,
                     std::string* error) {
  std::vector<Eigen::Vector2d> pixels;
  std::vector<Eigen::Vector3d> directions;
  for (const PixelObservation& obs : observations) {
    if (obs.grid < 0 || static_cast<size_t>(obs.grid) >= cam_from_board.size()) {
      *error = "a pixel observation names a grid that does not exist";
      return false;
    }
    pixels.push_back(obs.pixel);
    directions.push_back((cam_from_board[obs.grid] * obs.x_in_board).normalized());
  }
  bool any = false;
  double best_criterion = 0.0;
  for (AnchorFamily family : {AnchorFamily::kUnified, AnchorFamily::kKannalaBrandt}) {
    AnchorFit candidate;
    if (!InitialAnchorCamera(family, pixels, directions, nullptr, &candidate.camera)) continue;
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
