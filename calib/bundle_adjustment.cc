#include "calib/bundle_adjustment.h"

#include <ceres/ceres.h>
#include <ceres/line_manifold.h>
#include <ceres/manifold.h>
#include <ceres/product_manifold.h>
#include <ceres/sphere_manifold.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <sstream>

#include "calib/pose_block.h"

namespace raycal {

bool BundleAdjustmentOptions::IsValid(std::string* error) const {
  if (!(huber_scale >= 0.0)) {
    *error = "the bundle adjustment's huber_scale must be 0 (off) or positive";
    return false;
  }
  if (max_iterations < 0 || !(outlier_factor > 0.0)) {
    *error = "the bundle adjustment's max_iterations must be >= 0 and outlier_factor positive";
    return false;
  }
  return true;
}

std::string BundleAdjustmentSummary::BriefReport() const {
  std::ostringstream out;
  out << num_residuals << " residuals, RMS " << initial_rms << " -> " << final_rms << " in "
      << iterations << " iterations" << (converged ? "" : " (not converged)") << ", "
      << outliers.size() << " outliers";
  return out.str();
}

namespace {

// The central residuals: the paper's vector from the grid point to its ray (metres), or the chord
// between the ray's direction and the direction to the point (radians for small angles). The
// Jacobians are analytic (automatic differentiation took about half of each global ray
// adjustment): v = R(q) x + t - c, its pose derivative TransformPointJacobian (calib/pose_block.h).
class CentralRayCost final : public ceres::SizedCostFunction<3, 3, 3, 7> {
 public:
  CentralRayCost(const Eigen::Vector3d& x_in_board, bool angular)
      : x_in_board_(x_in_board), angular_(angular) {}

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const Eigen::Map<const Eigen::Vector3d> c(parameters[0]);
    const Eigen::Map<const Eigen::Vector3d> d(parameters[1]);
    const Eigen::Map<const Eigen::Quaterniond> rotation(parameters[2]);
    const Eigen::Map<const Eigen::Vector3d> translation(parameters[2] + 4);
    const Eigen::Vector3d v = rotation * x_in_board_ + translation - c;
    Eigen::Map<Eigen::Vector3d> r(residuals);
    const double norm = v.norm();
    const double along = v.dot(d);
    if (angular_) {
      if (!(norm > 0.0)) return false;
      r = v / norm - d;
    } else {
      r = v - along * d;
    }
    if (jacobians == nullptr) return true;
    // dr/dv, and dr/dd (row-major 3x3 blocks).
    Eigen::Matrix3d dr_dv, dr_dd;
    if (angular_) {
      const Eigen::Vector3d unit = v / norm;
      dr_dv = (Eigen::Matrix3d::Identity() - unit * unit.transpose()) / norm;
      dr_dd = -Eigen::Matrix3d::Identity();
    } else {
      dr_dv = Eigen::Matrix3d::Identity() - d * d.transpose();
      dr_dd = -along * Eigen::Matrix3d::Identity() - d * v.transpose();
    }
    using RowMajor3x3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;
    if (jacobians[0] != nullptr) Eigen::Map<RowMajor3x3>{jacobians[0]} = -dr_dv;
    if (jacobians[1] != nullptr) Eigen::Map<RowMajor3x3>{jacobians[1]} = dr_dd;
    if (jacobians[2] != nullptr) {
      Eigen::Map<Eigen::Matrix<double, 3, 7, Eigen::RowMajor>>{jacobians[2]} =
          dr_dv * TransformPointJacobian(parameters[2], x_in_board_);
    }
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector3d& x_in_board, bool angular) {
    return new CentralRayCost(x_in_board, angular);
  }

 private:
  Eigen::Vector3d x_in_board_;
  bool angular_;
};

// The spline model's residual (header): a function of the spline value s and its derivatives s_u,
// s_v at the pixel, which are linear in the 16 control points, of the pose and, for a non-central
// model (kWithOrigin), of the origin spline's value o at the pixel (16 more control points), the
// direction to the point then taken from o. Only that function goes through automatic
// differentiation; the control points' Jacobians follow by the chain rule.
template <bool kWithOrigin>
class SplineReprojectionCost final : public ceres::CostFunction {
 public:
  // base, base_u, base_v: the spline's base and its derivatives at the pixel (zero without one).
  // lifting_weight > 0 adds the lifting residual lifting_weight (s_z + xi |s| - 1) as a third
  // residual of the same block: one block per observation instead of two halves the pairs of
  // parameter blocks Ceres' normal equations multiply (its J^T J and the symbolic setup of every
  // solve were a fifth of a calibration's CPU time).
  SplineReprojectionCost(const PixelSpline::Support& support, const Eigen::Vector3d& x_in_board,
                         const Eigen::Matrix3d& base, double lifting_xi, double lifting_weight)
      : support_(support),
        x_in_board_(x_in_board),
        base_(base),
        lifting_xi_(lifting_xi),
        lifting_weight_(lifting_weight) {
    set_num_residuals(lifting_weight > 0.0 ? 3 : 2);
    mutable_parameter_block_sizes()->push_back(4);  // rotation (Eigen quaternion coefficients)
    mutable_parameter_block_sizes()->push_back(3);  // translation
    for (int i = 0; i < (kWithOrigin ? 32 : 16); ++i) {
      mutable_parameter_block_sizes()->push_back(3);
    }
  }

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    // Jet variables: pose (7), s (3), s_u (3), s_v (3), o (3, kWithOrigin).
    constexpr int kJet = kWithOrigin ? 19 : 16;
    using Jet = ceres::Jet<double, kJet>;
    Eigen::Vector3d s = base_.col(0), su = base_.col(1), sv = base_.col(2);
    Eigen::Vector3d o = Eigen::Vector3d::Zero();
    for (int i = 0; i < 16; ++i) {
      const Eigen::Map<const Eigen::Vector3d> c(parameters[2 + i]);
      s += support_.weight[i] * c;
      su += support_.d_weight_d_u[i] * c;
      sv += support_.d_weight_d_v[i] * c;
      if (kWithOrigin)
        o += support_.weight[i] * Eigen::Map<const Eigen::Vector3d>(parameters[18 + i]);
    }
    Jet pose[7];
    for (int i = 0; i < 7; ++i) pose[i] = Jet(i < 4 ? parameters[0][i] : parameters[1][i - 4], i);
    Eigen::Matrix<Jet, 3, 1> js, jsu, jsv, jo;
    for (int k = 0; k < 3; ++k) {
      js[k] = Jet(s[k], 7 + k);
      jsu[k] = Jet(su[k], 10 + k);
      jsv[k] = Jet(sv[k], 13 + k);
      jo[k] = kWithOrigin ? Jet(o[k], kJet - 3 + k) : Jet(0.0);
    }
    Jet r[2];
    if (!Residual(pose, js, jsu, jsv, jo, r)) return false;
    for (int k = 0; k < 2; ++k) residuals[k] = r[k].a;
    const bool lifting = lifting_weight_ > 0.0;
    const double norm = s.norm();
    if (lifting) residuals[2] = lifting_weight_ * (s.z() + lifting_xi_ * norm - 1.0);
    if (jacobians == nullptr) return true;
    const int rows = lifting ? 3 : 2;
    for (int k = 0; k < rows; ++k) {
      if (jacobians[0] != nullptr) {
        for (int i = 0; i < 4; ++i) jacobians[0][k * 4 + i] = k < 2 ? r[k].v[i] : 0.0;
      }
      if (jacobians[1] != nullptr) {
        for (int i = 0; i < 3; ++i) jacobians[1][k * 3 + i] = k < 2 ? r[k].v[4 + i] : 0.0;
      }
    }
    // d lifting / d s (the lifting does not depend on the pose).
    const Eigen::Vector3d lifting_gradient =
        lifting
            ? Eigen::Vector3d(lifting_weight_ * (Eigen::Vector3d::UnitZ() + lifting_xi_ * s / norm))
            : Eigen::Vector3d::Zero();
    for (int i = 0; i < 16; ++i) {
      if (jacobians[2 + i] != nullptr) {
        for (int k = 0; k < 2; ++k) {
          for (int j = 0; j < 3; ++j) {
            jacobians[2 + i][k * 3 + j] = r[k].v[7 + j] * support_.weight[i] +
                                          r[k].v[10 + j] * support_.d_weight_d_u[i] +
                                          r[k].v[13 + j] * support_.d_weight_d_v[i];
          }
        }
        if (lifting) {
          for (int j = 0; j < 3; ++j) {
            jacobians[2 + i][6 + j] = support_.weight[i] * lifting_gradient[j];
          }
        }
      }
      if (kWithOrigin && jacobians[18 + i] != nullptr) {
        // The lifting residual (row 2) does not depend on the origins.
        for (int k = 0; k < rows; ++k) {
          for (int j = 0; j < 3; ++j) {
            jacobians[18 + i][k * 3 + j] = k < 2 ? r[k].v[kJet - 3 + j] * support_.weight[i] : 0.0;
          }
        }
      }
    }
    return true;
  }

 private:
  template <typename T>
  bool Residual(const T* pose, const Eigen::Matrix<T, 3, 1>& s, const Eigen::Matrix<T, 3, 1>& su,
                const Eigen::Matrix<T, 3, 1>& sv, const Eigen::Matrix<T, 3, 1>& o,
                T* residual) const {
    const Eigen::Matrix<T, 3, 1> to_point = TransformPoint(pose, x_in_board_) - o;
    const T norm = s.norm();
    if (!(norm > T(1e-12))) return false;
    const Eigen::Matrix<T, 3, 1> d = s / norm;
    const Eigen::Matrix<T, 3, 1> t = to_point / to_point.norm();
    // J = dd/dpixel: the derivatives of s with their radial parts removed, over |s|.
    Eigen::Matrix<T, 3, 2> jacobian;
    jacobian.col(0) = (su - d * d.dot(su)) / norm;
    jacobian.col(1) = (sv - d * d.dot(sv)) / norm;
    const Eigen::Matrix<T, 2, 2> normal = jacobian.transpose() * jacobian;
    const T det = normal(0, 0) * normal(1, 1) - normal(0, 1) * normal(1, 0);
    if (!(det > T(0.0))) return false;
    Eigen::Matrix<T, 2, 2> inverse;
    inverse << normal(1, 1), -normal(0, 1), -normal(1, 0), normal(0, 0);
    inverse /= det;
    const Eigen::Matrix<T, 2, 1> dp = inverse * (jacobian.transpose() * (t - d));
    residual[0] = dp[0];
    residual[1] = dp[1];
    return true;
  }

  PixelSpline::Support support_;
  Eigen::Vector3d x_in_board_;
  Eigen::Matrix3d base_;  // columns: base, d base / du, d base / dv
  double lifting_xi_;
  double lifting_weight_;  // 0: no lifting residual
};

// One curvature penalty residual of ForEachCurvatureTerm over N control points.
template <int N>
struct CurvatureCost {
  explicit CurvatureCost(const std::array<double, N>& coefficients) : coefficients(coefficients) {}

  template <typename T>
  bool operator()(T const* const* control, T* residual) const {
    for (int k = 0; k < 3; ++k) {
      residual[k] = T(0.0);
      for (int i = 0; i < N; ++i) residual[k] += coefficients[i] * control[i][k];
    }
    return true;
  }

  static ceres::CostFunction* Create(const std::array<double, N>& coefficients, double weight) {
    std::array<double, N> scaled = coefficients;
    for (double& c : scaled) c *= weight;
    auto* cost =
        new ceres::DynamicAutoDiffCostFunction<CurvatureCost, 4>(new CurvatureCost(scaled));
    for (int i = 0; i < N; ++i) cost->AddParameterBlock(3);
    cost->SetNumResiduals(3);
    return cost;
  }

  std::array<double, N> coefficients;
};

// The spline's support and its base with the base's derivatives (columns: base, d base / du,
// d base / dv; zero without a base) at one observation's pixel, evaluated once per refinement
// (the base with its derivatives costs five unprojections of the anchor camera).
struct SplineAtPixel {
  PixelSpline::Support support;
  Eigen::Matrix3d base = Eigen::Matrix3d::Zero();
};

// Radians per pixel of the spline's directions, the RMS over the observations' pixels of the
// singular values of dd/dpixel: converts the curvature penalty, defined against angular data, to
// the pixel residuals of the refinement. at[i]: the spline at observation i's pixel.
double RadiansPerPixel(const PixelSpline& spline, const std::vector<SplineAtPixel>& at) {
  double sum = 0.0;
  int n = 0;
  for (const SplineAtPixel& p : at) {
    Eigen::Vector3d s = p.base.col(0), su = p.base.col(1), sv = p.base.col(2);
    for (int j = 0; j < 4; ++j) {
      for (int i = 0; i < 4; ++i) {
        const Eigen::Vector3d& c =
            spline.control[spline.Index(p.support.col0 + i, p.support.row0 + j)];
        s += p.support.weight[j * 4 + i] * c;
        su += p.support.d_weight_d_u[j * 4 + i] * c;
        sv += p.support.d_weight_d_v[j * 4 + i] * c;
      }
    }
    const double norm = s.norm();
    if (!(norm > 1e-12)) continue;
    const Eigen::Vector3d d = s / norm;
    sum += 0.5 * ((su - d * d.dot(su)).squaredNorm() + (sv - d * d.dot(sv)).squaredNorm()) /
           (norm * norm);
    ++n;
  }
  return n > 0 ? std::sqrt(sum / n) : 0.0;
}

// Solves, then fills *summary from the data residual blocks: of each, its first data_residuals
// residuals (all of them when 0; the spline's blocks end with the lifting residual).
bool SolveAndSummarise(const BundleAdjustmentOptions& options, ceres::LinearSolverType solver_type,
                       ceres::Problem* problem, const std::vector<ceres::ResidualBlockId>& data,
                       BundleAdjustmentSummary* summary, std::string* error,
                       int data_residuals = 0) {
  auto rms = [&](std::vector<double>* norms) {
    double sum = 0.0;
    for (ceres::ResidualBlockId id : data) {
      double cost = 0.0;
      Eigen::VectorXd residual(problem->GetCostFunctionForResidualBlock(id)->num_residuals());
      problem->EvaluateResidualBlock(id, false, &cost, residual.data(), nullptr);
      const double norm =
          data_residuals > 0 ? residual.head(data_residuals).norm() : residual.norm();
      if (norms != nullptr) norms->push_back(norm);
      sum += norm * norm;
    }
    return data.empty() ? 0.0 : std::sqrt(sum / data.size());
  };
  *summary = BundleAdjustmentSummary{};
  summary->num_residuals = static_cast<int>(data.size());
  summary->initial_rms = rms(nullptr);

  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type = solver_type;
  if (solver_type == ceres::ITERATIVE_SCHUR)
    solver_options.preconditioner_type = ceres::SCHUR_JACOBI;
  solver_options.max_num_iterations = options.max_iterations;
  solver_options.function_tolerance = options.function_tolerance;
  solver_options.num_threads = 1;
  solver_options.logging_type = ceres::SILENT;
  ceres::Solver::Summary solver_summary;
  ceres::Solve(solver_options, problem, &solver_summary);
  if (!solver_summary.IsSolutionUsable()) {
    *error = "the bundle adjustment failed: " + solver_summary.message;
    return false;
  }
  summary->iterations = static_cast<int>(solver_summary.iterations.size()) - 1;
  summary->converged = solver_summary.termination_type == ceres::CONVERGENCE;
  std::vector<double> norms;
  summary->final_rms = rms(&norms);
  for (size_t i = 0; i < norms.size(); ++i) {
    if (norms[i] > options.outlier_factor * summary->final_rms) {
      summary->outliers.push_back(static_cast<int>(i));
    }
  }
  return true;
}

}  // namespace

namespace {

SplineAtPixel SplineAt(const PixelSpline& spline, const Eigen::Vector2d& pixel) {
  SplineAtPixel at;
  at.support = spline.SupportAt(pixel);
  if (spline.base) {
    Eigen::Vector3d base_u, base_v;
    at.base.col(0) = spline.base->Value(pixel, &base_u, &base_v);
    at.base.col(1) = base_u;
    at.base.col(2) = base_v;
  }
  return at;
}

}  // namespace

ceres::CostFunction* NewSplineReprojectionCost(const PixelSpline& spline,
                                               const Eigen::Vector2d& pixel,
                                               const Eigen::Vector3d& x_in_board, double lifting_xi,
                                               double lifting_weight) {
  const SplineAtPixel at = SplineAt(spline, pixel);
  return new SplineReprojectionCost<false>(at.support, x_in_board, at.base, lifting_xi,
                                           lifting_weight);
}

double SplineRadiansPerPixel(const PixelSpline& spline,
                             const std::vector<Eigen::Vector2d>& pixels) {
  std::vector<SplineAtPixel> at;
  at.reserve(pixels.size());
  for (const Eigen::Vector2d& pixel : pixels) at.push_back(SplineAt(spline, pixel));
  return RadiansPerPixel(spline, at);
}

void AddSplineCurvaturePenalty(double curvature_penalty, double rad_per_px, PixelSpline* spline,
                               ceres::Problem* problem) {
  const double weight = std::sqrt(curvature_penalty) / rad_per_px;
  auto add_term = [&](const auto& indices, const auto& coefficients) {
    constexpr int kN = static_cast<int>(std::tuple_size_v<std::decay_t<decltype(indices)>>);
    std::vector<double*> blocks;
    for (int index : indices) blocks.push_back(spline->control[index].data());
    problem->AddResidualBlock(CurvatureCost<kN>::Create(coefficients, weight), nullptr, blocks);
  };
  ForEachCurvatureTerm(*spline, add_term);
}

bool AdjustCentralRays(const BundleAdjustmentOptions& options, CentralRayProblem* problem,
                       BundleAdjustmentSummary* summary, std::string* error) {
  if (!options.IsValid(error)) return false;
  const size_t num_grids = problem->ref_from_board.size();
  const size_t num_rays = problem->directions_in_ref.size();
  if (problem->grid_constant.size() != num_grids || problem->ray_constant.size() != num_rays) {
    *error = "the ray bundle adjustment's constant flags do not match its grids and rays";
    return false;
  }
  std::vector<PoseBlock> poses(num_grids);
  for (size_t g = 0; g < num_grids; ++g) poses[g] = ToBlock(problem->ref_from_board[g]);
  std::vector<bool> grid_seen(num_grids, false), ray_seen(num_rays, false);
  bool any_constant_grid = false;
  bool any_constant_ray = false;

  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem ceres_problem(problem_options);
  std::unique_ptr<ceres::Manifold> pose_manifold(NewPoseManifold());
  ceres::SphereManifold<3> sphere;
  std::vector<ceres::ResidualBlockId> data;
  double* centre = problem->centre_in_ref.data();
  for (const RayObservation& obs : problem->observations) {
    if (obs.ray < 0 || static_cast<size_t>(obs.ray) >= num_rays || obs.grid < 0 ||
        static_cast<size_t>(obs.grid) >= num_grids) {
      *error = "a ray observation names a ray or grid that does not exist";
      return false;
    }
    double* direction = problem->directions_in_ref[obs.ray].data();
    double* pose = poses[obs.grid].data();
    data.push_back(ceres_problem.AddResidualBlock(
        CentralRayCost::Create(obs.x_in_board, problem->residual == CentralResidual::kAngle),
        options.huber_scale > 0.0 ? new ceres::HuberLoss(options.huber_scale) : nullptr, centre,
        direction, pose));
    if (!ray_seen[obs.ray]) {
      ray_seen[obs.ray] = true;
      ceres_problem.SetManifold(direction, &sphere);
      if (problem->ray_constant[obs.ray]) {
        ceres_problem.SetParameterBlockConstant(direction);
        any_constant_ray = true;
      }
    }
    if (!grid_seen[obs.grid]) {
      grid_seen[obs.grid] = true;
      ceres_problem.SetManifold(pose, pose_manifold.get());
      if (problem->grid_constant[obs.grid]) {
        ceres_problem.SetParameterBlockConstant(pose);
        any_constant_grid = true;
      }
    }
  }
  if (data.empty()) {
    *error = "the ray bundle adjustment has no observations";
    return false;
  }
  if (!any_constant_grid && !(any_constant_ray && problem->centre_constant)) {
    *error =
        "the ray bundle adjustment needs a constant grid, or constant rays and centre, to fix "
        "the frame";
    return false;
  }
  if (problem->centre_constant) {
    ceres_problem.SetParameterBlockConstant(centre);
  } else if (problem->residual == CentralResidual::kAngle) {
    *error =
        "the angular ray residual needs a constant centre (with a free centre it is degenerate)";
    return false;
  }
  // The rays are eliminated; the reduced system over the poses is dense (overlapping grids share
  // rays): (6 n)^2 doubles, 288 MB for 1,000 grids. Beyond kMaxDenseSchurGrids it is not formed
  // (conjugate gradients on the Schur complement, memory linear in the observations).
  constexpr int kMaxDenseSchurGrids = 100;
  const int grids_seen = static_cast<int>(std::count(grid_seen.begin(), grid_seen.end(), true));
  const ceres::LinearSolverType solver =
      grids_seen > kMaxDenseSchurGrids ? ceres::ITERATIVE_SCHUR : ceres::DENSE_SCHUR;
  if (!SolveAndSummarise(options, solver, &ceres_problem, data, summary, error)) {
    return false;
  }
  for (size_t g = 0; g < num_grids; ++g) {
    if (grid_seen[g]) problem->ref_from_board[g] = FromBlock(poses[g]);
  }
  for (Eigen::Vector3d& d : problem->directions_in_ref) d.normalize();
  return true;
}

bool AdjustDirectionSpline(const BundleAdjustmentOptions& options, DirectionSplineProblem* problem,
                           BundleAdjustmentSummary* summary, std::string* error) {
  if (!options.IsValid(error)) return false;
  PixelSpline& spline = problem->directions;
  const size_t num_grids = problem->cam_from_board.size();
  if (problem->grid_constant.size() != num_grids || spline.empty() ||
      !(problem->curvature_penalty >= 0.0)) {
    *error = "the spline bundle adjustment's grids, flags or interpolant are inconsistent";
    return false;
  }
  std::vector<PoseBlock> poses(num_grids);
  for (size_t g = 0; g < num_grids; ++g) poses[g] = ToBlock(problem->cam_from_board[g]);
  std::vector<bool> grid_seen(num_grids, false);
  bool any_constant_grid = problem->spline_constant;

  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem ceres_problem(problem_options);
  ceres::EigenQuaternionManifold rotation_manifold;
  std::vector<ceres::ResidualBlockId> data;
  std::vector<bool> control_used(spline.control.size(), false);
  PixelSpline& origins = problem->origins;
  const bool non_central = !origins.empty();
  if (non_central && (origins.cols != spline.cols || origins.rows != spline.rows ||
                      origins.control.size() != spline.control.size() ||
                      !(problem->origin_curvature_penalty >= 0.0))) {
    *error = "the spline bundle adjustment's origin interpolant does not match its directions";
    return false;
  }
  std::vector<SplineAtPixel> at(problem->observations.size());
  for (size_t k = 0; k < at.size(); ++k) {
    const PixelObservation& obs = problem->observations[k];
    if (obs.grid < 0 || static_cast<size_t>(obs.grid) >= num_grids) {
      *error = "a pixel observation names a grid that does not exist";
      return false;
    }
    at[k].support = spline.SupportAt(obs.pixel);
    if (spline.base) {
      Eigen::Vector3d base_u, base_v;
      at[k].base.col(0) = spline.base->Value(obs.pixel, &base_u, &base_v);
      at[k].base.col(1) = base_u;
      at[k].base.col(2) = base_v;
    }
  }
  // The lifting residuals and the curvature penalty are converted from the angular terms of
  // FitDirectionSpline to the refinement's pixels; neither is needed when the spline is constant.
  const double rad_per_px = problem->spline_constant ? 0.0 : RadiansPerPixel(spline, at);
  for (size_t k = 0; k < at.size(); ++k) {
    const PixelObservation& obs = problem->observations[k];
    const PixelSpline::Support& support = at[k].support;
    const Eigen::Matrix3d& base = at[k].base;
    std::vector<double*> blocks{poses[obs.grid].data(), poses[obs.grid].data() + 4};
    for (int j = 0; j < 4; ++j) {
      for (int i = 0; i < 4; ++i) {
        const int index = spline.Index(support.col0 + i, support.row0 + j);
        blocks.push_back(spline.control[index].data());
        control_used[index] = true;
      }
    }
    for (int j = 0; non_central && j < 4; ++j) {
      for (int i = 0; i < 4; ++i) {
        blocks.push_back(origins.control[spline.Index(support.col0 + i, support.row0 + j)].data());
      }
    }
    const double lifting_weight = rad_per_px > 0.0 ? kLiftingWeight / rad_per_px : 0.0;
    ceres::CostFunction* cost =
        non_central ? static_cast<ceres::CostFunction*>(new SplineReprojectionCost<true>(
                          support, obs.x_in_board, base, problem->lifting_xi, lifting_weight))
                    : new SplineReprojectionCost<false>(support, obs.x_in_board, base,
                                                        problem->lifting_xi, lifting_weight);
    data.push_back(ceres_problem.AddResidualBlock(
        cost, options.huber_scale > 0.0 ? new ceres::HuberLoss(options.huber_scale) : nullptr,
        blocks));
    if (!grid_seen[obs.grid]) {
      grid_seen[obs.grid] = true;
      ceres_problem.SetManifold(blocks[0], &rotation_manifold);
      if (problem->grid_constant[obs.grid] || obs.grid == problem->reference_grid) {
        ceres_problem.SetParameterBlockConstant(blocks[0]);
        any_constant_grid = true;
      }
      if (problem->grid_constant[obs.grid]) ceres_problem.SetParameterBlockConstant(blocks[1]);
    }
  }
  if (data.empty()) {
    *error = "the spline bundle adjustment has no observations";
    return false;
  }
  if (!any_constant_grid) {
    *error = "the spline bundle adjustment needs a constant grid to fix the rotation";
    return false;
  }
  if (non_central && !problem->spline_constant &&
      std::none_of(problem->grid_constant.begin(), problem->grid_constant.end(),
                   [](bool constant) { return constant; })) {
    *error = "the non-central spline bundle adjustment needs a constant grid to fix the frame";
    return false;
  }
  if (problem->spline_constant) {
    for (size_t i = 0; i < control_used.size(); ++i) {
      if (!control_used[i]) continue;
      ceres_problem.SetParameterBlockConstant(spline.control[i].data());
      if (non_central) ceres_problem.SetParameterBlockConstant(origins.control[i].data());
    }
  }
  if (problem->curvature_penalty > 0.0 && rad_per_px > 0.0) {
    // Control points without data are tied to the others only through the penalty; with it they
    // all take part, so the whole spline stays smooth.
    AddSplineCurvaturePenalty(problem->curvature_penalty, rad_per_px, &spline, &ceres_problem);
  }
  if (non_central && problem->origin_curvature_penalty > 0.0 && rad_per_px > 0.0) {
    // Metres of origin to pixels: an origin moved across its ray by e turns the direction to a
    // point at the points' RMS distance by e / distance.
    double sum = 0.0;
    for (const PixelObservation& obs : problem->observations) {
      sum += (problem->cam_from_board[obs.grid] * obs.x_in_board).squaredNorm();
    }
    const double distance = std::sqrt(sum / problem->observations.size());
    const double weight = std::sqrt(problem->origin_curvature_penalty) / (rad_per_px * distance);
    auto add_term = [&](const auto& indices, const auto& coefficients) {
      constexpr int kN = static_cast<int>(std::tuple_size_v<std::decay_t<decltype(indices)>>);
      std::vector<double*> blocks;
      for (int index : indices) blocks.push_back(origins.control[index].data());
      ceres_problem.AddResidualBlock(CurvatureCost<kN>::Create(coefficients, weight), nullptr,
                                     blocks);
    };
    ForEachCurvatureTerm(origins, add_term);
  }
  if (!SolveAndSummarise(options, ceres::SPARSE_NORMAL_CHOLESKY, &ceres_problem, data, summary,
                         error, /*data_residuals=*/2)) {
    return false;
  }
  for (size_t g = 0; g < num_grids; ++g) {
    if (grid_seen[g]) problem->cam_from_board[g] = FromBlock(poses[g]);
  }
  return true;
}

namespace {

// The point-to-line vector (metres) of a grid point and a line block (origin, direction).
class NonCentralRayCost {
 public:
  explicit NonCentralRayCost(const Eigen::Vector3d& x_in_board) : x_in_board_(x_in_board) {}

  template <typename T>
  bool operator()(const T* line, const T* pose, T* residual) const {
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> origin(line);
    const Eigen::Matrix<T, 3, 1> direction =
        Eigen::Map<const Eigen::Matrix<T, 3, 1>>(line + 3).normalized();
    const Eigen::Matrix<T, 3, 1> v = TransformPoint(pose, x_in_board_) - origin;
    Eigen::Map<Eigen::Matrix<T, 3, 1>> r(residual);
    r = v - v.dot(direction) * direction;
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector3d& x_in_board) {
    return new ceres::AutoDiffCostFunction<NonCentralRayCost, 3, 6, 7>(
        new NonCentralRayCost(x_in_board));
  }

 private:
  Eigen::Vector3d x_in_board_;
};

}  // namespace

bool AdjustNonCentralRays(const BundleAdjustmentOptions& options, NonCentralRayProblem* problem,
                          BundleAdjustmentSummary* summary, std::string* error) {
  if (!options.IsValid(error)) return false;
  const size_t num_grids = problem->ref_from_board.size();
  const size_t num_rays = problem->lines_in_ref.size();
  if (problem->grid_constant.size() != num_grids || problem->ray_constant.size() != num_rays) {
    *error = "the non-central bundle adjustment's constant flags do not match its grids and rays";
    return false;
  }
  std::vector<PoseBlock> poses(num_grids);
  for (size_t g = 0; g < num_grids; ++g) poses[g] = ToBlock(problem->ref_from_board[g]);
  std::vector<Eigen::Matrix<double, 6, 1>> lines(num_rays);
  for (size_t r = 0; r < num_rays; ++r) {
    lines[r] << problem->lines_in_ref[r].origin, problem->lines_in_ref[r].direction.normalized();
  }
  std::vector<bool> grid_seen(num_grids, false), ray_seen(num_rays, false);
  bool any_constant_grid = false;

  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem ceres_problem(problem_options);
  std::unique_ptr<ceres::Manifold> pose_manifold(NewPoseManifold());
  ceres::LineManifold<3> line_manifold;
  std::vector<ceres::ResidualBlockId> data;
  for (const RayObservation& obs : problem->observations) {
    if (obs.ray < 0 || static_cast<size_t>(obs.ray) >= num_rays || obs.grid < 0 ||
        static_cast<size_t>(obs.grid) >= num_grids) {
      *error = "a ray observation names a ray or grid that does not exist";
      return false;
    }
    double* line = lines[obs.ray].data();
    double* pose = poses[obs.grid].data();
    data.push_back(ceres_problem.AddResidualBlock(
        NonCentralRayCost::Create(obs.x_in_board),
        options.huber_scale > 0.0 ? new ceres::HuberLoss(options.huber_scale) : nullptr, line,
        pose));
    if (!ray_seen[obs.ray]) {
      ray_seen[obs.ray] = true;
      ceres_problem.SetManifold(line, &line_manifold);
      if (problem->ray_constant[obs.ray]) ceres_problem.SetParameterBlockConstant(line);
    }
    if (!grid_seen[obs.grid]) {
      grid_seen[obs.grid] = true;
      ceres_problem.SetManifold(pose, pose_manifold.get());
      if (problem->grid_constant[obs.grid]) {
        ceres_problem.SetParameterBlockConstant(pose);
        any_constant_grid = true;
      }
    }
  }
  if (data.empty()) {
    *error = "the non-central bundle adjustment has no observations";
    return false;
  }
  if (!any_constant_grid) {
    *error = "the non-central bundle adjustment needs a constant grid to fix the frame";
    return false;
  }
  constexpr int kMaxDenseSchurGrids = 100;
  const int grids_seen = static_cast<int>(std::count(grid_seen.begin(), grid_seen.end(), true));
  const ceres::LinearSolverType solver =
      grids_seen > kMaxDenseSchurGrids ? ceres::ITERATIVE_SCHUR : ceres::DENSE_SCHUR;
  if (!SolveAndSummarise(options, solver, &ceres_problem, data, summary, error)) return false;
  for (size_t g = 0; g < num_grids; ++g) {
    if (grid_seen[g]) problem->ref_from_board[g] = FromBlock(poses[g]);
  }
  for (size_t r = 0; r < num_rays; ++r) {
    Ray& ray = problem->lines_in_ref[r];
    const Eigen::Vector3d direction = lines[r].tail<3>().normalized();
    const Eigen::Vector3d origin = lines[r].head<3>();
    // Keep the origin where it was along the line, and the direction's sign.
    ray.origin = origin + (ray.origin - origin).dot(direction) * direction;
    ray.direction = direction.dot(ray.direction) >= 0.0 ? direction : -direction;
  }
  return true;
}

}  // namespace raycal
