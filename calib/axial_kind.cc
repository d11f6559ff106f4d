#include "calib/axial_kind.h"

#include <ceres/ceres.h>
#include <ceres/line_manifold.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <utility>

#include "calib/noncentral_kind.h"
#include "calib/pose_block.h"
#include "calib/statistics.h"

namespace raycal {
namespace {

// Rays closer than this to the axis' direction do not say where they cut it (the ray of a
// spherical mirror's centre is the axis itself); t's spline carries them over from their
// neighbours.
constexpr double kMinAxisAngleRad = 2.0 * 3.14159265358979323846 / 180.0;
// The Huber scale of the refinement, in multiples of the initial RMS residual (pixels).
constexpr double kHuberFactor = 3.0;
// The weight of the spline-scale residual |s| - |s_0| (the direction is s / |s|, so the scale is a
// gauge the curvature penalty would otherwise shrink), per radian-per-pixel.
constexpr double kScaleWeight = 1.0;

// The data residual of one detected point: the chord between the pixel's direction
// d = s / |s| and the direction from its origin o = a + t u / |u| to the point x = pose * P, over
// the field's radians per pixel; then scale_weight (|s| - |s_0|). A function of the spline value
// s (linear in the 16 direction control points), of t (linear in 16 scalar control points), the
// axis (a, u) and the pose; only that function goes through automatic differentiation.
class AxialReprojectionCost final : public ceres::CostFunction {
 public:
  AxialReprojectionCost(const PixelSpline::Support& support, const Eigen::Vector3d& base,
                        const Eigen::Vector3d& x_in_board, double inv_rad_per_px,
                        double scale_weight, double initial_norm)
      : support_(support),
        base_(base),
        x_in_board_(x_in_board),
        inv_rad_per_px_(inv_rad_per_px),
        scale_weight_(scale_weight),
        initial_norm_(initial_norm) {
    set_num_residuals(4);
    mutable_parameter_block_sizes()->push_back(4);  // rotation (Eigen quaternion coefficients)
    mutable_parameter_block_sizes()->push_back(3);  // translation
    for (int i = 0; i < 16; ++i) mutable_parameter_block_sizes()->push_back(3);  // directions
    for (int i = 0; i < 16; ++i) mutable_parameter_block_sizes()->push_back(1);  // t
    mutable_parameter_block_sizes()->push_back(6);  // axis: point, direction
  }

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    // Jet variables: pose (7), s (3), a (3), u (3), t (1).
    using Jet = ceres::Jet<double, 17>;
    Eigen::Vector3d s = base_;
    double t = 0.0;
    for (int i = 0; i < 16; ++i) {
      s += support_.weight[i] * Eigen::Map<const Eigen::Vector3d>(parameters[2 + i]);
      t += support_.weight[i] * parameters[18 + i][0];
    }
    const double* axis = parameters[34];
    Jet pose[7];
    for (int i = 0; i < 7; ++i) pose[i] = Jet(i < 4 ? parameters[0][i] : parameters[1][i - 4], i);
    Eigen::Matrix<Jet, 3, 1> js, ja, ju;
    for (int k = 0; k < 3; ++k) {
      js[k] = Jet(s[k], 7 + k);
      ja[k] = Jet(axis[k], 10 + k);
      ju[k] = Jet(axis[3 + k], 13 + k);
    }
    const Jet jt(t, 16);
    const Jet norm = js.norm();
    if (!(norm.a > 1e-12) || !(ju.norm().a > 1e-12)) return false;
    const Eigen::Matrix<Jet, 3, 1> to_point =
        TransformPoint(pose, x_in_board_) - (ja + jt * ju / ju.norm());
    if (!(to_point.norm().a > 1e-12)) return false;
    const Eigen::Matrix<Jet, 3, 1> r = (js / norm - to_point / to_point.norm()) * inv_rad_per_px_;
    for (int k = 0; k < 3; ++k) residuals[k] = r[k].a;
    residuals[3] = scale_weight_ * (norm.a - initial_norm_);
    if (jacobians == nullptr) return true;
    const Eigen::Vector3d scale_gradient = scale_weight_ * s / norm.a;
    auto row = [&](int k, int v) { return k < 3 ? r[k].v[v] : 0.0; };
    for (int k = 0; k < 4; ++k) {
      if (jacobians[0] != nullptr) {
        for (int i = 0; i < 4; ++i) jacobians[0][k * 4 + i] = row(k, i);
      }
      if (jacobians[1] != nullptr) {
        for (int i = 0; i < 3; ++i) jacobians[1][k * 3 + i] = row(k, 4 + i);
      }
      if (jacobians[34] != nullptr) {
        for (int i = 0; i < 6; ++i) jacobians[34][k * 6 + i] = row(k, 10 + i);
      }
      for (int i = 0; i < 16; ++i) {
        const double w = support_.weight[i];
        if (jacobians[2 + i] != nullptr) {
          for (int j = 0; j < 3; ++j) {
            jacobians[2 + i][k * 3 + j] = w * (k < 3 ? r[k].v[7 + j] : scale_gradient[j]);
          }
        }
        if (jacobians[18 + i] != nullptr) jacobians[18 + i][k] = w * row(k, 16);
      }
    }
    return true;
  }

 private:
  PixelSpline::Support support_;
  Eigen::Vector3d base_;  // the direction field's base at the pixel (zero without one)
  Eigen::Vector3d x_in_board_;
  double inv_rad_per_px_;
  double scale_weight_;
  double initial_norm_;
};

// One curvature term of ForEachCurvatureTerm: weight * sum_i c_i x_i over N blocks of `dim`
// values each (3 for directions, 1 for t), `dim` residuals.
class CurvatureTermCost final : public ceres::CostFunction {
 public:
  CurvatureTermCost(std::vector<double> coefficients, int dim)
      : coefficients_(std::move(coefficients)), dim_(dim) {
    set_num_residuals(dim);
    for (size_t i = 0; i < coefficients_.size(); ++i) {
      mutable_parameter_block_sizes()->push_back(dim);
    }
  }

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    for (int k = 0; k < dim_; ++k) {
      residuals[k] = 0.0;
      for (size_t i = 0; i < coefficients_.size(); ++i) {
        residuals[k] += coefficients_[i] * parameters[i][k];
      }
    }
    if (jacobians == nullptr) return true;
    for (size_t i = 0; i < coefficients_.size(); ++i) {
      if (jacobians[i] == nullptr) continue;
      for (int k = 0; k < dim_; ++k) {
        for (int j = 0; j < dim_; ++j) jacobians[i][k * dim_ + j] = k == j ? coefficients_[i] : 0.0;
      }
    }
    return true;
  }

 private:
  std::vector<double> coefficients_;
  int dim_;
};

// The axial model of a non-central `camera` (its poses cam_from_board, the detected points of
// `used`): steps 2 and 3 of the header; on success *camera is the axial model and *cam_from_board
// its poses.
class AxialRefinement {
 public:
  AxialRefinement(const CalibrationState& state, const std::vector<int>& used)
      : s_(state), used_(used) {}

  bool Run(GenericCamera* camera, std::vector<Eigen::Isometry3d>* cam_from_board,
           BundleAdjustmentSummary* summary, std::string* error) const {
    std::vector<Ray> rays;
    for (const RaySample& sample : camera->samples) rays.push_back(sample.ray);
    // A central start: any line through the centre, here its z axis.
    Ray axis{Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ()};
    if (!camera->origins.empty() && !FitAxis(rays, &axis)) {
      *error = "no axis could be fitted to the " + std::to_string(rays.size()) + " calibrated rays";
      return false;
    }
    // Step 2: t at every ray not along the axis, fitted as origins on the axis.
    const double min_sin2 = std::pow(std::sin(kMinAxisAngleRad), 2);
    std::vector<OriginObservation> on_axis;
    for (const RaySample& sample : camera->samples) {
      double sin2 = 0.0;
      const double t = AxisParameter(axis, sample.ray, &sin2);
      if (sin2 >= min_sin2) on_axis.push_back({sample.pixel, axis.At(t)});
    }
    PixelSpline origins =
        PixelSpline::Layout(s_.width, s_.height, camera->directions.knot_spacing_px);
    if (on_axis.size() < 4 ||
        !FitOriginSpline(on_axis, camera->curvature_penalty, &origins, error)) {
      *error = "no axial origin field: " +
               (on_axis.size() < 4 ? std::string("too few rays cross the axis") : *error);
      return false;
    }
    std::vector<double> t_control(origins.control.size());
    for (size_t i = 0; i < t_control.size(); ++i) {
      t_control[i] = (origins.control[i] - axis.origin).dot(axis.direction);
    }
    // Step 3: the joint refinement.
    PixelSpline& directions = camera->directions;
    std::vector<PoseBlock> poses(cam_from_board->size());
    for (int g : used_) poses[g] = ToBlock((*cam_from_board)[g]);
    Eigen::Matrix<double, 6, 1> axis_block;
    axis_block << axis.origin, axis.direction;

    struct At {
      int grid;
      Eigen::Vector3d x_in_board;
      PixelSpline::Support support;
      Eigen::Vector3d base;
    };
    std::vector<At> at;
    std::vector<Eigen::Vector2d> at_pixel;
    double sum_rad_per_px = 0.0, sum_distance = 0.0;
    for (int g : used_) {
      for (const Match& m : s_.grids[g].matches.matches) {
        Eigen::Vector3d su, sv;
        const Eigen::Vector3d value = directions.Evaluate(m.pixel, &su, &sv);
        const double norm = value.norm();
        if (!(norm > 1e-12)) continue;
        const Eigen::Vector3d d = value / norm;
        sum_rad_per_px +=
            0.5 * ((su - d * d.dot(su)).squaredNorm() + (sv - d * d.dot(sv)).squaredNorm()) /
            (norm * norm);
        const Eigen::Vector3d x = (*cam_from_board)[g] * OnBoard(m.x_in_board);
        sum_distance += x.squaredNorm();
        at.push_back(
            {g, OnBoard(m.x_in_board), directions.SupportAt(m.pixel), directions.BaseAt(m.pixel)});
        at_pixel.push_back(m.pixel);
      }
    }
    if (at.size() < 16) {
      *error = "too few detected points for the axial refinement";
      return false;
    }
    const double rad_per_px = std::sqrt(sum_rad_per_px / at.size());
    const double distance = std::sqrt(sum_distance / at.size());
    if (!(rad_per_px > 0.0) || !(distance > 0.0)) {
      *error = "the direction field is degenerate at the detected points";
      return false;
    }

    ceres::Problem::Options problem_options;
    problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    ceres::Problem problem(problem_options);
    ceres::EigenQuaternionManifold rotation_manifold;
    ceres::LineManifold<3> line_manifold;
    // Owned here until the problem takes them.
    std::vector<AxialReprojectionCost*> costs;
    std::vector<std::vector<double*>> blocks_of(at.size());
    for (size_t k = 0; k < at.size(); ++k) {
      const At& obs = at[k];
      std::vector<double*>& blocks = blocks_of[k];
      blocks = {poses[obs.grid].data(), poses[obs.grid].data() + 4};
      for (int j = 0; j < 4; ++j) {
        for (int i = 0; i < 4; ++i) {
          blocks.push_back(
              directions.control[directions.Index(obs.support.col0 + i, obs.support.row0 + j)]
                  .data());
        }
      }
      for (int j = 0; j < 4; ++j) {
        for (int i = 0; i < 4; ++i) {
          blocks.push_back(
              &t_control[directions.Index(obs.support.col0 + i, obs.support.row0 + j)]);
        }
      }
      blocks.push_back(axis_block.data());
      const double initial_norm = (obs.base + directions.EvaluateControls(at_pixel[k])).norm();
      costs.push_back(new AxialReprojectionCost(obs.support, obs.base, obs.x_in_board,
                                                1.0 / rad_per_px, kScaleWeight / rad_per_px,
                                                initial_norm));
    }
    // The initial RMS (pixels) sets the Huber scale.
    auto data_rms = [&](std::vector<double>* norms) {
      double sum = 0.0;
      for (size_t k = 0; k < at.size(); ++k) {
        double r[4];
        if (!costs[k]->Evaluate(blocks_of[k].data(), r, nullptr)) continue;
        const double n2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
        if (norms != nullptr) norms->push_back(std::sqrt(n2));
        sum += n2;
      }
      return std::sqrt(sum / at.size());
    };
    *summary = BundleAdjustmentSummary{};
    summary->num_residuals = static_cast<int>(at.size());
    summary->initial_rms = data_rms(nullptr);
    const double huber = kHuberFactor * std::max(summary->initial_rms, 1e-6);
    std::vector<bool> seen(poses.size(), false);
    std::vector<ceres::ResidualBlockId> data;
    for (size_t k = 0; k < at.size(); ++k) {
      data.push_back(problem.AddResidualBlock(costs[k], new ceres::HuberLoss(huber), blocks_of[k]));
      const int g = at[k].grid;
      if (seen[g]) continue;
      seen[g] = true;
      problem.SetManifold(poses[g].data(), &rotation_manifold);
      if (g == used_.front()) {  // the frame
        problem.SetParameterBlockConstant(poses[g].data());
        problem.SetParameterBlockConstant(poses[g].data() + 4);
      }
    }
    costs.clear();
    problem.SetManifold(axis_block.data(), &line_manifold);
    auto add_curvature = [&](PixelSpline& layout, auto&& block_of, int dim, double weight) {
      ForEachCurvatureTerm(layout, [&](const auto& indices, const auto& coefficients) {
        std::vector<double*> blocks;
        std::vector<double> scaled;
        for (size_t i = 0; i < indices.size(); ++i) {
          blocks.push_back(block_of(indices[i]));
          scaled.push_back(weight * coefficients[i]);
        }
        problem.AddResidualBlock(new CurvatureTermCost(std::move(scaled), dim), nullptr, blocks);
      });
    };
    if (camera->curvature_penalty > 0.0) {
      // Angular data to pixels; metres of origin along the axis to pixels at the points' RMS
      // distance (as the non-central refinement, calib/bundle_adjustment.h).
      const double weight = std::sqrt(camera->curvature_penalty) / rad_per_px;
      add_curvature(
          directions, [&](int i) { return directions.control[i].data(); }, 3, weight);
      add_curvature(
          origins, [&](int i) { return &t_control[i]; }, 1, weight / distance);
    }
    ceres::Solver::Options options;
    options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    options.max_num_iterations = s_.options.spline_adjustment.max_iterations;
    options.function_tolerance = s_.options.spline_adjustment.function_tolerance;
    options.num_threads = 1;
    options.logging_type = ceres::SILENT;
    ceres::Solver::Summary solver_summary;
    ceres::Solve(options, &problem, &solver_summary);
    if (!solver_summary.IsSolutionUsable()) {
      *error = "the axial refinement failed: " + solver_summary.message;
      return false;
    }
    summary->iterations = static_cast<int>(solver_summary.iterations.size()) - 1;
    summary->converged = solver_summary.termination_type == ceres::CONVERGENCE;
    {
      // The data residuals at the solution.
      double sum = 0.0;
      std::vector<double> norms;
      for (ceres::ResidualBlockId id : data) {
        double r[4], cost = 0.0;
        problem.EvaluateResidualBlock(id, false, &cost, r, nullptr);
        norms.push_back(std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]));
        sum += norms.back() * norms.back();
      }
      summary->final_rms = std::sqrt(sum / std::max<size_t>(norms.size(), 1));
      for (size_t k = 0; k < norms.size(); ++k) {
        if (norms[k] > s_.options.spline_adjustment.outlier_factor * summary->final_rms) {
          summary->outliers.push_back(static_cast<int>(k));
        }
      }
    }
    axis.direction = axis_block.tail<3>().normalized();
    const Eigen::Vector3d a = axis_block.head<3>();
    axis.origin = a - a.dot(axis.direction) * axis.direction;
    const double shift = (a - axis.origin).dot(axis.direction);
    for (size_t i = 0; i < t_control.size(); ++i) {
      origins.control[i] = axis.At(t_control[i] + shift);
    }
    camera->kind = CameraKind::kAxial;
    camera->origins = std::move(origins);
    for (RaySample& sample : camera->samples) {
      const Eigen::Vector3d d = directions.Evaluate(sample.pixel).normalized();
      const Eigen::Vector3d o = camera->origins.Evaluate(sample.pixel);
      sample.ray = {o - o.dot(d) * d, d};
    }
    for (int g : used_) (*cam_from_board)[g] = FromBlock(poses[g]);
    return true;
  }

 private:
  const CalibrationState& s_;
  const std::vector<int>& used_;
};

// The non-central kind's calibration, its model made axial in BuildModel.
class AxialKindSolver : public CameraKindSolver {
 public:
  explicit AxialKindSolver(const CalibrationState& state)
      : s_(state), lines_(MakeNonCentralKindSolver(state)) {}

  void Reset() override { lines_->Reset(); }
  bool Initialize(const std::vector<int>& candidates, std::vector<int>* used,
                  std::vector<std::string>* unused_reason, std::string* error) override {
    return lines_->Initialize(candidates, used, unused_reason, error);
  }
  bool PoseGrid(int grid, double* rms_rad, std::string* reason) override {
    return lines_->PoseGrid(grid, rms_rad, reason);
  }
  void AddRays(int grid, const std::vector<int>& nodes) override { lines_->AddRays(grid, nodes); }
  bool AdjustLocal(int grid, const std::vector<int>& new_nodes, std::string* error) override {
    return lines_->AdjustLocal(grid, new_nodes, error);
  }
  bool AdjustAll(BundleAdjustmentSummary* summary, std::string* error) override {
    return lines_->AdjustAll(summary, error);
  }
  bool HasRay(int node) const override { return lines_->HasRay(node); }
  double RmsMetres() const override { return lines_->RmsMetres(); }
  double RmsRadians() const override { return lines_->RmsRadians(); }
  double RmsPixels() const override { return lines_->RmsPixels(); }

  // Two candidates, made axial (AxialRefinement): the non-central model, and a central
  // calibration of every added image (the non-central one cannot calibrate a central camera, the
  // paper's 3.3: on a noisy pinhole its lines were 34 px off). The one with the smaller RMS
  // reprojection error over its grids' detected points is kept.
  bool BuildModel(std::vector<int>* final_used, GenericCamera* camera, CalibrationReport* report,
                  std::string* error) override {
    std::vector<int> line_used;
    GenericCamera line;
    CalibrationReport line_report = *report;
    std::string line_error;
    bool line_ok = lines_->BuildModel(&line_used, &line, &line_report, &line_error);
    if (line_ok && line_used.empty()) {
      line_ok = false;
      line_error = "the non-central model rests on no image";
    }
    line_ok = line_ok && AxialRefinement(s_, line_used)
                             .Run(&line, &line_report.cam_from_board,
                                  &line_report.spline_adjustment, &line_error);

    std::vector<int> central_used;
    GenericCamera central;
    CalibrationReport central_report = *report;
    std::string central_error;
    bool central_ok = CentralStart(&central_used, &central, &central_report, &central_error);
    central_ok = central_ok && AxialRefinement(s_, central_used)
                                   .Run(&central, &central_report.cam_from_board,
                                        &central_report.spline_adjustment, &central_error);
    if (!line_ok && !central_ok) {
      *error = "the axial model failed: from the non-central model: " + line_error +
               "; from the central one: " + central_error;
      return false;
    }
    const bool take_central =
        central_ok &&
        (!line_ok || UsedGridsReprojectionRms(s_, central, central_used, central_report) <=
                         UsedGridsReprojectionRms(s_, line, line_used, line_report));
    *final_used = take_central ? std::move(central_used) : std::move(line_used);
    *camera = take_central ? std::move(central) : std::move(line);
    *report = take_central ? std::move(central_report) : std::move(line_report);
    return true;
  }

 private:
  // The central calibration of every added image: its model, used grids and poses (camera frame)
  // and its interpolant's statistics in *report.
  bool CentralStart(std::vector<int>* used, GenericCamera* camera, CalibrationReport* report,
                    std::string* error) const {
    CalibratorOptions options = s_.options;
    options.kind = CameraKind::kCentral;
    options.defer_to_finish = true;
    options.progress = nullptr;
    IncrementalCalibrator calibrator(s_.board, s_.width, s_.height, options);
    for (const CalibrationGrid& grid : s_.grids) calibrator.AddImage(grid.matches);
    CalibrationReport central;
    if (!calibrator.Finish(camera, &central, error)) return false;
    used->clear();
    for (size_t g = 0; g < central.state.size(); ++g) {
      if (central.state[g] == ImageState::kUsed) used->push_back(static_cast<int>(g));
    }
    if (used->empty()) {
      *error = "the central model rests on no image";
      return false;
    }
    report->cam_from_board = central.cam_from_board;
    report->statistics.noncentral_poses = "interpolant";
    report->statistics.knot_spacing_px = camera->directions.knot_spacing_px;
    report->statistics.curvature_penalty = camera->curvature_penalty;
    report->statistics.lifting_xi = central.statistics.lifting_xi;
    return true;
  }

  const CalibrationState& s_;
  std::unique_ptr<CameraKindSolver> lines_;
};

}  // namespace

bool FitAxis(const std::vector<Ray>& rays, Ray* axis) {
  if (rays.size() < 4) return false;
  // Moments in units of the rays' RMS distance from the origin, so that both halves of each row
  // weigh alike.
  double sum = 0.0;
  for (const Ray& ray : rays) sum += ray.origin.squaredNorm();
  const double scale = std::max(std::sqrt(sum / rays.size()), 1e-6);
  Eigen::Matrix<double, 6, 6> normal = Eigen::Matrix<double, 6, 6>::Zero();
  for (const Ray& ray : rays) {
    Eigen::Matrix<double, 6, 1> row;
    // [m, d] . [u, m_a / scale] = m . u + d . m_a / scale.
    row << ray.origin.cross(ray.direction) / scale, ray.direction;
    normal += row * row.transpose();
  }
  if (!normal.allFinite()) return false;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> solver(normal);
  const Eigen::Matrix<double, 6, 1> v = solver.eigenvectors().col(0);
  Eigen::Vector3d u = v.head<3>();
  const double u_norm = u.norm();
  if (!(u_norm > 1e-9)) return false;
  u /= u_norm;
  Eigen::Vector3d m = v.tail<3>() * scale / u_norm;
  m -= m.dot(u) * u;  // the Plücker constraint u . m = 0
  axis->direction = u;
  axis->origin = u.cross(m);  // m = a x u, the point closest to the origin
  return axis->origin.allFinite();
}

double AxisParameter(const Ray& axis, const Ray& ray, double* sin2) {
  const Eigen::Vector3d w = axis.origin - ray.origin;
  const double b = axis.direction.dot(ray.direction);
  *sin2 = std::max(0.0, 1.0 - b * b);
  if (!(*sin2 > 1e-15)) return 0.0;
  return (b * ray.direction.dot(w) - axis.direction.dot(w)) / *sin2;
}

std::unique_ptr<CameraKindSolver> MakeAxialKindSolver(const CalibrationState& state) {
  return std::make_unique<AxialKindSolver>(state);
}

}  // namespace raycal
