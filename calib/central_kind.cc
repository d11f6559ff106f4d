#include "calib/central_kind.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "calib/anchor_camera.h"
#include "calib/bundle_adjustment.h"
#include "calib/central_init.h"
#include "calib/ray_pose.h"

namespace raycal {
namespace {

class CentralKindSolver : public CameraKindSolver {
 public:
  explicit CentralKindSolver(const CalibrationState& state) : s_(state) { Reset(); }

  void Reset() override {
    reference_ = -1;
    centre_.setZero();
    ray_direction_.assign(s_.lattice.size(), Eigen::Vector3d::UnitZ());
    rms_m_ = rms_rad_ = rms_px_ = 0.0;
  }

  bool Initialize(const std::vector<int>& candidates, std::vector<int>* used,
                  std::vector<std::string>* unused_reason, std::string* error) override {
    EnsureGrids();
    std::vector<ImageMatches> inputs;
    for (int g : candidates) inputs.push_back(s_.grids[g].matches);
    CentralInit init;
    if (!InitializeCentral(s_.board, inputs, s_.options.init, &init, error)) return false;
    reference_ = candidates[init.reference];
    centre_ = init.centre_in_ref;
    used->clear();
    unused_reason->assign(candidates.size(), std::string());
    for (size_t k = 0; k < candidates.size(); ++k) {
      if (init.ref_from_board[k].has_value()) {
        ref_from_board_[candidates[k]] = *init.ref_from_board[k];
        used->push_back(candidates[k]);
      } else {
        (*unused_reason)[k] = init.unused_reason[k];
      }
    }
    // Rays through the centre and the mean direction of the grid points each node sees.
    std::vector<Eigen::Vector3d> sum(s_.lattice.size(), Eigen::Vector3d::Zero());
    std::vector<uint8_t> seen(s_.lattice.size(), 0);
    for (int g : *used) {
      for (const auto& [node, x] : s_.grids[g].coverage) {
        sum[node] += (ref_from_board_[g] * OnBoard(x) - centre_).normalized();
        seen[node] = 1;
      }
    }
    for (int node = 0; node < s_.lattice.size(); ++node) {
      if (seen[node]) ray_direction_[node] = sum[node].normalized();
    }
    return true;
  }

  bool PoseGrid(int g, std::string* reason) override {
    EnsureGrids();
    std::vector<Ray> rays;
    std::vector<Eigen::Vector3d> x_in_board;
    for (const auto& [node, x] : s_.grids[g].coverage) {
      if (!s_.ray_calibrated[node]) continue;
      Ray ray;
      ray.origin = centre_;
      ray.direction = ray_direction_[node];
      rays.push_back(ray);
      x_in_board.push_back(OnBoard(x));
    }
    std::vector<int> inliers;
    std::string error;
    RayPoseOptions pose_options = s_.options.pose;
    pose_options.inlier_angle_rad = std::max(pose_options.inlier_angle_rad, 4.0 * rms_rad_);
    if (!EstimatePoseFromRays(rays, x_in_board, pose_options, &ref_from_board_[g], &inliers,
                              &error)) {
      *reason = "no pose from the calibrated rays: " + error;
      return false;
    }
    if (inliers.size() < s_.options.min_inlier_fraction * rays.size()) {
      *reason = "inconsistent with the calibration (" + std::to_string(inliers.size()) + " of " +
                std::to_string(rays.size()) + " shared rays agree with one pose)";
      return false;
    }
    return true;
  }

  void AddRays(int g, const std::vector<int>& nodes) override {
    EnsureGrids();
    for (const auto& [node, x] : s_.grids[g].coverage) {
      if (!std::binary_search(nodes.begin(), nodes.end(), node)) continue;
      ray_direction_[node] = (ref_from_board_[g] * OnBoard(x) - centre_).normalized();
    }
  }

  double RmsMetres() const override { return rms_m_; }
  double RmsPixels() const override { return rms_px_; }

  bool AdjustAll(BundleAdjustmentSummary* summary, std::string* error) override {
    EnsureGrids();
    RayProblem ray_problem = MakeRayProblem(s_.UsedGrids());
    if (!AdjustCentralRays(s_.options.ray_adjustment, &ray_problem.problem, summary, error)) {
      return false;
    }
    TakeRayProblem(ray_problem);
    return true;
  }

  // The paper's refinement of an added grid: its pose and its new rays, the rest held fixed.
  bool AdjustLocal(int grid, const std::vector<int>& new_nodes, std::string* error) override {
    EnsureGrids();
    RayProblem ray_problem = MakeRayProblem({grid});
    CentralRayProblem& p = ray_problem.problem;
    p.centre_constant = true;
    p.ray_constant.assign(p.directions_in_ref.size(), true);
    for (size_t r = 0; r < ray_problem.node_of_ray.size(); ++r) {
      if (std::binary_search(new_nodes.begin(), new_nodes.end(), ray_problem.node_of_ray[r])) {
        p.ray_constant[r] = false;
      }
    }
    BundleAdjustmentSummary summary;
    if (!AdjustCentralRays(s_.options.ray_adjustment, &p, &summary, error)) return false;
    TakeRayProblem(ray_problem);
    return true;
  }

  bool BuildModel(std::vector<int>* final_used, GenericCamera* camera, CalibrationReport* report,
                  std::string* error) override {
    EnsureGrids();
    std::vector<int> used = s_.UsedGrids();
    // Camera frame: origin at the optical centre, z along the mean calibrated ray.
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (int node = 0; node < s_.lattice.size(); ++node) {
      if (s_.ray_calibrated[node]) mean += ray_direction_[node];
    }
    const Eigen::Vector3d z = mean.norm() > 1e-9 ? mean.normalized() : Eigen::Vector3d::UnitZ();
    Eigen::Isometry3d cam_from_ref = Eigen::Isometry3d::Identity();
    cam_from_ref.linear() =
        Eigen::Quaterniond::FromTwoVectors(z, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    cam_from_ref.translation() = -(cam_from_ref.linear() * centre_);
    std::vector<Eigen::Isometry3d> cam_from_board(s_.grids.size(), Eigen::Isometry3d::Identity());
    for (int g : used) cam_from_board[g] = cam_from_ref * ref_from_board_[g];

    std::vector<PixelObservation> observations;
    for (int g : used) {
      for (const Match& m : s_.grids[g].matches.matches) {
        observations.push_back({m.pixel, g, OnBoard(m.x_in_board)});
      }
    }
    // The poses: the anchor's (calib/anchor_camera.h) when that parametric camera fits the points
    // about as well as the interpolant does on its poses; otherwise the ray adjustment's, refined
    // jointly with the interpolant. With the anchor, pending grids that share too few calibrated
    // rays to be posed by them are posed by the anchor's rays and join the interpolant.
    Candidate chosen;
    DirectionSplineProblem problem;
    AnchorFit anchor;
    std::string anchor_error;
    std::vector<int> anchored_used = used;
    std::vector<PixelObservation> anchored_observations = observations;
    const bool anchored =
        s_.options.anchor_tolerance > 0.0 &&
        FitAnchorCamera(observations, cam_from_board, &anchor, &anchor_error) &&
        PoseWithAnchor(&anchor, &anchored_used, &anchored_observations) &&
        FitInterpolant(anchored_observations, anchor.cam_from_board, anchored_used,
                       /*poses_constant=*/true, &chosen, &problem, &report->spline_adjustment,
                       error) &&
        anchor.rms_px <= (1.0 + s_.options.anchor_tolerance) * report->spline_adjustment.final_rms;
    if (anchored) {
      report->statistics.pose_anchor = AnchorFamilyName(anchor.camera.family);
      report->statistics.anchor_rms_px = anchor.rms_px;
      used = std::move(anchored_used);
      observations = std::move(anchored_observations);
    } else if (!FitInterpolant(observations, cam_from_board, used, /*poses_constant=*/false,
                               &chosen, &problem, &report->spline_adjustment, error)) {
      return false;
    }
    cam_from_board = problem.cam_from_board;

    *camera = GenericCamera{};
    camera->width = s_.width;
    camera->height = s_.height;
    camera->kind = CameraKind::kCentral;
    camera->directions = std::move(problem.directions);
    camera->curvature_penalty = chosen.curvature_penalty;
    // Samples: the paper's rays, through the centre and the mean direction of the grid points a
    // node sees.
    std::vector<Eigen::Vector3d> sum(s_.lattice.size(), Eigen::Vector3d::Zero());
    std::vector<int> count(s_.lattice.size(), 0);
    for (int g : used) {
      for (const auto& [node, x] : s_.grids[g].coverage) {
        sum[node] += (cam_from_board[g] * OnBoard(x)).normalized();
        ++count[node];
      }
    }
    // The camera frame (docs/calibration.md, "Camera frame"): z along the ray of the image centre
    // when a used grid covers it (else the refined rays' mean), x along the image's u direction
    // there. The mean ray followed the images: 2 to 6.6 degrees between a set and the set
    // without a fifth of its images (calibrator_test, TheCameraFrameIsStableAcrossImageSubsets).
    const Eigen::Vector2d image_centre((s_.width - 1) / 2.0, (s_.height - 1) / 2.0);
    const int centre_node = s_.lattice.CellOf(image_centre);
    Eigen::Vector3d axis = Eigen::Vector3d::Zero();
    if (centre_node >= 0 && count[centre_node] > 0) {
      axis = camera->directions.Evaluate(image_centre);
    } else {
      for (int node = 0; node < s_.lattice.size(); ++node) {
        if (count[node] > 0) axis += sum[node].normalized();
      }
    }
    Eigen::Matrix3d turn =
        axis.norm() > 1e-9 && axis.allFinite()
            ? Eigen::Quaterniond::FromTwoVectors(axis.normalized(), Eigen::Vector3d::UnitZ())
                  .toRotationMatrix()
            : Eigen::Matrix3d::Identity();
    turn = AlongImageU(camera->directions, turn) * turn;
    for (Eigen::Vector3d& c : camera->directions.control) c = turn * c;
    for (Eigen::Isometry3d& pose : cam_from_board) pose.prerotate(turn);
    for (int node = 0; node < s_.lattice.size(); ++node) {
      if (count[node] == 0) continue;
      RaySample sample;
      sample.pixel = s_.lattice.Node(node);
      sample.ray.direction = (turn * sum[node]).normalized();
      sample.num_points = count[node];
      camera->samples.push_back(sample);
    }
    report->cam_from_board = cam_from_board;
    report->statistics.knot_spacing_px = chosen.knot_spacing_px;
    report->statistics.curvature_penalty = chosen.curvature_penalty;
    report->statistics.lifting_xi = chosen.lifting_xi;
    report->statistics.validation_rms_rad = chosen.validation_rms_rad;
    *final_used = std::move(used);
    return true;
  }

 private:
  // The central ray problem over the used grids (or one grid) and their calibrated rays.
  struct RayProblem {
    CentralRayProblem problem;
    std::vector<int> node_of_ray;
  };

  RayProblem MakeRayProblem(const std::vector<int>& grids) const {
    RayProblem out;
    CentralRayProblem& p = out.problem;
    p.centre_in_ref = centre_;
    // The centre stays where the initial calibration put it: with free rays, adjusting it drifts
    // it along the axis under noise (the final refinement in pixels refines it,
    // calib/bundle_adjustment.h).
    p.centre_constant = true;
    p.residual = CentralResidual::kAngle;
    p.ref_from_board = ref_from_board_;
    p.grid_constant.assign(s_.grids.size(), false);
    if (reference_ >= 0) p.grid_constant[reference_] = true;
    std::vector<int> ray_of_node(s_.lattice.size(), -1);
    for (int g : grids) {
      for (const auto& [node, x] : s_.grids[g].coverage) {
        if (!s_.ray_calibrated[node]) continue;
        if (ray_of_node[node] < 0) {
          ray_of_node[node] = static_cast<int>(out.node_of_ray.size());
          out.node_of_ray.push_back(node);
          p.directions_in_ref.push_back(ray_direction_[node]);
        }
        p.observations.push_back({ray_of_node[node], g, OnBoard(x)});
      }
    }
    p.ray_constant.assign(p.directions_in_ref.size(), false);
    return out;
  }

  void TakeRayProblem(const RayProblem& solved) {
    centre_ = solved.problem.centre_in_ref;
    for (size_t g = 0; g < s_.grids.size(); ++g) {
      ref_from_board_[g] = solved.problem.ref_from_board[g];
    }
    for (size_t r = 0; r < solved.node_of_ray.size(); ++r) {
      ray_direction_[solved.node_of_ray[r]] = solved.problem.directions_in_ref[r];
    }
    UpdateResidual(solved.problem);
  }

  // Residual RMS in metres and, approximately, in pixels (angle over the lattice's angle per
  // pixel).
  void UpdateResidual(const CentralRayProblem& p) {
    double sum_m = 0.0, sum_rad = 0.0;
    for (const RayObservation& obs : p.observations) {
      Ray ray;
      ray.origin = p.centre_in_ref;
      ray.direction = p.directions_in_ref[obs.ray];
      const Eigen::Vector3d x = p.ref_from_board[obs.grid] * obs.x_in_board;
      const double d = ray.DistanceTo(x);
      sum_m += d * d;
      const double depth = (x - ray.origin).norm();
      if (depth > 0.0) sum_rad += (d / depth) * (d / depth);
    }
    const double n = std::max<size_t>(1, p.observations.size());
    rms_m_ = std::sqrt(sum_m / n);
    rms_rad_ = std::sqrt(sum_rad / n);
    const double rad_per_px = RadiansPerPixel();
    rms_px_ = rad_per_px > 0.0 ? std::sqrt(sum_rad / n) / rad_per_px : 0.0;
  }

  double RadiansPerPixel() const {
    double sum = 0.0;
    int n = 0;
    for (int node = 0; node + 1 < s_.lattice.size(); ++node) {
      if (!s_.ray_calibrated[node] || !s_.ray_calibrated[node + 1] ||
          (node + 1) % s_.lattice.cols == 0) {
        continue;
      }
      sum += std::acos(std::clamp(ray_direction_[node].dot(ray_direction_[node + 1]), -1.0, 1.0));
      ++n;
    }
    return n > 0 ? sum / n / s_.lattice.spacing : 0.0;
  }

  // ---- The model -------------------------------------------------------------------------------

  struct Candidate {
    double knot_spacing_px = 0.0;
    double curvature_penalty = 0.0;
    double lifting_xi = 0.0;
    double validation_rms_rad = std::numeric_limits<double>::infinity();
  };

  static std::vector<DirectionObservation> Directions(const std::vector<PixelObservation>& obs,
                                                      const std::vector<Eigen::Isometry3d>& poses) {
    std::vector<DirectionObservation> out;
    for (const PixelObservation& o : obs) {
      out.push_back({o.pixel, (poses[o.grid] * o.x_in_board).normalized()});
    }
    return out;
  }

  // k-fold validation over used images: the interpolant fitted (poses fixed) without one fold's
  // images, evaluated on them; the candidate with the smallest held-out RMS angle wins.
  // all[i] is the direction of observations[i] (Directions).
  Candidate SelectStiffness(const std::vector<PixelObservation>& observations,
                            const std::vector<DirectionObservation>& all,
                            const std::vector<int>& used) const {
    const int folds = std::min<int>(s_.options.validation_folds, used.size());
    std::vector<int> fold(s_.grids.size(), -1);
    for (size_t k = 0; k < used.size(); ++k) fold[used[k]] = static_cast<int>(k) % folds;
    const double extent = std::max(s_.width, s_.height);
    // The observations of each fold, made once.
    std::vector<std::vector<DirectionObservation>> in_fold(folds);
    for (size_t i = 0; i < observations.size(); ++i) {
      if (fold[observations[i].grid] >= 0) in_fold[fold[observations[i].grid]].push_back(all[i]);
    }
    Candidate best;
    const auto lifting = std::find_if(s_.options.lifting_xis.begin(), s_.options.lifting_xis.end(),
                                      [&](double xi) { return LiftingAdmissible(all, xi); });
    if (lifting == s_.options.lifting_xis.end()) return best;
    const double xi = *lifting;
    for (double fraction : s_.options.knot_spacing_fractions) {
      const double spacing = fraction * extent;
      const PixelSpline layout = PixelSpline::Layout(s_.width, s_.height, spacing);
      const bool coarsest = fraction == s_.options.knot_spacing_fractions.front();
      if (!coarsest && (spacing < s_.options.min_knot_spacing_px ||
                        2 * layout.control.size() > observations.size())) {
        continue;
      }
      // One training system per fold, the sum of the other folds' parts, solved for every penalty.
      const size_t num_penalties = s_.options.curvature_penalties.size();
      std::vector<double> sum(num_penalties, 0.0);
      std::vector<size_t> count(num_penalties, 0);
      std::vector<DirectionSplineSystem> parts;
      parts.reserve(folds);
      for (int f = 0; f < folds; ++f) parts.emplace_back(in_fold[f], xi, layout);
      for (int f = 0; f < folds; ++f) {
        DirectionSplineSystem system(parts[(f + 1) % folds]);
        for (int k = 2; k < folds; ++k) system += parts[(f + k) % folds];
        for (size_t k = 0; k < num_penalties; ++k) {
          PixelSpline spline = layout;
          std::string error;
          if (!system.Solve(s_.options.curvature_penalties[k], &spline, &error)) {
            sum[k] = std::numeric_limits<double>::infinity();
            continue;
          }
          for (const DirectionObservation& o : in_fold[f]) {
            sum[k] += (spline.Evaluate(o.pixel).normalized() - o.direction).squaredNorm();
            ++count[k];
          }
        }
      }
      bool improved = false;
      for (size_t k = 0; k < num_penalties; ++k) {
        const double rms =
            count[k] > 0 ? std::sqrt(sum[k] / count[k]) : std::numeric_limits<double>::infinity();
        if (rms < best.validation_rms_rad) {
          best = {spacing, s_.options.curvature_penalties[k], xi, rms};
          improved = true;
        }
      }
      // The held-out error has one minimum over the spacings: once a finer spacing does no
      // better, the finer ones (the most expensive) are not tried.
      if (!improved) break;
    }
    return best;
  }

  // The interpolant on `cam_from_board`: stiffness by validation, the linear fit, then the joint
  // refinement (poses held constant when poses_constant). *problem holds the result and the
  // refined poses; *summary the refinement's.
  bool FitInterpolant(const std::vector<PixelObservation>& observations,
                      const std::vector<Eigen::Isometry3d>& cam_from_board,
                      const std::vector<int>& used, bool poses_constant, Candidate* chosen,
                      DirectionSplineProblem* problem, BundleAdjustmentSummary* summary,
                      std::string* error) const {
    const std::vector<DirectionObservation> directions = Directions(observations, cam_from_board);
    *chosen = SelectStiffness(observations, directions, used);
    if (!std::isfinite(chosen->validation_rms_rad)) {
      *error =
          "no interpolant could be fitted to the calibrated rays (with a field of view beyond "
          "120 degrees, the liftings need one xi >= 1.5)";
      return false;
    }
    *problem = DirectionSplineProblem{};
    problem->directions = PixelSpline::Layout(s_.width, s_.height, chosen->knot_spacing_px);
    problem->curvature_penalty = chosen->curvature_penalty;
    problem->lifting_xi = chosen->lifting_xi;
    problem->cam_from_board = cam_from_board;
    if (!FitDirectionSpline(directions, chosen->curvature_penalty, chosen->lifting_xi,
                            &problem->directions, error)) {
      return false;
    }
    *summary = BundleAdjustmentSummary{};
    if (!s_.options.refine_interpolant) return true;
    problem->grid_constant.assign(s_.grids.size(), poses_constant);
    problem->reference_grid = poses_constant ? -1 : reference_;
    problem->observations = observations;
    return AdjustDirectionSpline(s_.options.spline_adjustment, problem, summary, error);
  }

  // Poses the pending grids with the anchor's rays (RANSAC as for calibrated rays, at most 20 mrad
  // off: the anchor extrapolates beyond the boards it was fitted to), then refines the anchor with
  // them, and repeats while grids join; appends the grids posed with at least 90% of their points
  // as inliers to *used and their points to *observations. False when a refinement fails.
  bool PoseWithAnchor(AnchorFit* anchor, std::vector<int>* used,
                      std::vector<PixelObservation>* observations) const {
    std::vector<bool> done(s_.grids.size(), false);
    for (int g : *used) done[g] = true;
    RayPoseOptions pose_options = s_.options.pose;
    pose_options.inlier_angle_rad = std::max(pose_options.inlier_angle_rad, 0.02);
    for (bool joined = true; joined;) {
      joined = false;
      for (size_t g = 0; g < s_.grids.size(); ++g) {
        if (done[g] || s_.grids[g].state != ImageState::kPending) continue;
        std::vector<Ray> rays;
        std::vector<Eigen::Vector3d> x_in_board;
        for (const Match& m : s_.grids[g].matches.matches) {
          Ray ray;
          if (!anchor->camera.Unproject(m.pixel, &ray.direction)) break;
          rays.push_back(ray);
          x_in_board.push_back(OnBoard(m.x_in_board));
        }
        std::vector<int> inliers;
        std::string error;
        Eigen::Isometry3d cam_from_board;
        if (rays.size() < s_.grids[g].matches.matches.size() ||
            !EstimatePoseFromRays(rays, x_in_board, pose_options, &cam_from_board, &inliers,
                                  &error) ||
            inliers.size() < 0.9 * rays.size()) {
          continue;
        }
        done[g] = true;
        joined = true;
        anchor->cam_from_board[g] = cam_from_board;
        used->push_back(static_cast<int>(g));
        for (const Match& m : s_.grids[g].matches.matches) {
          observations->push_back({m.pixel, static_cast<int>(g), OnBoard(m.x_in_board)});
        }
      }
      if (joined && !RefineAnchorFit(*observations, anchor)) return false;
    }
    return true;
  }

  // The turn about z after `turn` that puts x along the image's u direction at the image centre:
  // the part orthogonal to z of the difference between the rays of the pixels (cu + 1, cv) and
  // (cu, cv), (cu, cv) = ((W - 1) / 2, (H - 1) / 2), from the interpolant. Identity when that
  // difference is (nearly) along z.
  Eigen::Matrix3d AlongImageU(const PixelSpline& directions, const Eigen::Matrix3d& turn) const {
    const Eigen::Vector2d centre((s_.width - 1) / 2.0, (s_.height - 1) / 2.0);
    const Eigen::Vector3d at = (turn * directions.Evaluate(centre)).normalized();
    const Eigen::Vector3d right =
        (turn * directions.Evaluate(centre + Eigen::Vector2d(1.0, 0.0))).normalized();
    const Eigen::Vector2d u = (right - at).head<2>();
    if (!(u.norm() > 1e-12) || !u.allFinite()) return Eigen::Matrix3d::Identity();
    return Eigen::AngleAxisd(-std::atan2(u.y(), u.x()), Eigen::Vector3d::UnitZ())
        .toRotationMatrix();
  }

  // One pose per added grid (the scheduler adds and removes grids between calls).
  void EnsureGrids() { ref_from_board_.resize(s_.grids.size(), Eigen::Isometry3d::Identity()); }

  const CalibrationState& s_;
  int reference_ = -1;
  Eigen::Vector3d centre_ = Eigen::Vector3d::Zero();  // optical centre, ref frame
  std::vector<Eigen::Vector3d> ray_direction_;        // per lattice node, ref frame
  std::vector<Eigen::Isometry3d> ref_from_board_;     // per grid
  double rms_m_ = 0.0;
  double rms_rad_ = 0.0;
  double rms_px_ = 0.0;
};

}  // namespace

std::unique_ptr<CameraKindSolver> MakeCentralKindSolver(const CalibrationState& state) {
  return std::make_unique<CentralKindSolver>(state);
}

}  // namespace raycal
