#include "calib/rig_calibrator.h"

#include <ceres/ceres.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <set>

#include "calib/bundle_adjustment.h"
#include "calib/pose_block.h"
#include "calib/statistics.h"

namespace raycal {
namespace {

std::string Quoted(const std::string& text) { return "'" + text + "'"; }

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();

double RotationAngle(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle();
}

// A detected point seen by a fixed ray of one camera at one instant: the reprojection residual in
// pixels, (t - (t . d) d) / radians_per_px with t the unit vector from the ray's origin to the
// point (camera frame) and d the ray's direction.
struct RigRayCost {
  RigRayCost(const Ray& ray, const Eigen::Vector3d& x_in_board, double inv_rad_per_px)
      : ray_(ray), x_in_board_(x_in_board), inv_rad_per_px_(inv_rad_per_px) {}

  template <typename T>
  bool operator()(const T* rig_from_camera, const T* rig_from_board, T* residual) const {
    const Eigen::Matrix<T, 3, 1> x_in_rig = TransformPoint(rig_from_board, x_in_board_);
    const Eigen::Map<const Eigen::Quaternion<T>> rotation(rig_from_camera);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> translation(rig_from_camera + 4);
    const Eigen::Matrix<T, 3, 1> x_in_cam = rotation.conjugate() * (x_in_rig - translation);
    Eigen::Matrix<T, 3, 1> t = x_in_cam - ray_.origin.cast<T>();
    t /= t.norm();
    const Eigen::Matrix<T, 3, 1> d = ray_.direction.cast<T>();
    const Eigen::Matrix<T, 3, 1> r = (t - t.dot(d) * d) * T(inv_rad_per_px_);
    residual[0] = r[0];
    residual[1] = r[1];
    residual[2] = r[2];
    return true;
  }

  static ceres::CostFunction* Create(const Ray& ray, const Eigen::Vector3d& x_in_board,
                                     double inv_rad_per_px) {
    return new ceres::AutoDiffCostFunction<RigRayCost, 3, 7, 7>(
        new RigRayCost(ray, x_in_board, inv_rad_per_px));
  }

 private:
  Ray ray_;
  Eigen::Vector3d x_in_board_;
  double inv_rad_per_px_;
};

// The ray of `pixel` and the model's radians per pixel there (angle to the ray one pixel along u,
// or along -u at the right edge). False where the model gives no ray.
bool RayAndScale(const GenericCamera& camera, const Eigen::Vector2d& pixel, Ray* ray,
                 double* rad_per_px) {
  if (!camera.Unproject(pixel, ray, Reach::kExtended)) return false;
  Ray next;
  if (!camera.Unproject(pixel + Eigen::Vector2d(1.0, 0.0), &next, Reach::kExtended) &&
      !camera.Unproject(pixel - Eigen::Vector2d(1.0, 0.0), &next, Reach::kExtended)) {
    return false;
  }
  *rad_per_px = std::acos(std::clamp(ray->direction.dot(next.direction), -1.0, 1.0));
  return *rad_per_px > 0.0;
}

// The robust average of one pair's per-instant estimates of camera_a_from_camera_b.
Eigen::Isometry3d RobustPairAverage(const std::vector<Eigen::Isometry3d>& estimates,
                                    const RigCalibratorOptions& options) {
  const size_t n = estimates.size();
  // The medoid under a distance that adds the angle (in units of the inlier angle) and the
  // distance (in units of the inlier distance at the estimates' median baseline).
  std::vector<double> baselines;
  for (const Eigen::Isometry3d& e : estimates) baselines.push_back(e.translation().norm());
  std::nth_element(baselines.begin(), baselines.begin() + n / 2, baselines.end());
  const double distance_unit = options.pair_inlier_distance_fraction * baselines[n / 2] +
                               options.pair_inlier_distance_floor_m;
  auto distance = [&](const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
    return RotationAngle(a.linear(), b.linear()) / options.pair_inlier_angle_rad +
           (a.translation() - b.translation()).norm() / distance_unit;
  };
  size_t medoid = 0;
  double best = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < n; ++i) {
    double sum = 0.0;
    for (size_t j = 0; j < n; ++j) sum += std::min(distance(estimates[i], estimates[j]), 10.0);
    if (sum < best) {
      best = sum;
      medoid = i;
    }
  }
  const Eigen::Isometry3d& centre = estimates[medoid];
  const double inlier_distance =
      options.pair_inlier_distance_fraction * centre.translation().norm() +
      options.pair_inlier_distance_floor_m;
  std::vector<Eigen::Isometry3d> inliers;
  for (const Eigen::Isometry3d& e : estimates) {
    if (RotationAngle(e.linear(), centre.linear()) <= options.pair_inlier_angle_rad &&
        (e.translation() - centre.translation()).norm() <= inlier_distance) {
      inliers.push_back(e);
    }
  }
  return AveragePoses(inliers);
}

// One detected point of one camera at one instant (board frame, metres; pixels).
struct RigObservation {
  int camera = 0;
  int instant = 0;
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
  Eigen::Vector3d x_in_board = Eigen::Vector3d::Zero();
};

// Step 5's residuals (RigRayCost, pixels): overall before and after, and per camera.
struct RigResiduals {
  double initial_rms_px = 0.0;
  double final_rms_px = 0.0;
  int iterations = 0;
  std::vector<double> rms_px;
  std::vector<int> num_points;
};

// Solves a rig adjustment single-threaded with `linear_solver` and options.max_iterations; false
// with "WHAT failed: ..." when Ceres gives no usable solution. *iterations: those it took.
bool SolveRigProblem(ceres::LinearSolverType linear_solver, const RigCalibratorOptions& options,
                     const std::string& what, ceres::Problem* problem, int* iterations,
                     std::string* error) {
  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type = linear_solver;
  solver_options.max_num_iterations = options.max_iterations;
  solver_options.num_threads = 1;
  solver_options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, problem, &summary);
  if (!summary.IsSolutionUsable()) {
    *error = what + " failed: " + summary.message;
    return false;
  }
  *iterations = static_cast<int>(summary.iterations.size()) - 1;
  return true;
}

// The poses (every rig_from_camera but the first's, every instant's) adjusted with each camera's
// rays fixed (solve), or only the residuals evaluated at the current ones (!solve).
bool AdjustPosesWithRaysFixed(const std::vector<RigObservation>& observations,
                              const RigCalibratorOptions& options, bool solve, RigCalibration* rig,
                              RigResiduals* out, std::string* error) {
  const int n = static_cast<int>(rig->cameras.size());
  std::vector<PoseBlock> camera_blocks(n), instant_blocks(rig->instants.size());
  for (int c = 0; c < n; ++c) camera_blocks[c] = ToBlock(rig->cameras[c].rig_from_camera);
  for (size_t t = 0; t < rig->instants.size(); ++t)
    instant_blocks[t] = ToBlock(rig->instants[t].rig_from_board);
  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  std::unique_ptr<ceres::Manifold> manifold(NewPoseManifold());
  std::vector<ceres::ResidualBlockId> residuals;
  std::vector<const RigObservation*> residual_observation;
  for (const RigObservation& o : observations) {
    Ray ray;
    double rad_per_px = 0.0;
    if (!RayAndScale(rig->cameras[o.camera].camera, o.pixel, &ray, &rad_per_px)) continue;
    residuals.push_back(
        problem.AddResidualBlock(RigRayCost::Create(ray, o.x_in_board, 1.0 / rad_per_px),
                                 new ceres::HuberLoss(options.huber_px),
                                 camera_blocks[o.camera].data(), instant_blocks[o.instant].data()));
    residual_observation.push_back(&o);
  }
  for (int c = 0; c < n; ++c) {
    if (problem.HasParameterBlock(camera_blocks[c].data()))
      problem.SetManifold(camera_blocks[c].data(), manifold.get());
  }
  for (PoseBlock& block : instant_blocks) {
    if (problem.HasParameterBlock(block.data())) problem.SetManifold(block.data(), manifold.get());
  }
  if (problem.HasParameterBlock(camera_blocks[0].data()))
    problem.SetParameterBlockConstant(camera_blocks[0].data());
  auto rms = [&](RigResiduals* per) {
    double sum = 0.0;
    std::vector<double> sum_per_camera(n, 0.0);
    for (size_t k = 0; k < residuals.size(); ++k) {
      Eigen::Vector3d r;
      double cost = 0.0;
      problem.EvaluateResidualBlock(residuals[k], false, &cost, r.data(), nullptr);
      sum += r.squaredNorm();
      if (per == nullptr) continue;
      const RigObservation& o = *residual_observation[k];
      sum_per_camera[o.camera] += r.squaredNorm();
      ++per->num_points[o.camera];
    }
    if (per != nullptr) {
      for (int c = 0; c < n; ++c) {
        per->rms_px[c] =
            per->num_points[c] > 0 ? std::sqrt(sum_per_camera[c] / per->num_points[c]) : 0.0;
      }
    }
    return residuals.empty() ? 0.0 : std::sqrt(sum / residuals.size());
  };
  RigResiduals result;
  result.rms_px.assign(n, 0.0);
  result.num_points.assign(n, 0);
  result.initial_rms_px = rms(nullptr);
  if (solve) {
    if (!SolveRigProblem(ceres::DENSE_SCHUR, options, "the rig adjustment", &problem,
                         &result.iterations, error)) {
      return false;
    }
    for (int c = 0; c < n; ++c) rig->cameras[c].rig_from_camera = FromBlock(camera_blocks[c]);
    for (size_t t = 0; t < rig->instants.size(); ++t) {
      if (rig->instants[t].posed) rig->instants[t].rig_from_board = FromBlock(instant_blocks[t]);
    }
  }
  result.final_rms_px = rms(&result);
  *out = std::move(result);
  return true;
}

// The rotation fit_from_camera into the frame where the interpolant's lifting s_z + xi |s| = 1
// holds (calib/generic_camera.h; the calibrator turned the interpolant out of it into the camera
// frame): with a parametric base, the inverse of the base's spline_from_camera; without one, the
// normal n of the least-squares n . s = 1 - xi |s| over the interpolant's values at `pixels` turned
// onto z.
Eigen::Matrix3d LiftingFrame(const PixelSpline& spline, double lifting_xi,
                             const std::vector<Eigen::Vector2d>& pixels) {
  if (spline.base) return spline.base->spline_from_camera.transpose();
  Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
  Eigen::Vector3d right = Eigen::Vector3d::Zero();
  for (const Eigen::Vector2d& pixel : pixels) {
    const Eigen::Vector3d s = spline.Evaluate(pixel);
    normal += s * s.transpose();
    right += s * (1.0 - lifting_xi * s.norm());
  }
  const Eigen::Vector3d n = normal.ldlt().solve(right);
  if (!(n.norm() > 1e-9) || !n.allFinite()) return Eigen::Matrix3d::Identity();
  return Eigen::Quaterniond::FromTwoVectors(n.normalized(), Eigen::Vector3d::UnitZ())
      .toRotationMatrix();
}

// The spline refinement's reprojection block (NewSplineReprojectionCost, calib/bundle_adjustment.h)
// of a camera in the rig: cam_from_board = (rig_from_fit)^-1 * rig_from_board, with the rotation
// of rig_from_fit held fixed (the rotation gauge, see AdjustJointly). Parameter blocks: the
// translation of rig_from_camera (3, metres), the rotation (4, Eigen quaternion coefficients) and
// translation (3) of rig_from_board, then the inner block's 16 control points.
class RigSplineCost final : public ceres::CostFunction {
 public:
  RigSplineCost(ceres::CostFunction* inner, const Eigen::Quaterniond& rig_from_fit)
      : inner_(inner), rig_from_fit_(rig_from_fit.normalized()) {
    set_num_residuals(inner->num_residuals());
    mutable_parameter_block_sizes()->push_back(3);
    mutable_parameter_block_sizes()->push_back(4);
    mutable_parameter_block_sizes()->push_back(3);
    const std::vector<int32_t>& sizes = inner->parameter_block_sizes();
    for (size_t i = 2; i < sizes.size(); ++i) mutable_parameter_block_sizes()->push_back(sizes[i]);
    // d (fit_from_rig * q) / d q: the product is linear in q's coefficients.
    for (int k = 0; k < 4; ++k) {
      Eigen::Quaterniond unit;
      unit.coeffs() = Eigen::Vector4d::Unit(k);
      left_product_.col(k) = (rig_from_fit_.conjugate() * unit).coeffs();
    }
    fit_from_rig_ = rig_from_fit_.conjugate().toRotationMatrix();
  }

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const Eigen::Map<const Eigen::Vector3d> rig_t_camera(parameters[0]);
    const Eigen::Map<const Eigen::Vector4d> board_q(parameters[1]);
    const Eigen::Map<const Eigen::Vector3d> board_t(parameters[2]);
    const Eigen::Vector4d cam_q = left_product_ * board_q;
    const Eigen::Vector3d cam_t = fit_from_rig_ * (board_t - rig_t_camera);
    const int num_blocks = static_cast<int>(parameter_block_sizes().size());
    std::vector<const double*> inner_parameters{cam_q.data(), cam_t.data()};
    for (int i = 3; i < num_blocks; ++i) inner_parameters.push_back(parameters[i]);
    if (jacobians == nullptr) return inner_->Evaluate(inner_parameters.data(), residuals, nullptr);
    const int rows = num_residuals();
    Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor> d_q(rows, 4);
    Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> d_t(rows, 3);
    std::vector<double*> inner_jacobians{d_q.data(), d_t.data()};
    for (int i = 3; i < num_blocks; ++i) inner_jacobians.push_back(jacobians[i]);
    if (!inner_->Evaluate(inner_parameters.data(), residuals, inner_jacobians.data())) return false;
    using RowMajor3 = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
    using RowMajor4 = Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>;
    if (jacobians[0] != nullptr)
      Eigen::Map<RowMajor3>(jacobians[0], rows, 3) = -d_t * fit_from_rig_;
    if (jacobians[1] != nullptr) Eigen::Map<RowMajor4>(jacobians[1], rows, 4) = d_q * left_product_;
    if (jacobians[2] != nullptr) Eigen::Map<RowMajor3>(jacobians[2], rows, 3) = d_t * fit_from_rig_;
    return true;
  }

 private:
  std::unique_ptr<ceres::CostFunction> inner_;
  Eigen::Quaterniond rig_from_fit_;
  Eigen::Matrix4d left_product_;
  Eigen::Matrix3d fit_from_rig_;
};

// Every camera's interpolant, the translation of every rig_from_camera but the first's and every
// instant's rig_from_board adjusted together on every observation, with the single camera's final
// refinement's residuals and curvature penalty (calib/bundle_adjustment.h) and a Huber loss. Each
// camera's interpolant absorbs a turn of the camera almost freely (as it does a turn of its
// reference grid alone), so the rotations of rig_from_camera are held at step 5's and the rotation
// of the instant with the most points fixes the rig's.
bool AdjustJointly(const std::vector<RigObservation>& observations,
                   const RigCalibratorOptions& options, RigCalibration* rig, int* iterations,
                   std::string* error) {
  const int n = static_cast<int>(rig->cameras.size());
  std::vector<std::vector<Eigen::Vector2d>> pixels(n);
  std::vector<int> instant_points(rig->instants.size(), 0);
  for (const RigObservation& o : observations) {
    pixels[o.camera].push_back(o.pixel);
    ++instant_points[o.instant];
  }
  std::vector<PixelSpline> splines(n);
  std::vector<Eigen::Matrix3d> fit_from_camera(n);
  std::vector<double> rad_per_px(n, 0.0), lifting_xi(n, 0.0);
  for (int c = 0; c < n; ++c) {
    const GenericCamera& camera = rig->cameras[c].camera;
    if (camera.kind != CameraKind::kCentral || !camera.origins.empty() || pixels[c].empty()) {
      *error = "camera " + Quoted(rig->cameras[c].name) +
               " cannot join the rig's joint adjustment: it needs a central model and points";
      return false;
    }
    lifting_xi[c] = rig->cameras[c].report.statistics.lifting_xi;
    fit_from_camera[c] = LiftingFrame(camera.directions, lifting_xi[c], pixels[c]);
    splines[c] = camera.directions;
    splines[c].Rotate(fit_from_camera[c]);
    rad_per_px[c] = SplineRadiansPerPixel(splines[c], pixels[c]);
    if (!(rad_per_px[c] > 0.0)) {
      *error = "camera " + Quoted(rig->cameras[c].name) + ": its interpolant is degenerate";
      return false;
    }
  }
  std::vector<Eigen::Vector3d> camera_translation(n);
  for (int c = 0; c < n; ++c) camera_translation[c] = rig->cameras[c].rig_from_camera.translation();
  std::vector<Eigen::Vector4d> board_rotation(rig->instants.size());
  std::vector<Eigen::Vector3d> board_translation(rig->instants.size());
  for (size_t t = 0; t < rig->instants.size(); ++t) {
    board_rotation[t] = Eigen::Quaterniond(rig->instants[t].rig_from_board.linear()).coeffs();
    board_translation[t] = rig->instants[t].rig_from_board.translation();
  }
  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  ceres::EigenQuaternionManifold rotation_manifold;
  for (const RigObservation& o : observations) {
    const int c = o.camera;
    const Eigen::Quaterniond rig_from_fit(rig->cameras[c].rig_from_camera.linear() *
                                          fit_from_camera[c].transpose());
    std::vector<double*> blocks{camera_translation[c].data(), board_rotation[o.instant].data(),
                                board_translation[o.instant].data()};
    const PixelSpline::Support support = splines[c].SupportAt(o.pixel);
    for (int j = 0; j < 4; ++j) {
      for (int i = 0; i < 4; ++i) {
        blocks.push_back(
            splines[c].control[splines[c].Index(support.col0 + i, support.row0 + j)].data());
      }
    }
    problem.AddResidualBlock(
        new RigSplineCost(NewSplineReprojectionCost(splines[c], o.pixel, o.x_in_board,
                                                    lifting_xi[c], kLiftingWeight / rad_per_px[c]),
                          rig_from_fit),
        new ceres::HuberLoss(options.huber_px), blocks);
  }
  for (int c = 0; c < n; ++c) {
    const double penalty = rig->cameras[c].camera.curvature_penalty;
    if (penalty > 0.0) AddSplineCurvaturePenalty(penalty, rad_per_px[c], &splines[c], &problem);
  }
  problem.SetParameterBlockConstant(camera_translation[0].data());
  const int reference = static_cast<int>(
      std::max_element(instant_points.begin(), instant_points.end()) - instant_points.begin());
  for (size_t t = 0; t < rig->instants.size(); ++t) {
    if (instant_points[t] == 0) continue;
    problem.SetManifold(board_rotation[t].data(), &rotation_manifold);
    if (static_cast<int>(t) == reference)
      problem.SetParameterBlockConstant(board_rotation[t].data());
  }
  if (!SolveRigProblem(ceres::SPARSE_NORMAL_CHOLESKY, options, "the rig's joint adjustment",
                       &problem, iterations, error)) {
    return false;
  }
  for (int c = 0; c < n; ++c) {
    splines[c].Rotate(fit_from_camera[c].transpose());
    rig->cameras[c].camera.directions = std::move(splines[c]);
    rig->cameras[c].rig_from_camera.translation() = camera_translation[c];
  }
  for (size_t t = 0; t < rig->instants.size(); ++t) {
    if (instant_points[t] == 0) continue;
    rig->instants[t].rig_from_board.linear() =
        Eigen::Quaterniond(board_rotation[t]).normalized().toRotationMatrix();
    rig->instants[t].rig_from_board.translation() = board_translation[t];
  }
  return true;
}

}  // namespace

bool RigCalibratorOptions::IsValid(std::string* error) const {
  if (!(pair_inlier_angle_rad > 0.0) || !(pair_inlier_distance_fraction >= 0.0) ||
      !(pair_inlier_distance_floor_m > 0.0)) {
    *error = "the rig's pair inlier thresholds must be positive";
    return false;
  }
  if (!(huber_px > 0.0) || max_iterations < 0) {
    *error = "the rig adjustment needs a positive Huber scale and iterations >= 0";
    return false;
  }
  return clustering.IsValid(error) && camera.IsValid(error);
}

Eigen::Isometry3d AveragePoses(const std::vector<Eigen::Isometry3d>& poses) {
  Eigen::Matrix3d rotation_sum = Eigen::Matrix3d::Zero();
  Eigen::Vector3d translation_sum = Eigen::Vector3d::Zero();
  for (const Eigen::Isometry3d& pose : poses) {
    rotation_sum += pose.linear();
    translation_sum += pose.translation();
  }
  // The rotation nearest the mean matrix (Frobenius): U diag(1, 1, det(U V^T)) V^T.
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(rotation_sum,
                                              Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d flip = Eigen::Matrix3d::Identity();
  flip(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
  Eigen::Isometry3d mean = Eigen::Isometry3d::Identity();
  mean.linear() = svd.matrixU() * flip * svd.matrixV().transpose();
  mean.translation() = translation_sum / static_cast<double>(poses.size());
  return mean;
}

bool CalibrateRig(const Board& board, const std::vector<RigCameraData>& cameras,
                  const RigCalibratorOptions& options, RigCalibration* rig, std::string* error) {
  if (!options.IsValid(error)) return false;
  const int n = static_cast<int>(cameras.size());
  if (n < 2) {
    *error = "a rig needs at least two cameras, got " + std::to_string(n);
    return false;
  }
  std::set<std::string> names;
  for (const RigCameraData& camera : cameras) {
    if (camera.name.empty()) {
      *error = "a rig camera has an empty name";
      return false;
    }
    if (!names.insert(camera.name).second) {
      *error = "two rig cameras are named " + Quoted(camera.name);
      return false;
    }
  }
  // Before any calibration: a camera none of whose image names another camera has cannot join.
  std::map<std::string, int> cameras_with_name;
  for (const RigCameraData& camera : cameras) {
    std::set<std::string> own;
    for (const ImageMatches& image : camera.images) {
      if (!own.insert(image.name).second) {
        *error = "camera " + Quoted(camera.name) + " has two images named " + Quoted(image.name) +
                 "; a name is one instant";
        return false;
      }
    }
    for (const std::string& name : own) ++cameras_with_name[name];
  }
  for (const RigCameraData& camera : cameras) {
    const bool shares =
        std::any_of(camera.images.begin(), camera.images.end(),
                    [&](const ImageMatches& image) { return cameras_with_name[image.name] > 1; });
    if (!shares) {
      *error = "camera " + Quoted(camera.name) +
               " shares no board with the others: none of its images has the name of another "
               "camera's image (the same file name = the same instant); take images of a board "
               "seen by it and another camera at once";
      return false;
    }
  }
  RigCalibration out;

  // 1. Each camera alone.
  CalibratorOptions camera_options = options.camera;
  camera_options.defer_to_finish = true;
  out.cameras.resize(n);
  for (int c = 0; c < n; ++c) {
    RigCameraResult& result = out.cameras[c];
    result.name = cameras[c].name;
    IncrementalCalibrator calibrator(board, cameras[c].width, cameras[c].height, camera_options);
    for (const ImageMatches& image : cameras[c].images) calibrator.AddImage(image);
    std::string camera_error;
    bool ok = false;
    try {
      ok = calibrator.Finish(&result.camera, &result.report, &camera_error);
    } catch (const std::exception& e) {
      camera_error = std::string("it failed unexpectedly: ") + e.what();
    }
    if (!ok) {
      *error = "camera " + Quoted(result.name) + " cannot be calibrated: " + camera_error;
      return false;
    }
  }

  // The instants, and per camera and instant the used image's index.
  std::map<std::string, int> instant_index;
  std::vector<std::map<int, int>> image_at(n);  // camera -> instant -> image index
  for (int c = 0; c < n; ++c) {
    for (size_t i = 0; i < cameras[c].images.size(); ++i) {
      const std::string& name = cameras[c].images[i].name;
      auto [it, inserted] = instant_index.emplace(name, static_cast<int>(out.instants.size()));
      if (inserted) out.instants.push_back(RigInstant{name});
      if (i < out.cameras[c].report.state.size() &&
          out.cameras[c].report.state[i] == ImageState::kUsed) {
        image_at[c][it->second] = static_cast<int>(i);
        ++out.instants[it->second].num_cameras;
      }
    }
  }
  auto cam_from_board = [&](int c, int instant) {
    return out.cameras[c].report.cam_from_board[image_at[c].at(instant)];
  };

  // 2. Pairs: the shared instants.
  std::vector<std::vector<std::vector<int>>> shared(n, std::vector<std::vector<int>>(n));
  for (int a = 0; a < n; ++a) {
    for (int b = a + 1; b < n; ++b) {
      for (const auto& [instant, image] : image_at[a]) {
        if (image_at[b].count(instant)) {
          shared[a][b].push_back(instant);
          shared[b][a].push_back(instant);
        }
      }
    }
  }
  for (int c = 0; c < n; ++c) {
    std::set<int> with_others;
    for (int o = 0; o < n; ++o) with_others.insert(shared[c][o].begin(), shared[c][o].end());
    out.cameras[c].num_shared_instants = static_cast<int>(with_others.size());
  }

  // 3. The spanning tree from camera 0, most shared instants first (Prim).
  out.tree_parent.assign(n, -1);
  out.tree_shared_instants.assign(n, 0);
  std::vector<bool> placed(n, false);
  placed[0] = true;
  for (int step = 1; step < n; ++step) {
    int best_from = -1, best_to = -1;
    size_t best_count = 0;
    for (int a = 0; a < n; ++a) {
      if (!placed[a]) continue;
      for (int b = 0; b < n; ++b) {
        if (!placed[b] && shared[a][b].size() > best_count) {
          best_count = shared[a][b].size();
          best_from = a;
          best_to = b;
        }
      }
    }
    if (best_to < 0) {
      std::string unplaced;
      for (int c = 0; c < n; ++c) {
        if (placed[c]) continue;
        if (!unplaced.empty()) unplaced += ", ";
        unplaced += Quoted(cameras[c].name);
      }
      const bool lonely =
          std::count_if(placed.begin(), placed.end(), [](bool p) { return !p; }) == 1;
      *error = (lonely ? "camera " : "cameras ") + unplaced + (lonely ? " shares" : " share") +
               " no board with camera " + Quoted(cameras[0].name) +
               " or any camera linked to it: no instant (file name) where it and such a camera "
               "both see the board in an image both calibrations used (an image a camera's "
               "calibration left out does not count; `raycal calibrate` of that camera's folder "
               "says why); take images of a board seen by it and another camera at once";
      return false;
    }
    std::vector<Eigen::Isometry3d> estimates;
    for (int instant : shared[best_from][best_to]) {
      estimates.push_back(cam_from_board(best_from, instant) *
                          cam_from_board(best_to, instant).inverse());
    }
    out.cameras[best_to].rig_from_camera =
        out.cameras[best_from].rig_from_camera * RobustPairAverage(estimates, options);
    out.tree_parent[best_to] = best_from;
    out.tree_shared_instants[best_to] = static_cast<int>(best_count);
    placed[best_to] = true;
  }

  // 4. One pose per instant, from the first camera that used it.
  for (size_t t = 0; t < out.instants.size(); ++t) {
    for (int c = 0; c < n; ++c) {
      if (!image_at[c].count(static_cast<int>(t))) continue;
      out.instants[t].rig_from_board =
          out.cameras[c].rig_from_camera * cam_from_board(c, static_cast<int>(t));
      out.instants[t].posed = true;
      break;
    }
  }

  // 5. The poses with the rays fixed, then everything jointly.
  std::vector<RigObservation> observations;
  for (int c = 0; c < n; ++c) {
    for (const auto& [instant, image] : image_at[c]) {
      for (const Match& match : cameras[c].images[image].matches) {
        if (match.point_id < 0) continue;
        observations.push_back({c, instant, match.pixel,
                                Eigen::Vector3d(match.x_in_board.x(), match.x_in_board.y(), 0)});
      }
    }
  }
  RigResiduals residuals;
  if (!AdjustPosesWithRaysFixed(observations, options, /*solve=*/true, &out, &residuals, error)) {
    return false;
  }
  out.initial_rms_px = residuals.initial_rms_px;
  out.iterations = residuals.iterations;
  if (options.joint_adjustment) {
    int iterations = 0;
    if (!AdjustJointly(observations, options, &out, &iterations, error)) return false;
    out.iterations += iterations;
    if (!AdjustPosesWithRaysFixed(observations, options, /*solve=*/false, &out, &residuals,
                                  error)) {
      return false;
    }
  }
  out.final_rms_px = residuals.final_rms_px;

  for (int c = 0; c < n; ++c) {
    out.cameras[c].rig_num_points = residuals.num_points[c];
    out.cameras[c].rig_rms_px = residuals.rms_px[c];
  }

  // 6. The centres.
  for (RigCameraResult& result : out.cameras) {
    std::vector<Ray> rays_in_rig;
    for (const RaySample& sample : result.camera.samples) {
      Ray ray;
      ray.origin = result.rig_from_camera * sample.ray.origin;
      ray.direction = result.rig_from_camera.linear() * sample.ray.direction;
      rays_in_rig.push_back(ray);
    }
    if (!LeastSquaresRayPoint(rays_in_rig, &result.centre_in_rig, &result.centre_spread_m)) {
      *error = "camera " + Quoted(result.name) +
               ": its calibrated rays have no least-squares centre (fewer than two, or parallel)";
      return false;
    }
  }

  // 7. The rig as one non-central camera: its rays clustered, each cluster's camera.
  std::vector<Ray> rig_rays;
  std::vector<int> camera_of_ray;
  for (int c = 0; c < n; ++c) {
    const RigCameraResult& result = out.cameras[c];
    for (const RaySample& sample : result.camera.samples) {
      rig_rays.push_back({result.rig_from_camera * sample.ray.origin,
                          result.rig_from_camera.linear() * sample.ray.direction});
      camera_of_ray.push_back(c);
    }
  }
  std::string clustering_error;
  if (!ClusterRays(rig_rays, options.clustering, &out.ray_clusters, &clustering_error)) {
    *error = "the rig's rays cannot be clustered into optical centres: " + clustering_error;
    return false;
  }
  for (size_t k = 0; k < out.ray_clusters.clusters.size(); ++k) {
    std::vector<int> count(n, 0);
    for (size_t r = 0; r < rig_rays.size(); ++r) {
      if (out.ray_clusters.assignment[r] == static_cast<int>(k)) ++count[camera_of_ray[r]];
    }
    const int best = static_cast<int>(std::max_element(count.begin(), count.end()) - count.begin());
    out.ray_cluster_camera.push_back(best);
    const int size = out.ray_clusters.clusters[k].num_rays;
    out.ray_cluster_purity.push_back(size > 0 ? static_cast<double>(count[best]) / size : 0.0);
  }
  *rig = std::move(out);
  return true;
}

bool EvaluateRigHeldOut(const RigCalibration& rig, const std::vector<RigCameraData>& held_out,
                        RigHeldOut* result, std::string* error) {
  const size_t n = rig.cameras.size();
  if (held_out.size() != n) {
    *error = "the held-out images have " + std::to_string(held_out.size()) + " cameras, the rig " +
             std::to_string(n);
    return false;
  }
  RigHeldOut out;
  out.rms_px.assign(n, kNan);
  out.num_points.assign(n, 0);
  std::vector<double> sum_sq(n, 0.0);
  // The instants, in order of first appearance, and per camera its image of each.
  std::vector<std::string> names;
  std::map<std::string, std::vector<int>> image_of;  // instant -> per camera image index or -1
  for (size_t c = 0; c < n; ++c) {
    for (size_t i = 0; i < held_out[c].images.size(); ++i) {
      const std::string& name = held_out[c].images[i].name;
      auto [it, inserted] = image_of.emplace(name, std::vector<int>(n, -1));
      if (inserted) names.push_back(name);
      it->second[c] = static_cast<int>(i);
    }
  }
  for (const std::string& name : names) {
    const std::vector<int>& image = image_of[name];
    // The initial pose from the first camera that poses its image alone.
    Eigen::Isometry3d rig_from_board = Eigen::Isometry3d::Identity();
    std::string reason = "no camera saw it";
    bool posed = false;
    for (size_t c = 0; c < n && !posed; ++c) {
      if (image[c] < 0) continue;
      ImageStatistics statistics;
      Eigen::Isometry3d cam_from_board;
      std::string camera_reason;
      if (EvaluateHeldOutImage(rig.cameras[c].camera, held_out[c].images[image[c]], &statistics,
                               &cam_from_board, &camera_reason)) {
        rig_from_board = rig.cameras[c].rig_from_camera * cam_from_board;
        posed = true;
      } else {
        reason = rig.cameras[c].name + ": " + camera_reason;
      }
    }
    if (!posed) {
      out.not_posed.push_back(name + ": " + reason);
      continue;
    }
    // Refined over every camera that sees it, the rig fixed.
    PoseBlock board_block = ToBlock(rig_from_board);
    std::vector<PoseBlock> camera_blocks(n);
    ceres::Problem::Options problem_options;
    problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    ceres::Problem problem(problem_options);
    std::unique_ptr<ceres::Manifold> manifold(NewPoseManifold());
    std::vector<std::pair<ceres::ResidualBlockId, size_t>> residuals;
    for (size_t c = 0; c < n; ++c) {
      if (image[c] < 0) continue;
      camera_blocks[c] = ToBlock(rig.cameras[c].rig_from_camera);
      for (const Match& match : held_out[c].images[image[c]].matches) {
        Ray ray;
        double rad_per_px = 0.0;
        if (match.point_id < 0 ||
            !RayAndScale(rig.cameras[c].camera, match.pixel, &ray, &rad_per_px))
          continue;
        residuals.emplace_back(
            problem.AddResidualBlock(
                RigRayCost::Create(ray,
                                   Eigen::Vector3d(match.x_in_board.x(), match.x_in_board.y(), 0),
                                   1.0 / rad_per_px),
                nullptr, camera_blocks[c].data(), board_block.data()),
            c);
      }
      if (problem.HasParameterBlock(camera_blocks[c].data()))
        problem.SetParameterBlockConstant(camera_blocks[c].data());
    }
    problem.SetManifold(board_block.data(), manifold.get());
    ceres::Solver::Options solver_options;
    solver_options.linear_solver_type = ceres::DENSE_QR;
    solver_options.max_num_iterations = 50;
    solver_options.num_threads = 1;
    solver_options.logging_type = ceres::SILENT;
    ceres::Solver::Summary summary;
    ceres::Solve(solver_options, &problem, &summary);
    if (!summary.IsSolutionUsable()) {
      out.not_posed.push_back(name + ": its pose refinement failed");
      continue;
    }
    ++out.num_posed;
    for (const auto& [id, c] : residuals) {
      Eigen::Vector3d r;
      double cost = 0.0;
      problem.EvaluateResidualBlock(id, false, &cost, r.data(), nullptr);
      sum_sq[c] += r.squaredNorm();
      ++out.num_points[c];
    }
  }
  for (size_t c = 0; c < n; ++c) {
    if (out.num_points[c] > 0) out.rms_px[c] = std::sqrt(sum_sq[c] / out.num_points[c]);
  }
  *result = std::move(out);
  return true;
}

}  // namespace raycal
