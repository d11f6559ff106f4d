#include "calib/central_kind.h"

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <future>
#include <limits>
#include <memory>
#include <utility>

#include "calib/anchor_camera.h"
#include "calib/bundle_adjustment.h"
#include "calib/central_init.h"
#include "calib/ray_pose.h"

namespace raycal {
namespace {

// At most this many grids get the held-out comparison of the anchor's poses with the joint
// refinement (BuildModel); with more, the training residuals decide (the refinement's few extra
// parameters per image no longer fit the noise).
constexpr size_t kHeldOutDecisionMaxGrids = 40;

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
    std::string central_error;
    used->clear();
    unused_reason->assign(candidates.size(), std::string());
    if (InitializeCentral(s_.board, inputs, s_.options.init, &init, &central_error)) {
      reference_ = candidates[init.reference];
      centre_ = init.centre_in_ref;
      for (size_t k = 0; k < candidates.size(); ++k) {
        if (init.ref_from_board[k].has_value()) {
          ref_from_board_[candidates[k]] = *init.ref_from_board[k];
          used->push_back(candidates[k]);
        } else {
          (*unused_reason)[k] = init.unused_reason[k];
        }
      }
    } else if (!InitializeParametric(candidates, used, unused_reason, &central_error)) {
      *error = central_error;
      return false;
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

  bool PoseGrid(int g, double* rms_rad, std::string* reason) override {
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
    return PoseFromCalibratedRays(rays, x_in_board, s_.options, rms_rad_, &ref_from_board_[g],
                                  rms_rad, reason);
  }

  void AddRays(int g, const std::vector<int>& nodes) override {
    EnsureGrids();
    for (const auto& [node, x] : s_.grids[g].coverage) {
      if (!std::binary_search(nodes.begin(), nodes.end(), node)) continue;
      ray_direction_[node] = (ref_from_board_[g] * OnBoard(x) - centre_).normalized();
    }
  }

  double RmsMetres() const override { return rms_m_; }
  double RmsRadians() const override { return rms_rad_; }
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
    // Two candidates when a parametric camera (the pose anchor, calib/anchor_camera.h) can be
    // fitted: the interpolant on the anchor's poses, held fixed, and the interpolant refined
    // jointly with the poses from the ray adjustment's; both with the anchor as the interpolant's
    // base (DirectionBase), in the anchor's frame. The anchor's poses are kept when the anchor
    // fits the points about as well as the joint refinement (its RMS at most 1 + anchor_tolerance
    // times the joint one's): then the camera is in the anchor's family and its poses, which tie
    // the whole image together, are the better ones. A camera outside the families (a wavy lens:
    // 0.40 px against 0.05 px) keeps the joint refinement. Pending grids that share too few
    // calibrated rays to be posed by them are posed by the anchor's rays and join either way.
    Candidate chosen;
    DirectionSplineProblem problem;
    AnchorFit anchor;
    std::string anchor_error;
    std::vector<int> all_used = used;
    std::vector<PixelObservation> all_observations = observations;
    const bool have_anchor =
        s_.options.anchor_tolerance > 0.0 &&
        FitBestAnchor(observations, cam_from_board, used, &anchor, &anchor_error) &&
        PoseWithAnchor(&anchor, &all_used, &all_observations);
    if (have_anchor) {
      const Eigen::Isometry3d anchor_from_cam =
          AlignFrames(used, anchor.cam_from_board, cam_from_board);
      std::vector<Eigen::Isometry3d> joint_poses = anchor.cam_from_board;
      for (int g : used) joint_poses[g] = anchor_from_cam * cam_from_board[g];
      // The two candidates, and below their held-out errors, are independent: each pair runs on
      // two threads (results identical to running them one after the other).
      Candidate fixed_chosen;
      DirectionSplineProblem fixed_problem;
      BundleAdjustmentSummary fixed_summary;
      std::string fixed_error;
      std::future<bool> fixed_fitted_future = std::async(std::launch::async, [&] {
        return FitInterpolant(all_observations, anchor.cam_from_board, all_used,
                              /*poses_constant=*/true, &anchor.camera, &fixed_chosen,
                              &fixed_problem, &fixed_summary, &fixed_error);
      });
      const bool joint_fitted =
          FitInterpolant(all_observations, joint_poses, all_used, /*poses_constant=*/false,
                         &anchor.camera, &chosen, &problem, &report->spline_adjustment, error);
      const bool fixed_fitted = fixed_fitted_future.get();
      if (!joint_fitted) return false;
      // On few images the joint refinement fits the noise (its training RMS falls below the
      // anchor's though its poses are worse): there the two are compared on held-out images.
      bool fixed_better = fixed_fitted && anchor.rms_px <= (1.0 + s_.options.anchor_tolerance) *
                                                               report->spline_adjustment.final_rms;
      if (fixed_fitted && !fixed_better && all_used.size() <= kHeldOutDecisionMaxGrids) {
        std::future<double> fixed_held_out = std::async(std::launch::async, [&] {
          return HeldOutRms(all_observations, anchor.cam_from_board, all_used, true, anchor.camera,
                            fixed_chosen);
        });
        const double joint_held_out =
            HeldOutRms(all_observations, joint_poses, all_used, false, anchor.camera, chosen);
        fixed_better = fixed_held_out.get() <= joint_held_out;
      }
      if (fixed_better) {
        chosen = fixed_chosen;
        problem = std::move(fixed_problem);
        report->spline_adjustment = fixed_summary;
        report->statistics.pose_anchor = AnchorFamilyName(anchor.camera.family);
        report->statistics.anchor_rms_px = anchor.rms_px;
      }
      used = std::move(all_used);
      observations = std::move(all_observations);
    } else if (!FitInterpolant(observations, cam_from_board, used, /*poses_constant=*/false,
                               nullptr, &chosen, &problem, &report->spline_adjustment, error)) {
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
    camera->directions.Rotate(turn);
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

  // The initial calibration when the grids overlap too little for InitializeCentral: every
  // candidate posed by a parametric camera fitted from nothing (BootstrapAnchorCamera, no overlap
  // needed); a grid whose RMS reprojection error is more than three times the fit's (and above
  // 1 px) is left out as not fitting one camera with the others. The working frame `ref` is the
  // parametric camera's, the centre its origin, the first used grid the gauge. False (with the
  // reason in *error appended) when fewer than three grids are posed.
  bool InitializeParametric(const std::vector<int>& candidates, std::vector<int>* used,
                            std::vector<std::string>* unused_reason, std::string* error) {
    std::vector<PixelObservation> observations;
    for (size_t k = 0; k < candidates.size(); ++k) {
      for (const Match& m : s_.grids[candidates[k]].matches.matches) {
        observations.push_back({m.pixel, static_cast<int>(k), OnBoard(m.x_in_board)});
      }
    }
    AnchorFit fit;
    std::vector<bool> posed;
    std::string fit_error;
    if (!BootstrapAnchorCamera(observations, static_cast<int>(candidates.size()), s_.width,
                               s_.height, &fit, &posed, &fit_error)) {
      *error += "; nor could a parametric camera be fitted without overlap: " + fit_error;
      return false;
    }
    std::vector<double> sum(candidates.size(), 0.0);
    std::vector<int> count(candidates.size(), 0);
    for (const PixelObservation& o : observations) {
      Eigen::Vector2d pixel;
      const double r = fit.camera.Project(fit.cam_from_board[o.grid] * o.x_in_board, &pixel)
                           ? (pixel - o.pixel).squaredNorm()
                           : 1e6;
      sum[o.grid] += r;
      ++count[o.grid];
    }
    const double limit = std::max(1.0, 3.0 * fit.rms_px);
    std::vector<int> chosen;
    for (size_t k = 0; k < candidates.size(); ++k) {
      const double rms = count[k] > 0 ? std::sqrt(sum[k] / count[k]) : 0.0;
      if (posed[k] && rms <= limit) {
        chosen.push_back(static_cast<int>(k));
      } else {
        char text[160];
        std::snprintf(text, sizeof text,
                      "does not fit one camera with the other images (RMS %.2f px against the "
                      "parametric camera's %.2f px)",
                      rms, fit.rms_px);
        (*unused_reason)[k] = posed[k] ? text : "no pose from the parametric camera";
      }
    }
    if (chosen.size() < 3) {
      *error += "; a parametric camera fitted without overlap poses only " +
                std::to_string(chosen.size()) + " of them";
      return false;
    }
    centre_.setZero();
    reference_ = candidates[chosen.front()];
    for (int k : chosen) {
      ref_from_board_[candidates[k]] = fit.cam_from_board[k];
      used->push_back(candidates[k]);
    }
    return true;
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
  // all[i] is the direction of observations[i] (Directions); xi the lifting.
  Candidate SelectStiffness(const std::vector<PixelObservation>& observations,
                            const std::vector<DirectionObservation>& all,
                            const std::vector<int>& used, double xi) const {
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
            sum[k] += ((spline.EvaluateControls(o.pixel) + o.base).normalized() - o.direction)
                          .squaredNorm();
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
  // refinement (poses held constant when poses_constant; otherwise the stiffness validated again
  // on the refined poses, below). *problem holds the result and the
  // refined poses; *summary the refinement's. reference_grid: the rotation gauge of the joint
  // refinement (-1: the reference grid). stiffness: the knot spacing and penalty to use instead
  // of validating them (when its lifting is the one the directions admit). With base_camera
  // (in the frame of cam_from_board), the spline is a correction to it (DirectionBase).
  bool FitInterpolant(const std::vector<PixelObservation>& observations,
                      const std::vector<Eigen::Isometry3d>& cam_from_board,
                      const std::vector<int>& used, bool poses_constant,
                      const AnchorCamera* base_camera, Candidate* chosen,
                      DirectionSplineProblem* problem, BundleAdjustmentSummary* summary,
                      std::string* error, int reference_grid = -1,
                      const Candidate* stiffness = nullptr) const {
    std::vector<DirectionObservation> directions = Directions(observations, cam_from_board);
    // The lifting: the first of lifting_xis the directions admit (not validated).
    const auto lifting = std::find_if(s_.options.lifting_xis.begin(), s_.options.lifting_xis.end(),
                                      [&](double xi) { return LiftingAdmissible(directions, xi); });
    std::shared_ptr<DirectionBase> base;
    if (lifting != s_.options.lifting_xis.end() && base_camera != nullptr) {
      base = std::make_shared<DirectionBase>();
      base->camera = *base_camera;
      base->lifting_xi = *lifting;
      for (DirectionObservation& o : directions) o.base = base->Value(o.pixel);
    }
    if (lifting == s_.options.lifting_xis.end()) {
      *chosen = Candidate{};
    } else if (stiffness == nullptr || stiffness->lifting_xi != *lifting) {
      *chosen = SelectStiffness(observations, directions, used, *lifting);
    } else {
      *chosen = *stiffness;
    }
    if (!std::isfinite(chosen->validation_rms_rad)) {
      *error =
          "no interpolant could be fitted to the calibrated rays (with a field of view beyond "
          "120 degrees, the liftings need one xi >= 1.5)";
      return false;
    }
    *problem = DirectionSplineProblem{};
    problem->directions = PixelSpline::Layout(s_.width, s_.height, chosen->knot_spacing_px);
    problem->directions.base = base;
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
    problem->reference_grid = poses_constant        ? -1
                              : reference_grid >= 0 ? reference_grid
                                                    : reference_;
    problem->observations = observations;
    if (!AdjustDirectionSpline(s_.options.spline_adjustment, problem, summary, error)) return false;
    // The stiffness was validated on the directions of the poses given; a joint refinement moves
    // them (on sparse overlap they come from the ray adjustment, biased where the interpolant was
    // too stiff to follow the lens), so it is validated once more on the refined poses and, when
    // that changes it, the interpolant is fitted and refined again from them. The wavy lens, seed
    // 3 (12 images): 213 px knots on the first poses, 107 px on the refined ones, and a ray error
    // of 0.0077 instead of 0.18 degrees (docs/evaluation.md).
    if (poses_constant || stiffness != nullptr) return true;
    std::vector<DirectionObservation> refined = Directions(observations, problem->cam_from_board);
    if (base != nullptr) {
      for (DirectionObservation& o : refined) o.base = base->Value(o.pixel);
    }
    const Candidate again = SelectStiffness(observations, refined, used, chosen->lifting_xi);
    if (!std::isfinite(again.validation_rms_rad) ||
        (again.knot_spacing_px == chosen->knot_spacing_px &&
         again.curvature_penalty == chosen->curvature_penalty)) {
      return true;
    }
    const std::vector<Eigen::Isometry3d> refined_poses = problem->cam_from_board;
    return FitInterpolant(observations, refined_poses, used, /*poses_constant=*/false, base_camera,
                          chosen, problem, summary, error, reference_grid, &again);
  }

  // The anchor (calib/anchor_camera.h) with the smaller RMS of two fits: from the ray adjustment's
  // poses, and from nothing (BootstrapAnchorCamera), which sparse overlap needs: there the ray
  // adjustment's poses can be far off (ocam_vmrimage, 7 images: 2.98 px from them, 0.32 px from
  // nothing), and the anchor's fit is only local.
  bool FitBestAnchor(const std::vector<PixelObservation>& observations,
                     const std::vector<Eigen::Isometry3d>& cam_from_board,
                     const std::vector<int>& used, AnchorFit* anchor, std::string* error) const {
    // The two fits are independent: the bootstrap runs on a second thread.
    AnchorFit bootstrap;
    std::vector<bool> posed;
    std::string bootstrap_error;
    std::future<bool> bootstrapped = std::async(std::launch::async, [&] {
      return BootstrapAnchorCamera(observations, static_cast<int>(s_.grids.size()), s_.width,
                                   s_.height, &bootstrap, &posed, &bootstrap_error);
    });
    const bool from_poses = FitAnchorCamera(observations, cam_from_board, anchor, error);
    if (!bootstrapped.get() ||
        std::any_of(used.begin(), used.end(), [&](int g) { return !posed[g]; })) {
      return from_poses;
    }
    if (!from_poses || bootstrap.rms_px < anchor->rms_px) *anchor = std::move(bootstrap);
    return true;
  }

  // The held-out reprojection RMS (pixels) of the interpolant with `base` and `stiffness` (the
  // one validated on all images) on `poses` (held constant or refined jointly): k-fold over
  // `used`, each fold's images left out of the fit, their poses then refitted with the
  // interpolant fixed. Infinity when a fit fails.
  double HeldOutRms(const std::vector<PixelObservation>& observations,
                    const std::vector<Eigen::Isometry3d>& poses, const std::vector<int>& used,
                    bool poses_constant, const AnchorCamera& base,
                    const Candidate& stiffness) const {
    const int folds = std::min<int>(s_.options.validation_folds, used.size());
    std::vector<int> fold(s_.grids.size(), -1);
    for (size_t k = 0; k < used.size(); ++k) fold[used[k]] = static_cast<int>(k) % folds;
    double sum = 0.0;
    size_t count = 0;
    for (int f = 0; f < folds; ++f) {
      std::vector<int> train;
      for (int g : used) {
        if (fold[g] != f) train.push_back(g);
      }
      std::vector<PixelObservation> train_observations, test_observations;
      for (const PixelObservation& o : observations) {
        (fold[o.grid] == f ? test_observations : train_observations).push_back(o);
      }
      Candidate chosen;
      DirectionSplineProblem fitted;
      BundleAdjustmentSummary summary;
      std::string error;
      if (train.size() < 3) return std::numeric_limits<double>::infinity();
      // The rotation gauge: the reference grid, or the first training grid when it is held out.
      const int reference = reference_ < 0 || fold[reference_] == f ? train.front() : reference_;
      if (!FitInterpolant(train_observations, poses, train, poses_constant, &base, &chosen, &fitted,
                          &summary, &error, reference, &stiffness)) {
        return std::numeric_limits<double>::infinity();
      }
      DirectionSplineProblem held_out;
      held_out.directions = fitted.directions;
      held_out.cam_from_board = fitted.cam_from_board;
      held_out.grid_constant.assign(s_.grids.size(), false);
      held_out.spline_constant = true;
      held_out.observations = test_observations;
      if (!AdjustDirectionSpline(s_.options.spline_adjustment, &held_out, &summary, &error)) {
        return std::numeric_limits<double>::infinity();
      }
      sum += summary.final_rms * summary.final_rms * test_observations.size();
      count += test_observations.size();
    }
    return count > 0 ? std::sqrt(sum / count) : std::numeric_limits<double>::infinity();
  }

  // The rigid transform a_from_b that best maps the board points of `grids` posed by b_from_board
  // onto their positions by a_from_board (least squares, Umeyama without scale).
  Eigen::Isometry3d AlignFrames(const std::vector<int>& grids,
                                const std::vector<Eigen::Isometry3d>& a_from_board,
                                const std::vector<Eigen::Isometry3d>& b_from_board) const {
    const std::vector<Eigen::Vector2d> points = s_.board.PointsInBoard();
    Eigen::Matrix3Xd in_a(3, grids.size() * points.size()), in_b(3, grids.size() * points.size());
    int column = 0;
    for (int g : grids) {
      for (const Eigen::Vector2d& p : points) {
        in_a.col(column) = a_from_board[g] * OnBoard(p);
        in_b.col(column) = b_from_board[g] * OnBoard(p);
        ++column;
      }
    }
    Eigen::Isometry3d a_from_b = Eigen::Isometry3d::Identity();
    a_from_b.matrix() = Eigen::umeyama(in_b, in_a, false);
    return a_from_b;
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
