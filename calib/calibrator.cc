#include "calib/calibrator.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <mutex>
#include <utility>

#include "calib/axial_kind.h"
#include "calib/board_interpolation.h"
#include "calib/bundle_adjustment.h"
#include "calib/camera_kind_solver.h"
#include "calib/central_init.h"
#include "calib/central_kind.h"
#include "calib/noncentral_kind.h"
#include "calib/ray_pose.h"
#include "calib/statistics.h"
#include "calib/uncertainty.h"

namespace raycal {

bool CalibratorOptions::IsValid(std::string* error) const {
  if (ray_spacing_px < 0 || min_shared_rays < 4 || !(min_inlier_fraction >= 0.0) ||
      global_adjustment_every < 1 || max_initial_grids < 3 || validation_folds < 2 ||
      !(anchor_tolerance >= 0.0)) {
    *error =
        "the calibrator options are out of range (ray_spacing_px >= 0, min_shared_rays >= 4, "
        "global_adjustment_every >= 1, max_initial_grids >= 3, validation_folds >= 2, "
        "anchor_tolerance >= 0)";
    return false;
  }
  if (knot_spacing_fractions.empty() || curvature_penalties.empty() || lifting_xis.empty() ||
      !(min_knot_spacing_px > 0.0) ||
      std::any_of(lifting_xis.begin(), lifting_xis.end(), [](double xi) { return !(xi >= 0.0); })) {
    *error =
        "the calibrator needs interpolant candidates (liftings xi >= 0) and a positive "
        "min_knot_spacing_px";
    return false;
  }
  return init.IsValid(error) && pose.IsValid(error) && ray_adjustment.IsValid(error) &&
         spline_adjustment.IsValid(error);
}

std::vector<int> CalibrationState::UsedGrids() const {
  std::vector<int> used;
  for (size_t g = 0; g < grids.size(); ++g) {
    if (grids[g].state == ImageState::kUsed) used.push_back(static_cast<int>(g));
  }
  return used;
}

bool PoseFromCalibratedRays(const std::vector<Ray>& rays,
                            const std::vector<Eigen::Vector3d>& x_in_board,
                            const CalibratorOptions& options, double rms_rad,
                            Eigen::Isometry3d* ref_from_board, double* inlier_rms_rad,
                            std::string* reason) {
  std::vector<int> inliers;
  std::string error;
  RayPoseOptions pose_options = options.pose;
  pose_options.inlier_angle_rad = std::max(pose_options.inlier_angle_rad, 4.0 * rms_rad);
  if (!EstimatePoseFromRays(rays, x_in_board, pose_options, ref_from_board, &inliers, &error)) {
    *reason = "no pose from the calibrated rays: " + error;
    return false;
  }
  if (inliers.size() < options.min_inlier_fraction * rays.size()) {
    *reason = "inconsistent with the calibration (" + std::to_string(inliers.size()) + " of " +
              std::to_string(rays.size()) + " shared rays agree with one pose)";
    return false;
  }
  double sum_rad2 = 0.0;
  for (int i : inliers) {
    const Eigen::Vector3d x = *ref_from_board * x_in_board[i];
    const double depth = std::max((x - rays[i].origin).norm(), 1e-9);
    const double angle = rays[i].DistanceTo(x) / depth;
    sum_rad2 += angle * angle;
  }
  *inlier_rms_rad = inliers.empty() ? 0.0 : std::sqrt(sum_rad2 / inliers.size());
  return true;
}

double UsedGridsReprojectionRms(const CalibrationState& state, GenericCamera camera,
                                const std::vector<int>& used, const CalibrationReport& report) {
  ValidityMask& mask = camera.mask;
  mask.cell_px = state.lattice.spacing;
  mask.cols = state.lattice.cols;
  mask.rows = state.lattice.rows;
  mask.cells.assign(state.lattice.size(), 0);
  for (const RaySample& sample : camera.samples) {
    const int cell = state.lattice.CellOf(sample.pixel);
    if (cell >= 0) mask.cells[cell] = 1;
  }
  double sum = 0.0;
  int n = 0;
  for (int g : used) {
    const ImageStatistics image =
        EvaluateImage(camera, state.grids[g].matches, report.cam_from_board[g]);
    const int projected = image.num_points - image.num_not_projected;
    if (projected == 0) continue;
    sum += projected * image.rms_reprojection_px * image.rms_reprojection_px;
    n += projected;
  }
  return n > 0 ? std::sqrt(sum / n) : std::numeric_limits<double>::infinity();
}

std::unique_ptr<CameraKindSolver> MakeCameraKindSolver(const CalibrationState& state) {
  switch (state.options.kind) {
    case CameraKind::kCentral:
      return MakeCentralKindSolver(state);
    case CameraKind::kNonCentral:
      return MakeNonCentralKindSolver(state);
    case CameraKind::kAxial:
      return MakeAxialKindSolver(state);
  }
  return nullptr;
}

// The scheduler: images, lattice coverage, the order in which grids join, locking, snapshots and
// undo. The geometry is the camera kind's (calib/camera_kind_solver.h).
class IncrementalCalibrator::Impl {
 public:
  Impl(const Board& board, int width, int height, const CalibratorOptions& options) {
    state_.board = board;
    state_.width = width;
    state_.height = height;
    state_.options = options;
    Lattice& lattice = state_.lattice;
    lattice.spacing =
        options.ray_spacing_px > 0
            ? options.ray_spacing_px
            : std::max(2, static_cast<int>(std::lround(std::min(width, height) / 64.0)));
    lattice.cols = (width + lattice.spacing - 1) / lattice.spacing;
    lattice.rows = (height + lattice.spacing - 1) / lattice.spacing;
    kind_ = MakeCameraKindSolver(state_);
    Reset();
    Publish();
  }

  int AddImage(const ImageMatches& image) {
    std::lock_guard<std::mutex> lock(work_mutex_);
    const Lattice& lattice = state_.lattice;
    CalibrationGrid grid;
    grid.matches = image;
    // The cells' own homographies (calib/board_interpolation.h).
    grid.interpolator = std::make_unique<BoardInterpolator>(state_.board, image);
    if (grid.interpolator->NumCells() > 0) {
      const Eigen::Vector2d lo = grid.interpolator->BoundsMin();
      const Eigen::Vector2d hi = grid.interpolator->BoundsMax();
      for (int node = 0; node < lattice.size(); ++node) {
        const Eigen::Vector2d pixel = lattice.Node(node);
        if ((pixel.array() < lo.array()).any() || (pixel.array() > hi.array()).any()) continue;
        Eigen::Vector2d x;
        if (grid.interpolator->Interpolate(pixel, &x)) grid.coverage.emplace_back(node, x);
      }
    }
    if (grid.coverage.empty()) {
      grid.state = ImageState::kRejected;
      grid.reason = "no complete grid cell detected";
    }
    state_.grids.push_back(std::move(grid));
    if (!state_.options.defer_to_finish) Advance();
    Publish();
    return static_cast<int>(state_.grids.size()) - 1;
  }

  void RemoveLastImage() {
    std::lock_guard<std::mutex> lock(work_mutex_);
    if (state_.grids.empty()) return;
    state_.grids.pop_back();
    Reset();
    if (!state_.options.defer_to_finish) Advance();
    Publish();
  }

  CalibrationProgress Progress() const {
    std::lock_guard<std::mutex> lock(snapshot_mutex_);
    return snapshot_;
  }

  std::vector<uint8_t> CalibratedMask(int cell_px) const {
    std::lock_guard<std::mutex> lock(snapshot_mutex_);
    if (cell_px <= 0) return {};
    const int cols = (state_.width + cell_px - 1) / cell_px;
    const int rows = (state_.height + cell_px - 1) / cell_px;
    std::vector<uint8_t> mask(static_cast<size_t>(cols) * rows, 0);
    if (snapshot_nodes_.empty()) return mask;
    for (int j = 0; j < rows; ++j) {
      for (int i = 0; i < cols; ++i) {
        const Eigen::Vector2d centre((i + 0.5) * cell_px - 0.5, (j + 0.5) * cell_px - 0.5);
        const int node = state_.lattice.CellOf(centre);
        mask[static_cast<size_t>(j) * cols + i] = node >= 0 ? snapshot_nodes_[node] : 0;
      }
    }
    return mask;
  }

  bool Finish(GenericCamera* camera, CalibrationReport* report, std::string* error) {
    std::lock_guard<std::mutex> lock(work_mutex_);
    if (!state_.options.IsValid(error)) return false;
    if (state_.width <= 0 || state_.height <= 0) {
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
    Say("global bundle adjustment of " + std::to_string(state_.UsedGrids().size()) + " images");
    if (!kind_->AdjustAll(&report->final_ray_adjustment, error)) return false;
    std::vector<int> used;
    Say("fitting the interpolant (stiffness by " + std::to_string(state_.options.validation_folds) +
        "-fold validation) and the poses");
    if (!kind_->BuildModel(&used, camera, report, error)) return false;
    model_used_.assign(state_.grids.size(), false);
    for (int g : used) model_used_[g] = true;
    SetMask(used, camera);
    Say("the rays' uncertainty");
    SetUncertainty(used, *report, camera);
    if (!camera->IsValid(error)) return false;
    FillStatistics(*camera, report);
    Publish();
    return true;
  }

 private:
  void Say(const std::string& line) const {
    if (state_.options.progress) state_.options.progress(line);
  }

  // The rays' uncertainty (calib/uncertainty.h) from the used grids' points on their final poses;
  // left empty when it cannot be estimated (too few points for the noise).
  void SetUncertainty(const std::vector<int>& used, const CalibrationReport& report,
                      GenericCamera* camera) const {
    std::vector<DirectionObservation> observations;
    for (int g : used) {
      for (const Match& m : state_.grids[g].matches.matches) {
        observations.push_back(
            {m.pixel, (report.cam_from_board[g] * OnBoard(m.x_in_board)).normalized()});
      }
    }
    std::string error;
    if (!ComputeRayUncertainty(observations, *camera, &camera->uncertainty, &error)) {
      camera->uncertainty = RayUncertainty{};
    }
  }

  void Reset() {
    initialized_ = false;
    state_.ray_calibrated.assign(state_.lattice.size(), 0);
    if (kind_) kind_->Reset();
    added_since_global_ = 0;
    predicted_px_.clear();
    message_.clear();
    for (CalibrationGrid& grid : state_.grids) {
      if (grid.coverage.empty()) continue;  // stays rejected
      grid.state = ImageState::kPending;
      grid.reason.clear();
    }
  }

  // Runs every step the current images allow.
  void Advance() {
    if (!state_.options.IsValid(&message_)) return;
    if (!initialized_ && !Initialize()) return;
    while (AddNextGrid()) {
    }
  }

  bool Initialize() {
    std::vector<int> candidates;
    for (size_t g = 0; g < state_.grids.size(); ++g) {
      if (state_.grids[g].state != ImageState::kRejected) candidates.push_back(static_cast<int>(g));
    }
    if (candidates.size() < 3) {
      message_ = "waiting for three images of the board that overlap (have " +
                 std::to_string(candidates.size()) + ")";
      return false;
    }
    if (candidates.size() > static_cast<size_t>(state_.options.max_initial_grids)) {
      candidates = InitialGrids(candidates);
    }
    std::vector<int> used;
    std::vector<std::string> unused_reason;
    std::string error;
    Say("initial calibration: " + std::to_string(candidates.size()) + " candidate images of " +
        std::to_string(state_.grids.size()));
    if (!kind_->Initialize(candidates, &used, &unused_reason, &error)) {
      message_ = error;
      return false;
    }
    for (size_t k = 0; k < candidates.size(); ++k) {
      if (unused_reason[k].empty()) continue;
      state_.grids[candidates[k]].reason = unused_reason[k];
    }
    for (int g : used) {
      state_.grids[g].state = ImageState::kUsed;
      for (const auto& entry : state_.grids[g].coverage) {
        state_.ray_calibrated[entry.first] = kind_->HasRay(entry.first);
      }
    }
    initialized_ = true;
    message_.clear();
    BundleAdjustmentSummary summary;
    if (!kind_->AdjustAll(&summary, &error)) {
      message_ = error;
      initialized_ = false;
      return false;
    }
    return true;
  }

  // At most max_initial_grids of `candidates` for the initial calibration: the grid whose lattice
  // nodes the others cover most often (the reference), and grids that cover at least a quarter of
  // its nodes, spread evenly over the set (the grids sharing the most nodes would be the
  // reference's near-copies, consecutive frames of a video, too parallel to give the centre).
  // Linear in the grids' coverage.
  std::vector<int> InitialGrids(const std::vector<int>& candidates) const {
    const std::vector<CalibrationGrid>& grids = state_.grids;
    std::vector<int> multiplicity(state_.lattice.size(), 0);
    for (int g : candidates) {
      for (const auto& entry : grids[g].coverage) ++multiplicity[entry.first];
    }
    int reference = candidates.front();
    long best_overlap = -1;
    for (int g : candidates) {
      long overlap = 0;
      for (const auto& entry : grids[g].coverage) overlap += multiplicity[entry.first] - 1;
      if (overlap > best_overlap) {
        best_overlap = overlap;
        reference = g;
      }
    }
    std::vector<uint8_t> in_reference(state_.lattice.size(), 0);
    for (const auto& entry : grids[reference].coverage) in_reference[entry.first] = 1;
    std::vector<int> overlapping;
    std::vector<std::pair<size_t, int>> by_shared;  // (nodes shared with the reference, grid)
    for (int g : candidates) {
      if (g == reference) continue;
      size_t shared = 0;
      for (const auto& entry : grids[g].coverage) shared += in_reference[entry.first];
      if (4 * shared >= grids[reference].coverage.size()) overlapping.push_back(g);
      by_shared.emplace_back(shared, g);
    }
    // Too few grids cover a quarter of the reference (scattered, weakly overlapping boards): the
    // initialisation needs three, so the grids sharing the most nodes with it are taken instead.
    if (overlapping.size() < 2) {
      std::sort(by_shared.begin(), by_shared.end(), std::greater<>());
      overlapping.clear();
      for (size_t k = 0; k < by_shared.size() && by_shared[k].first > 0; ++k) {
        overlapping.push_back(by_shared[k].second);
      }
    }
    std::vector<int> chosen = {reference};
    const size_t others =
        std::min<size_t>(state_.options.max_initial_grids - 1, overlapping.size());
    for (size_t k = 0; k < others; ++k) {
      chosen.push_back(overlapping[k * overlapping.size() / others]);
    }
    std::sort(chosen.begin(), chosen.end());
    return chosen;
  }

  // Poses the pending grid that shares the most calibrated rays. False when none can be posed.
  bool AddNextGrid() {
    std::vector<CalibrationGrid>& grids = state_.grids;
    const int min_shared = state_.options.min_shared_rays;
    int best = -1;
    int best_shared = 0;
    std::vector<int> shared_count(grids.size(), 0);
    for (size_t g = 0; g < grids.size(); ++g) {
      if (grids[g].state != ImageState::kPending) continue;
      for (const auto& entry : grids[g].coverage)
        shared_count[g] += state_.ray_calibrated[entry.first];
      if (shared_count[g] > best_shared) {
        best_shared = shared_count[g];
        best = static_cast<int>(g);
      }
    }
    if (best < 0 || best_shared < min_shared) {
      for (size_t g = 0; g < grids.size(); ++g) {
        if (grids[g].state != ImageState::kPending) continue;
        grids[g].reason = "too little overlap with the calibrated region (" +
                          std::to_string(shared_count[g]) + " calibrated rays, need " +
                          std::to_string(min_shared) + ")";
      }
      return false;
    }
    CalibrationGrid& grid = grids[best];
    std::string reason;
    Say("adding " +
        (grid.matches.name.empty() ? "image " + std::to_string(best) : grid.matches.name) + " (" +
        std::to_string(state_.UsedGrids().size() + 1) + " of " + std::to_string(grids.size()) +
        ")");
    double predicted_rad = 0.0;
    if (!kind_->PoseGrid(best, &predicted_rad, &reason)) {
      grid.state = ImageState::kRejected;
      grid.reason = reason;
      return true;
    }
    grid.state = ImageState::kUsed;
    grid.reason.clear();
    // In pixels by the calibration's own ratio of pixels to radians.
    if (kind_->RmsRadians() > 0.0) {
      predicted_px_.push_back(predicted_rad * kind_->RmsPixels() / kind_->RmsRadians());
    }
    std::vector<int> new_nodes;  // sorted: coverage is in node order
    for (const auto& entry : grid.coverage) {
      if (!state_.ray_calibrated[entry.first]) new_nodes.push_back(entry.first);
    }
    kind_->AddRays(best, new_nodes);
    for (int node : new_nodes) state_.ray_calibrated[node] = kind_->HasRay(node);
    BundleAdjustmentSummary summary;
    std::string error;
    // Every global_adjustment_every grids, or every tenth of the used grids when that is more:
    // the global adjustments of n grids then cost O(n log n), not O(n^2).
    const int used = static_cast<int>(state_.UsedGrids().size());
    const bool global =
        ++added_since_global_ >= std::max(state_.options.global_adjustment_every, used / 10);
    const bool adjusted =
        global ? kind_->AdjustAll(&summary, &error) : kind_->AdjustLocal(best, new_nodes, &error);
    if (global) added_since_global_ = 0;
    if (!adjusted) message_ = error;
    return true;
  }

  // Validity mask: cells with a node a used grid covers, with a corner inside a used grid or
  // holding one of its detected points, so the whole union of the grids' images is calibrated.
  // Non-central and axial: the cells of the model's ray samples (the nodes seen by two used grids),
  // and no more.
  void SetMask(const std::vector<int>& used, GenericCamera* camera) const {
    const Lattice& lattice = state_.lattice;
    ValidityMask& mask = camera->mask;
    mask.cell_px = lattice.spacing;
    mask.cols = lattice.cols;
    mask.rows = lattice.rows;
    mask.cells.assign(lattice.size(), 0);
    if (state_.options.kind != CameraKind::kCentral) {
      for (const RaySample& sample : camera->samples) {
        const int cell = lattice.CellOf(sample.pixel);
        if (cell >= 0) mask.cells[cell] = 1;
      }
      return;
    }
    for (int g : used) {
      for (const auto& entry : state_.grids[g].coverage) mask.cells[entry.first] = 1;
    }
    for (int g : used) {
      const CalibrationGrid& grid = state_.grids[g];
      for (const Match& m : grid.matches.matches) {
        const int cell = lattice.CellOf(m.pixel);
        if (cell >= 0) mask.cells[cell] = 1;
      }
      const Eigen::Vector2d lo = grid.interpolator->BoundsMin();
      const Eigen::Vector2d hi = grid.interpolator->BoundsMax();
      for (int node = 0; node < lattice.size(); ++node) {
        if (mask.cells[node]) continue;
        const Eigen::Vector2d centre = lattice.Node(node);
        const double half = 0.5 * lattice.spacing;
        if (centre.x() + half < lo.x() || centre.x() - half > hi.x() ||
            centre.y() + half < lo.y() || centre.y() - half > hi.y()) {
          continue;
        }
        for (const Eigen::Vector2d& corner :
             {Eigen::Vector2d(-half, -half), Eigen::Vector2d(half, -half),
              Eigen::Vector2d(-half, half), Eigen::Vector2d(half, half)}) {
          Eigen::Vector2d x;
          if (grid.interpolator->Interpolate(centre + corner, &x)) {
            mask.cells[node] = 1;
            break;
          }
        }
      }
    }
  }

  void FillStatistics(const GenericCamera& camera, CalibrationReport* report) const {
    CalibrationStatistics& stats = report->statistics;
    std::vector<Eigen::Vector3d> board_corners;
    const std::vector<Eigen::Vector2d> points = state_.board.PointsInBoard();
    Eigen::Vector2d lo = points.front(), hi = points.front();
    for (const Eigen::Vector2d& p : points) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    for (size_t g = 0; g < state_.grids.size(); ++g) {
      const CalibrationGrid& grid = state_.grids[g];
      report->state.push_back(model_used_[g] ? ImageState::kUsed : grid.state);
      if (!model_used_[g]) {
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
      for (const Eigen::Vector2d& c :
           {lo, hi, Eigen::Vector2d(lo.x(), hi.y()), Eigen::Vector2d(hi.x(), lo.y())}) {
        board_corners.push_back(report->cam_from_board[g] * OnBoard(c));
      }
    }
    for (size_t a = 0; a < board_corners.size(); ++a) {
      for (size_t b = a + 1; b < board_corners.size(); ++b) {
        stats.scene_size_m =
            std::max(stats.scene_size_m, (board_corners[a] - board_corners[b]).norm());
      }
    }
    SummariseImages(&stats);
    stats.num_rays = static_cast<int>(camera.samples.size());
    stats.num_outliers = static_cast<int>(report->final_ray_adjustment.outliers.size());
    stats.calibrated_fraction = camera.mask.CalibratedFraction();
  }

  void Publish() {
    CalibrationProgress progress;
    progress.images_added = static_cast<int>(state_.grids.size());
    for (const CalibrationGrid& grid : state_.grids) {
      progress.state.push_back(grid.state);
      progress.reason.push_back(grid.reason);
      progress.images_used += grid.state == ImageState::kUsed;
      progress.images_rejected += grid.state == ImageState::kRejected;
    }
    const std::vector<uint8_t>& calibrated = state_.ray_calibrated;
    progress.initialized = initialized_;
    progress.message = message_;
    progress.num_rays = static_cast<int>(std::count(calibrated.begin(), calibrated.end(), 1));
    progress.calibrated_fraction =
        state_.lattice.size() > 0 ? static_cast<double>(progress.num_rays) / state_.lattice.size()
                                  : 0.0;
    if (kind_) {
      progress.rms_mm = 1e3 * kind_->RmsMetres();
      progress.rms_px = kind_->RmsPixels();
    }
    const size_t last = std::min<size_t>(predicted_px_.size(), kPredictedGrids);
    if (last > 0) {
      double sum = 0.0;
      for (size_t i = predicted_px_.size() - last; i < predicted_px_.size(); ++i) {
        sum += predicted_px_[i] * predicted_px_[i];
      }
      progress.predicted_rms_px = std::sqrt(sum / last);
      progress.predicted_grids = static_cast<int>(last);
    }
    std::lock_guard<std::mutex> lock(snapshot_mutex_);
    snapshot_ = std::move(progress);
    snapshot_nodes_ = calibrated;
  }

  CalibrationState state_;
  std::unique_ptr<CameraKindSolver> kind_;  // nullptr for a kind not implemented
  bool initialized_ = false;
  int added_since_global_ = 0;
  // Per grid posed from the calibrated rays, in joining order: its predicted RMS, pixels.
  std::vector<double> predicted_px_;
  std::string message_;
  // Per grid: used by the last model built (Finish), also when still pending (posed otherwise).
  std::vector<bool> model_used_;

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
