#include "calib/calibrator.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>
#include <utility>

#include "calib/anchor_camera.h"
#include "calib/board_interpolation.h"

namespace raycal {

bool CalibratorOptions::IsValid(std::string* error) const {
  if (kind != CameraKind::kCentral) {
    *error = "the " + CameraKindName(kind) +
             " model is not available yet; only the central model can be calibrated";
    return false;
  }
  if (ray_spacing_px < 0 || min_shared_rays < 4 || !(min_inlier_fraction >= 0.0) ||
      global_adjustment_every < 1 || validation_folds < 2 || !(anchor_tolerance >= 0.0)) {
    *error = "the calibrator options are out of range (ray_spacing_px >= 0, min_shared_rays >= 4, "
             "global_adjustment_every >= 1, validation_folds >= 2, anchor_tolerance >= 0)";
    return false;
  }
  if (knot_spacing_fractions.empty() || curvature_penalties.empty() || lifting_xis.empty() ||
      !(min_knot_spacing_px > 0.0) ||
      std::any_of(lifting_xis.begin(), lifting_xis.end(), [](double xi) { return !(xi >= 0.0); })) {
    *error = "the calibrator needs interpolant candidates (liftings xi >= 0) and a positive "
             "min_knot_spacing_px";
    return false;
  }
  return init.IsValid(error) && pose.IsValid(error) && ray_adjustment.IsValid(error) &&
         spline_adjustment.IsValid(error);
}

namespace {

// The lattice of calibrated rays: node (i, j) at the centre of cell (i, j) of spacing x spacing
// pixels, cell (i, j) covering u in [i * spacing - 0.5, (i + 1) * spacing - 0.5).
struct Lattice {
  int spacing = 1;
  int cols = 0;
  int rows = 0;

  int size() const { return cols * rows; }
  Eigen::Vector2d Node(int index) const {
    return {(index % cols + 0.5) * spacing - 0.5, (index / cols + 0.5) * spacing - 0.5};
  }
  int CellOf(const Eigen::Vector2d& pixel) const {
    const int i = static_cast<int>(std::floor((pixel.x() + 0.5) / spacing));
    const int j = static_cast<int>(std::floor((pixel.y() + 0.5) / spacing));
    if (i < 0 || j < 0 || i >= cols || j >= rows) return -1;
    return j * cols + i;
  }
};

Eigen::Vector3d OnBoard(const Eigen::Vector2d& x) { return {x.x(), x.y(), 0.0}; }

}  // namespace

class IncrementalCalibrator::Impl {
 public:
  Impl(const Board& board, int width, int height, const CalibratorOptions& options)
      : board_(board), width_(width), height_(height), options_(options) {
    lattice_.spacing = options.ray_spacing_px > 0
                           ? options.ray_spacing_px
                           : std::max(2, static_cast<int>(std::lround(std::min(width, height) / 64.0)));
    lattice_.cols = (width + lattice_.spacing - 1) / lattice_.spacing;
    lattice_.rows = (height + lattice_.spacing - 1) / lattice_.spacing;
    Reset();
    Publish();
  }

  int AddImage(const ImageMatches& image) {
    std::lock_guard<std::mutex> lock(work_mutex_);
    Grid grid;
    grid.matches = image;
    BoardInterpolationOptions interpolation;
    // The cells' own homographies: the global rational fit follows the detection noise.
    interpolation.collinearity = BoardInterpolationOptions::Collinearity::kNone;
    grid.interpolator = std::make_unique<BoardInterpolator>(board_, image, interpolation);
    if (grid.interpolator->NumCells() > 0) {
      const Eigen::Vector2d lo = grid.interpolator->BoundsMin();
      const Eigen::Vector2d hi = grid.interpolator->BoundsMax();
      for (int node = 0; node < lattice_.size(); ++node) {
        const Eigen::Vector2d pixel = lattice_.Node(node);
        if ((pixel.array() < lo.array()).any() || (pixel.array() > hi.array()).any()) continue;
        Eigen::Vector2d x;
        if (grid.interpolator->Interpolate(pixel, &x)) grid.coverage.emplace_back(node, x);
      }
    }
    grids_.push_back(std::move(grid));
    if (grids_.back().coverage.empty()) {
      grids_.back().state = ImageState::kRejected;
      grids_.back().reason = "no complete grid cell detected";
    }
    if (!options_.defer_to_finish) Advance();
    Publish();
    return static_cast<int>(grids_.size()) - 1;
  }

  void RemoveLastImage() {
    std::lock_guard<std::mutex> lock(work_mutex_);
    if (grids_.empty()) return;
    grids_.pop_back();
    Reset();
    if (!options_.defer_to_finish) Advance();
    Publish();
  }

  CalibrationProgress Progress() const {
    std::lock_guard<std::mutex> lock(snapshot_mutex_);
    return snapshot_;
  }

  std::vector<uint8_t> CalibratedMask(int cell_px) const {
    std::lock_guard<std::mutex> lock(snapshot_mutex_);
    if (cell_px <= 0) return {};
    const int cols = (width_ + cell_px - 1) / cell_px;
    const int rows = (height_ + cell_px - 1) / cell_px;
    std::vector<uint8_t> mask(static_cast<size_t>(cols) * rows, 0);
    if (snapshot_nodes_.empty()) return mask;
    for (int j = 0; j < rows; ++j) {
      for (int i = 0; i < cols; ++i) {
        const Eigen::Vector2d centre((i + 0.5) * cell_px - 0.5, (j + 0.5) * cell_px - 0.5);
        const int node = lattice_.CellOf(centre);
        mask[static_cast<size_t>(j) * cols + i] = node >= 0 ? snapshot_nodes_[node] : 0;
      }
    }
    return mask;
  }

  bool Finish(GenericCamera* camera, CalibrationReport* report, std::string* error) {
    std::lock_guard<std::mutex> lock(work_mutex_);
    if (!options_.IsValid(error)) return false;
    if (width_ <= 0 || height_ <= 0) {
      *error = "the image size is not positive";
      return false;
    }
    Advance();
    Publish();
    if (!initialized_) {
      *error = "cannot calibrate: " + message_;
      return false;
    }
    *report = CalibrationReport{};
    if (!AdjustAll(options_.ray_adjustment, &report->final_ray_adjustment, error)) return false;
    if (!BuildModel(camera, report, error)) return false;
    FillStatistics(*camera, report);
    Publish();
    return true;
  }

 private:
  struct Grid {
    ImageMatches matches;
    std::unique_ptr<BoardInterpolator> interpolator;
    // Lattice nodes inside the detected grid and the board coordinates seen there.
    std::vector<std::pair<int, Eigen::Vector2d>> coverage;
    ImageState state = ImageState::kPending;
    std::string reason;
    Eigen::Isometry3d ref_from_board = Eigen::Isometry3d::Identity();
  };

  void Reset() {
    initialized_ = false;
    reference_ = -1;
    centre_.setZero();
    ray_direction_.assign(lattice_.size(), Eigen::Vector3d::UnitZ());
    ray_calibrated_.assign(lattice_.size(), 0);
    added_since_global_ = 0;
    message_.clear();
    rms_m_ = rms_rad_ = rms_px_ = 0.0;
    for (Grid& grid : grids_) {
      if (grid.coverage.empty()) continue;  // stays rejected
      grid.state = ImageState::kPending;
      grid.reason.clear();
    }
  }

  // Runs every step the current images allow.
  void Advance() {
    if (!options_.IsValid(&message_)) return;
    if (!initialized_ && !Initialize()) return;
    while (AddNextGrid()) {
    }
  }

  bool Initialize() {
    std::vector<ImageMatches> inputs;
    std::vector<int> index_of;
    for (size_t g = 0; g < grids_.size(); ++g) {
      if (grids_[g].state == ImageState::kRejected) continue;
      inputs.push_back(grids_[g].matches);
      index_of.push_back(static_cast<int>(g));
    }
    if (inputs.size() < 3) {
      message_ = "waiting for three images of the board that overlap (have " +
                 std::to_string(inputs.size()) + ")";
      return false;
    }
    CentralInit init;
    std::string error;
    if (!InitializeCentral(board_, inputs, options_.init, &init, &error)) {
      message_ = error;
      return false;
    }
    reference_ = index_of[init.reference];
    centre_ = init.centre_in_ref;
    std::vector<int> used;
    for (size_t k = 0; k < inputs.size(); ++k) {
      Grid& grid = grids_[index_of[k]];
      if (init.ref_from_board[k].has_value()) {
        grid.state = ImageState::kUsed;
        grid.ref_from_board = *init.ref_from_board[k];
        used.push_back(index_of[k]);
      } else {
        grid.reason = init.unused_reason[k];
      }
    }
    // Rays through the centre and the mean direction of the grid points each node sees.
    std::vector<Eigen::Vector3d> sum(lattice_.size(), Eigen::Vector3d::Zero());
    for (int g : used) {
      for (const auto& [node, x] : grids_[g].coverage) {
        sum[node] += (grids_[g].ref_from_board * OnBoard(x) - centre_).normalized();
        ray_calibrated_[node] = 1;
      }
    }
    for (int node = 0; node < lattice_.size(); ++node) {
      if (ray_calibrated_[node]) ray_direction_[node] = sum[node].normalized();
    }
    initialized_ = true;
    message_.clear();
    BundleAdjustmentSummary summary;
    if (!AdjustAll(options_.ray_adjustment, &summary, &error)) {
      message_ = error;
      initialized_ = false;
      return false;
    }
    return true;
  }

  // Poses the pending grid that shares the most calibrated rays. False when none can be posed.
  bool AddNextGrid() {
    int best = -1;
    int best_shared = 0;
    std::vector<int> shared_count(grids_.size(), 0);
    for (size_t g = 0; g < grids_.size(); ++g) {
      if (grids_[g].state != ImageState::kPending) continue;
      for (const auto& entry : grids_[g].coverage) shared_count[g] += ray_calibrated_[entry.first];
      if (shared_count[g] > best_shared) {
        best_shared = shared_count[g];
        best = static_cast<int>(g);
      }
    }
    if (best < 0 || best_shared < options_.min_shared_rays) {
      for (size_t g = 0; g < grids_.size(); ++g) {
        if (grids_[g].state != ImageState::kPending) continue;
        grids_[g].reason = "too little overlap with the calibrated region (" +
                           std::to_string(shared_count[g]) + " calibrated rays, need " +
                           std::to_string(options_.min_shared_rays) + ")";
      }
      return false;
    }
    Grid& grid = grids_[best];
    std::vector<Ray> rays;
    std::vector<Eigen::Vector3d> x_in_board;
    for (const auto& [node, x] : grid.coverage) {
      if (!ray_calibrated_[node]) continue;
      Ray ray;
      ray.origin = centre_;
      ray.direction = ray_direction_[node];
      rays.push_back(ray);
      x_in_board.push_back(OnBoard(x));
    }
    std::vector<int> inliers;
    std::string error;
    RayPoseOptions pose_options = options_.pose;
    pose_options.inlier_angle_rad = std::max(pose_options.inlier_angle_rad, 4.0 * rms_rad_);
    if (!EstimatePoseFromRays(rays, x_in_board, pose_options, &grid.ref_from_board, &inliers,
                              &error)) {
      grid.state = ImageState::kRejected;
      grid.reason = "no pose from the calibrated rays: " + error;
      return true;
    }
    if (inliers.size() < options_.min_inlier_fraction * rays.size()) {
      grid.state = ImageState::kRejected;
      grid.reason = "inconsistent with the calibration (" + std::to_string(inliers.size()) + " of " +
                    std::to_string(rays.size()) + " shared rays agree with one pose)";
      return true;
    }
    grid.state = ImageState::kUsed;
    grid.reason.clear();
    std::vector<int> new_nodes;
    for (const auto& [node, x] : grid.coverage) {
      if (ray_calibrated_[node]) continue;
      ray_direction_[node] = (grid.ref_from_board * OnBoard(x) - centre_).normalized();
      ray_calibrated_[node] = 1;
      new_nodes.push_back(node);
    }
    BundleAdjustmentSummary summary;
    const bool global = ++added_since_global_ >= options_.global_adjustment_every;
    const bool adjusted = global ? AdjustAll(options_.ray_adjustment, &summary, &error)
                                 : AdjustLocal(best, new_nodes, &summary, &error);
    if (global) added_since_global_ = 0;
    if (!adjusted) message_ = error;
    return true;
  }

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
    // it along the axis under noise (the final refinement in pixels refines it, calib/bundle_adjustment.h).
    p.centre_constant = true;
    p.residual = CentralResidual::kAngle;
    for (const Grid& grid : grids_) p.ref_from_board.push_back(grid.ref_from_board);
    p.grid_constant.assign(grids_.size(), false);
    if (reference_ >= 0) p.grid_constant[reference_] = true;
    std::vector<int> ray_of_node(lattice_.size(), -1);
    for (int g : grids) {
      for (const auto& [node, x] : grids_[g].coverage) {
        if (!ray_calibrated_[node]) continue;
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
    for (size_t g = 0; g < grids_.size(); ++g) {
      grids_[g].ref_from_board = solved.problem.ref_from_board[g];
    }
    for (size_t r = 0; r < solved.node_of_ray.size(); ++r) {
      ray_direction_[solved.node_of_ray[r]] = solved.problem.directions_in_ref[r];
    }
    UpdateResidual(solved.problem);
  }

  std::vector<int> UsedGrids() const {
    std::vector<int> used;
    for (size_t g = 0; g < grids_.size(); ++g) {
      if (grids_[g].state == ImageState::kUsed) used.push_back(static_cast<int>(g));
    }
    return used;
  }

  bool AdjustAll(const BundleAdjustmentOptions& options, BundleAdjustmentSummary* summary,
                 std::string* error) {
    RayProblem ray_problem = MakeRayProblem(UsedGrids());
    if (!AdjustCentralRays(options, &ray_problem.problem, summary, error)) return false;
    TakeRayProblem(ray_problem);
    return true;
  }

  // The paper's refinement of an added grid: its pose and its new rays, the rest held fixed.
  bool AdjustLocal(int grid, const std::vector<int>& new_nodes, BundleAdjustmentSummary* summary,
                   std::string* error) {
    RayProblem ray_problem = MakeRayProblem({grid});
    CentralRayProblem& p = ray_problem.problem;
    p.centre_constant = true;
    p.ray_constant.assign(p.directions_in_ref.size(), true);
    for (size_t r = 0; r < ray_problem.node_of_ray.size(); ++r) {
      if (std::binary_search(new_nodes.begin(), new_nodes.end(), ray_problem.node_of_ray[r])) {
        p.ray_constant[r] = false;
      }
    }
    if (!AdjustCentralRays(options_.ray_adjustment, &p, summary, error)) return false;
    TakeRayProblem(ray_problem);
    return true;
  }

  // Residual RMS in metres and, approximately, in pixels (angle over the lattice's angle per pixel).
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
    for (int node = 0; node + 1 < lattice_.size(); ++node) {
      if (!ray_calibrated_[node] || !ray_calibrated_[node + 1] || (node + 1) % lattice_.cols == 0) {
        continue;
      }
      sum += std::acos(std::clamp(ray_direction_[node].dot(ray_direction_[node + 1]), -1.0, 1.0));
      ++n;
    }
    return n > 0 ? sum / n / lattice_.spacing : 0.0;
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
    const int folds = std::min<int>(options_.validation_folds, used.size());
    std::vector<int> fold(grids_.size(), -1);
    for (size_t k = 0; k < used.size(); ++k) fold[used[k]] = static_cast<int>(k) % folds;
    const double extent = std::max(width_, height_);
    // The observations of each fold, made once.
    std::vector<std::vector<DirectionObservation>> in_fold(folds);
    for (size_t i = 0; i < observations.size(); ++i) {
      if (fold[observations[i].grid] >= 0) in_fold[fold[observations[i].grid]].push_back(all[i]);
    }
    Candidate best;
    const auto lifting = std::find_if(options_.lifting_xis.begin(), options_.lifting_xis.end(),
                                      [&](double xi) { return LiftingAdmissible(all, xi); });
    if (lifting == options_.lifting_xis.end()) return best;
    const double xi = *lifting;
    for (double fraction : options_.knot_spacing_fractions) {
      const double spacing = fraction * extent;
      const PixelSpline layout = PixelSpline::Layout(width_, height_, spacing);
      const bool coarsest = fraction == options_.knot_spacing_fractions.front();
      if (!coarsest && (spacing < options_.min_knot_spacing_px ||
                        2 * layout.control.size() > observations.size())) {
        continue;
      }
      // One training system per fold, the sum of the other folds' parts, solved for every penalty.
      const size_t num_penalties = options_.curvature_penalties.size();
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
          if (!system.Solve(options_.curvature_penalties[k], &spline, &error)) {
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
        const double rms = count[k] > 0 ? std::sqrt(sum[k] / count[k])
                                        : std::numeric_limits<double>::infinity();
        if (rms < best.validation_rms_rad) {
          best = {spacing, options_.curvature_penalties[k], xi, rms};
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
      *error = "no interpolant could be fitted to the calibrated rays (with a field of view beyond "
               "120 degrees, the liftings need one xi >= 1.5)";
      return false;
    }
    *problem = DirectionSplineProblem{};
    problem->directions = PixelSpline::Layout(width_, height_, chosen->knot_spacing_px);
    problem->curvature_penalty = chosen->curvature_penalty;
    problem->lifting_xi = chosen->lifting_xi;
    problem->cam_from_board = cam_from_board;
    if (!FitDirectionSpline(directions, chosen->curvature_penalty, chosen->lifting_xi,
                            &problem->directions, error)) {
      return false;
    }
    *summary = BundleAdjustmentSummary{};
    if (!options_.refine_interpolant) return true;
    problem->grid_constant.assign(grids_.size(), poses_constant);
    problem->reference_grid = poses_constant ? -1 : reference_;
    problem->observations = observations;
    return AdjustDirectionSpline(options_.spline_adjustment, problem, summary, error);
  }

  // Poses the pending grids with the anchor's rays (RANSAC as for calibrated rays, at most 20 mrad
  // off: the anchor extrapolates beyond the boards it was fitted to), then refines the anchor with
  // them, and repeats while grids join; appends the grids posed with at least 90% of their points
  // as inliers to *used and their points to *observations. False when a refinement fails.
  bool PoseWithAnchor(AnchorFit* anchor, std::vector<int>* used,
                      std::vector<PixelObservation>* observations) const {
    std::vector<bool> done(grids_.size(), false);
    for (int g : *used) done[g] = true;
    RayPoseOptions pose_options = options_.pose;
    pose_options.inlier_angle_rad = std::max(pose_options.inlier_angle_rad, 0.02);
    for (bool joined = true; joined;) {
      joined = false;
      for (size_t g = 0; g < grids_.size(); ++g) {
        if (done[g] || grids_[g].state != ImageState::kPending) continue;
        std::vector<Ray> rays;
        std::vector<Eigen::Vector3d> x_in_board;
        for (const Match& m : grids_[g].matches.matches) {
          Ray ray;
          if (!anchor->camera.Unproject(m.pixel, &ray.direction)) break;
          rays.push_back(ray);
          x_in_board.push_back(OnBoard(m.x_in_board));
        }
        std::vector<int> inliers;
        std::string error;
        Eigen::Isometry3d cam_from_board;
        if (rays.size() < grids_[g].matches.matches.size() ||
            !EstimatePoseFromRays(rays, x_in_board, pose_options, &cam_from_board, &inliers,
                                  &error) ||
            inliers.size() < 0.9 * rays.size()) {
          continue;
        }
        done[g] = true;
        joined = true;
        anchor->cam_from_board[g] = cam_from_board;
        used->push_back(static_cast<int>(g));
        for (const Match& m : grids_[g].matches.matches) {
          observations->push_back({m.pixel, static_cast<int>(g), OnBoard(m.x_in_board)});
        }
      }
      if (joined && !RefineAnchorFit(*observations, anchor)) return false;
    }
    return true;
  }

  bool BuildModel(GenericCamera* camera, CalibrationReport* report, std::string* error) {
    std::vector<int> used = UsedGrids();
    // Camera frame: origin at the optical centre, z along the mean calibrated ray.
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (int node = 0; node < lattice_.size(); ++node) {
      if (ray_calibrated_[node]) mean += ray_direction_[node];
    }
    const Eigen::Vector3d z = mean.norm() > 1e-9 ? mean.normalized() : Eigen::Vector3d::UnitZ();
    Eigen::Isometry3d cam_from_ref = Eigen::Isometry3d::Identity();
    cam_from_ref.linear() = Eigen::Quaterniond::FromTwoVectors(z, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    cam_from_ref.translation() = -(cam_from_ref.linear() * centre_);
    std::vector<Eigen::Isometry3d> cam_from_board(grids_.size(), Eigen::Isometry3d::Identity());
    for (int g : used) cam_from_board[g] = cam_from_ref * grids_[g].ref_from_board;

    std::vector<PixelObservation> observations;
    for (int g : used) {
      for (const Match& m : grids_[g].matches.matches) {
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
        options_.anchor_tolerance > 0.0 &&
        FitAnchorCamera(observations, cam_from_board, &anchor, &anchor_error) &&
        PoseWithAnchor(&anchor, &anchored_used, &anchored_observations) &&
        FitInterpolant(anchored_observations, anchor.cam_from_board, anchored_used,
                       /*poses_constant=*/true, &chosen, &problem, &report->spline_adjustment,
                       error) &&
        anchor.rms_px <= (1.0 + options_.anchor_tolerance) * report->spline_adjustment.final_rms;
    anchor_posed_.assign(grids_.size(), false);
    if (anchored) {
      report->statistics.pose_anchor = AnchorFamilyName(anchor.camera.family);
      report->statistics.anchor_rms_px = anchor.rms_px;
      for (size_t k = used.size(); k < anchored_used.size(); ++k) {
        anchor_posed_[anchored_used[k]] = true;
      }
      used = std::move(anchored_used);
      observations = std::move(anchored_observations);
    } else if (!FitInterpolant(observations, cam_from_board, used, /*poses_constant=*/false,
                               &chosen, &problem, &report->spline_adjustment, error)) {
      return false;
    }
    cam_from_board = problem.cam_from_board;

    *camera = GenericCamera{};
    camera->width = width_;
    camera->height = height_;
    camera->kind = CameraKind::kCentral;
    camera->directions = std::move(problem.directions);
    camera->curvature_penalty = chosen.curvature_penalty;
    // Samples: the paper's rays, through the centre and the mean direction of the grid points a node
    // sees.
    std::vector<Eigen::Vector3d> sum(lattice_.size(), Eigen::Vector3d::Zero());
    std::vector<int> count(lattice_.size(), 0);
    for (int g : used) {
      for (const auto& [node, x] : grids_[g].coverage) {
        sum[node] += (cam_from_board[g] * OnBoard(x)).normalized();
        ++count[node];
      }
    }
    // Re-centre z on the refined rays' mean (the refinement turns the frame slightly).
    Eigen::Vector3d refined_mean = Eigen::Vector3d::Zero();
    for (int node = 0; node < lattice_.size(); ++node) {
      if (count[node] > 0) refined_mean += sum[node].normalized();
    }
    const Eigen::Matrix3d turn =
        refined_mean.norm() > 1e-9
            ? Eigen::Quaterniond::FromTwoVectors(refined_mean.normalized(), Eigen::Vector3d::UnitZ())
                  .toRotationMatrix()
            : Eigen::Matrix3d::Identity();
    for (Eigen::Vector3d& c : camera->directions.control) c = turn * c;
    for (Eigen::Isometry3d& pose : cam_from_board) pose.prerotate(turn);
    for (int node = 0; node < lattice_.size(); ++node) {
      if (count[node] == 0) continue;
      RaySample sample;
      sample.pixel = lattice_.Node(node);
      sample.ray.direction = (turn * sum[node]).normalized();
      sample.num_points = count[node];
      camera->samples.push_back(sample);
    }
    // Mask: cells with a calibrated node, or with a corner inside a used grid, or holding one of
    // its detected points, so the whole union of the grids' images is calibrated.
    ValidityMask& mask = camera->mask;
    mask.cell_px = lattice_.spacing;
    mask.cols = lattice_.cols;
    mask.rows = lattice_.rows;
    mask.cells.assign(lattice_.size(), 0);
    for (int node = 0; node < lattice_.size(); ++node) mask.cells[node] = count[node] > 0;
    for (int g : used) {
      const Grid& grid = grids_[g];
      for (const Match& m : grid.matches.matches) {
        const int cell = lattice_.CellOf(m.pixel);
        if (cell >= 0) mask.cells[cell] = 1;
      }
      const Eigen::Vector2d lo = grid.interpolator->BoundsMin();
      const Eigen::Vector2d hi = grid.interpolator->BoundsMax();
      for (int node = 0; node < lattice_.size(); ++node) {
        if (mask.cells[node]) continue;
        const Eigen::Vector2d centre = lattice_.Node(node);
        const double half = 0.5 * lattice_.spacing;
        if (centre.x() + half < lo.x() || centre.x() - half > hi.x() ||
            centre.y() + half < lo.y() || centre.y() - half > hi.y()) {
          continue;
        }
        for (const Eigen::Vector2d& corner : {Eigen::Vector2d(-half, -half), Eigen::Vector2d(half, -half),
                                             Eigen::Vector2d(-half, half), Eigen::Vector2d(half, half)}) {
          Eigen::Vector2d x;
          if (grid.interpolator->Interpolate(centre + corner, &x)) {
            mask.cells[node] = 1;
            break;
          }
        }
      }
    }
    report->cam_from_board = cam_from_board;
    report->statistics.knot_spacing_px = chosen.knot_spacing_px;
    report->statistics.curvature_penalty = chosen.curvature_penalty;
    report->statistics.lifting_xi = chosen.lifting_xi;
    report->statistics.validation_rms_rad = chosen.validation_rms_rad;
    return camera->IsValid(error);
  }

  void FillStatistics(const GenericCamera& camera, CalibrationReport* report) const {
    CalibrationStatistics& stats = report->statistics;
    std::vector<Eigen::Vector3d> board_corners;
    const std::vector<Eigen::Vector2d> points = board_.PointsInBoard();
    Eigen::Vector2d lo = points.front(), hi = points.front();
    for (const Eigen::Vector2d& p : points) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    for (size_t g = 0; g < grids_.size(); ++g) {
      const Grid& grid = grids_[g];
      report->state.push_back(anchor_posed_[g] ? ImageState::kUsed : grid.state);
      if (grid.state != ImageState::kUsed && !anchor_posed_[g]) {
        ImageStatistics image;
        image.name = grid.matches.name;
        image.num_points = static_cast<int>(grid.matches.matches.size());
        image.reason = grid.reason;
        stats.images.push_back(image);
        continue;
      }
      ImageStatistics image = EvaluateImage(camera, grid.matches, report->cam_from_board[g]);
      image.role = "used";
      stats.images.push_back(image);
      for (const Eigen::Vector2d& c : {lo, hi, Eigen::Vector2d(lo.x(), hi.y()), Eigen::Vector2d(hi.x(), lo.y())}) {
        board_corners.push_back(report->cam_from_board[g] * OnBoard(c));
      }
    }
    for (size_t a = 0; a < board_corners.size(); ++a) {
      for (size_t b = a + 1; b < board_corners.size(); ++b) {
        stats.scene_size_m = std::max(stats.scene_size_m, (board_corners[a] - board_corners[b]).norm());
      }
    }
    SummariseImages(&stats);
    stats.num_rays = static_cast<int>(camera.samples.size());
    stats.num_outliers = static_cast<int>(report->final_ray_adjustment.outliers.size());
    stats.calibrated_fraction = camera.mask.CalibratedFraction();
  }

  void Publish() {
    CalibrationProgress progress;
    progress.images_added = static_cast<int>(grids_.size());
    for (const Grid& grid : grids_) {
      progress.state.push_back(grid.state);
      progress.reason.push_back(grid.reason);
      progress.images_used += grid.state == ImageState::kUsed;
      progress.images_rejected += grid.state == ImageState::kRejected;
    }
    progress.initialized = initialized_;
    progress.message = message_;
    progress.num_rays = static_cast<int>(std::count(ray_calibrated_.begin(), ray_calibrated_.end(), 1));
    progress.calibrated_fraction =
        lattice_.size() > 0 ? static_cast<double>(progress.num_rays) / lattice_.size() : 0.0;
    progress.rms_mm = 1e3 * rms_m_;
    progress.rms_px = rms_px_;
    std::lock_guard<std::mutex> lock(snapshot_mutex_);
    snapshot_ = std::move(progress);
    snapshot_nodes_ = ray_calibrated_;
  }

  const Board board_;
  const int width_;
  const int height_;
  const CalibratorOptions options_;
  Lattice lattice_;
  std::vector<Grid> grids_;
  bool initialized_ = false;
  int reference_ = -1;
  Eigen::Vector3d centre_ = Eigen::Vector3d::Zero();  // optical centre, ref frame
  std::vector<Eigen::Vector3d> ray_direction_;        // per lattice node, ref frame
  std::vector<uint8_t> ray_calibrated_;               // per lattice node
  int added_since_global_ = 0;
  std::string message_;
  double rms_m_ = 0.0;
  double rms_rad_ = 0.0;
  double rms_px_ = 0.0;
  // Per grid: pending, but posed by the anchor and used by the last model built (BuildModel).
  std::vector<bool> anchor_posed_;

  std::mutex work_mutex_;
  mutable std::mutex snapshot_mutex_;
  CalibrationProgress snapshot_;
  std::vector<uint8_t> snapshot_nodes_;
};

IncrementalCalibrator::IncrementalCalibrator(const Board& board, int width, int height,
                                             const CalibratorOptions& options)
    : impl_(std::make_unique<Impl>(board, width, height, options)) {}
IncrementalCalibrator::~IncrementalCalibrator() = default;
int IncrementalCalibrator::AddImage(const ImageMatches& image) { return impl_->AddImage(image); }
void IncrementalCalibrator::RemoveLastImage() { impl_->RemoveLastImage(); }
CalibrationProgress IncrementalCalibrator::Progress() const { return impl_->Progress(); }
std::vector<uint8_t> IncrementalCalibrator::CalibratedMask(int cell_px) const {
  return impl_->CalibratedMask(cell_px);
}
bool IncrementalCalibrator::Finish(GenericCamera* camera, CalibrationReport* report,
                                   std::string* error) {
  return impl_->Finish(camera, report, error);
}

}  // namespace raycal
