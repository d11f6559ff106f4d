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

// The reprojection error of one grid point, pixel residual (2) of the intrinsics (10) and the
// pose block (7), with analytic Jacobians: automatic differentiation (17-wide Jets through the
// projection) was most of the anchor's fit, and the anchor's fit 60% of a calibration's CPU
// time on opencv_stereo_chess (docs/evaluation.md, "Analytic anchor Jacobians"). The value is
// parametric::ProjectWith's; the derivatives follow the family's formulas
// (calib/parametric_camera.h) by the chain rule through x = cam_from_board * P.
class AnchorCost final : public ceres::SizedCostFunction<2, kNumParams, 7> {
 public:
  AnchorCost(AnchorFamily family, const Eigen::Vector2d& pixel, const Eigen::Vector3d& x_in_board)
      : family_(family), pixel_(pixel), x_in_board_(x_in_board) {}

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const double* p = parameters[0];
    const Eigen::Vector3d x = TransformPoint(parameters[1], x_in_board_);
    Eigen::Vector2d projected;
    if (!parametric::ProjectWith(family_, p, x, projected.data())) return false;
    residuals[0] = projected.x() - pixel_.x();
    residuals[1] = projected.y() - pixel_.y();
    if (jacobians == nullptr || (jacobians[0] == nullptr && jacobians[1] == nullptr)) return true;
    // d(xd, yd)/dx (2 x 3) and d(xd, yd)/d(the family's parameters after fx fy cx cy).
    Eigen::Matrix<double, 2, 3> dm_dx;
    Eigen::Matrix<double, 2, kNumParams> dpixel_dp = Eigen::Matrix<double, 2, kNumParams>::Zero();
    double xd = 0.0, yd = 0.0;
    if (family_ == AnchorFamily::kUnified) {
      const double norm = x.norm();
      const double den = x.z() + p[4] * norm;
      const double mx = x.x() / den, my = x.y() / den;
      const Eigen::RowVector3d dden_dx =
          p[4] / norm * x.transpose() + Eigen::RowVector3d(0.0, 0.0, 1.0);
      Eigen::Matrix<double, 2, 3> dplane_dx;
      dplane_dx.row(0) = (Eigen::RowVector3d(1.0, 0.0, 0.0) - mx * dden_dx) / den;
      dplane_dx.row(1) = (Eigen::RowVector3d(0.0, 1.0, 0.0) - my * dden_dx) / den;
      const Eigen::Vector2d dplane_dxi = -Eigen::Vector2d(mx, my) * norm / den;
      // OpenCV's k1 k2 p1 p2 k3 (parametric::DistortUnified).
      const double k1 = p[5], k2 = p[6], p1 = p[7], p2 = p[8], k3 = p[9];
      const double r2 = mx * mx + my * my;
      const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
      const double dradial = k1 + r2 * (2.0 * k2 + 3.0 * r2 * k3);  // d radial / d r2
      xd = mx * radial + 2.0 * p1 * mx * my + p2 * (r2 + 2.0 * mx * mx);
      yd = my * radial + p1 * (r2 + 2.0 * my * my) + 2.0 * p2 * mx * my;
      Eigen::Matrix2d dd_dplane;
      const double cross = 2.0 * mx * my * dradial + 2.0 * p1 * mx + 2.0 * p2 * my;
      dd_dplane << radial + 2.0 * mx * mx * dradial + 2.0 * p1 * my + 6.0 * p2 * mx, cross, cross,
          radial + 2.0 * my * my * dradial + 6.0 * p1 * my + 2.0 * p2 * mx;
      dm_dx = dd_dplane * dplane_dx;
      const Eigen::Vector2d dd_dxi = dd_dplane * dplane_dxi;
      const double r4 = r2 * r2;
      const Eigen::Matrix<double, 2, 6> dd_dk =
          (Eigen::Matrix<double, 2, 6>() << dd_dxi.x(), mx * r2, mx * r4, 2.0 * mx * my,
           r2 + 2.0 * mx * mx, mx * r4 * r2,  // xi k1 k2 p1 p2 k3
           dd_dxi.y(), my * r2, my * r4, r2 + 2.0 * my * my, 2.0 * mx * my, my * r4 * r2)
              .finished();
      dpixel_dp.row(0).tail<6>() = p[0] * dd_dk.row(0);
      dpixel_dp.row(1).tail<6>() = p[1] * dd_dk.row(1);
    } else {
      const double r2 = x.x() * x.x() + x.y() * x.y();
      if (r2 < 1e-24 * x.squaredNorm()) {  // on the axis (parametric::ProjectWith)
        xd = x.x() / x.z();
        yd = x.y() / x.z();
        dm_dx << 1.0 / x.z(), 0.0, -xd / x.z(), 0.0, 1.0 / x.z(), -yd / x.z();
      } else {
        const double r = std::sqrt(r2);
        const double theta = std::atan2(r, x.z());
        const double t2 = theta * theta;
        const double theta_d = parametric::KannalaBrandtThetaD(p, theta);
        const double dtheta_d =
            1.0 + t2 * (3.0 * p[4] + t2 * (5.0 * p[5] + t2 * (7.0 * p[6] + t2 * 9.0 * p[7])));
        const double rho2 = r2 + x.z() * x.z();
        const double dtheta_dr = x.z() / rho2, dtheta_dz = -r / rho2;
        const double s = theta_d / r;  // xd = s x, yd = s y
        const double ds_dr = (dtheta_d * dtheta_dr * r - theta_d) / r2;
        xd = s * x.x();
        yd = s * x.y();
        const Eigen::Vector2d xy = x.head<2>();
        dm_dx.leftCols<2>() = s * Eigen::Matrix2d::Identity() + (ds_dr / r) * xy * xy.transpose();
        dm_dx.col(2) = (dtheta_d * dtheta_dz / r) * xy;
        const double t3 = t2 * theta;
        const Eigen::RowVector4d dtheta_d_dk(t3, t3 * t2, t3 * t2 * t2, t3 * t2 * t2 * t2);
        dpixel_dp.block<1, 4>(0, 4) = p[0] * x.x() / r * dtheta_d_dk;
        dpixel_dp.block<1, 4>(1, 4) = p[1] * x.y() / r * dtheta_d_dk;
      }
    }
    if (jacobians[0] != nullptr) {
      dpixel_dp(0, 0) = xd;
      dpixel_dp(1, 1) = yd;
      dpixel_dp(0, 2) = 1.0;
      dpixel_dp(1, 3) = 1.0;
      Eigen::Map<Eigen::Matrix<double, 2, kNumParams, Eigen::RowMajor>>{jacobians[0]} = dpixel_dp;
    }
    if (jacobians[1] != nullptr) {
      const Eigen::Matrix<double, 2, 3> dpixel_dx =
          Eigen::Vector2d(p[0], p[1]).asDiagonal() * dm_dx;
      Eigen::Map<Eigen::Matrix<double, 2, 7, Eigen::RowMajor>>{jacobians[1]} =
          dpixel_dx * TransformPointJacobian(parameters[1], x_in_board_);
    }
    return true;
  }

 private:
  AnchorFamily family_;
  Eigen::Vector2d pixel_;
  Eigen::Vector3d x_in_board_;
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
    problem.AddResidualBlock(new AnchorCost(fit->camera.family, obs.pixel, obs.x_in_board), nullptr,
                             params, poses[obs.grid].data());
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
