#include "calib/noncentral_kind.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <utility>

#include "calib/bundle_adjustment.h"
#include "calib/noncentral_init.h"
#include "calib/ray_pose.h"
#include "calib/statistics.h"

namespace raycal {
namespace {

// Points spread along their line by less than this (metres), or by less than kMinRelativeSpan
// times their distance from the camera point once there is one, do not define a line: two boards
// at nearly the same depth give a line in nearly any direction (on the exact spherical mirror
// set, 43 of 315 rays came out reversed without the relative bound).
constexpr double kMinLineSpan = 1e-4;
constexpr double kMinRelativeSpan = 0.05;
// The Huber scale of the adjustments, in multiples of the last RMS point-to-line distance.
constexpr double kHuberFactor = 3.0;
// The relaxed central start's knot spacing, a fraction of max(width, height), when finer than the
// central model's: the central model's field rests on its parametric base and is validated stiff
// (213 px on the spherical mirror), too stiff for the origins and the non-central part of the
// directions. Not validated: the held-out reprojection error over images (poses refitted) ranks
// it the wrong way (docs/calibration.md, "Non-central model"). Spherical mirror, 12 images, ray
// error against the truth: exact points with a penalty of 0.1, 1/3 (the central layout), 1/6,
// 1/12 and 1/24 gave 0.23, 0.17, 0.11 and 0.06 degrees; rendered images with the central model's
// penalty (10), 1/3, 1/12 and 1/24 gave 0.28, 0.18 and 0.20 degrees (detection noise: finer
// knots or lighter penalties did not help).
constexpr double kRelaxedKnotFraction = 1.0 / 12;
// The curvature penalty of the re-laid-out spline's linear fit to the central directions (light:
// it only carries the central model over).
constexpr double kRelayoutPenalty = 1e-4;

class NonCentralKindSolver : public CameraKindSolver {
 public:
  explicit NonCentralKindSolver(const CalibrationState& state) : s_(state) { Reset(); }

  void Reset() override {
    reference_ = -1;
    central_used_.clear();
    camera_in_ref_.setZero();
    ray_.assign(s_.lattice.size(), Ray{});
    has_ray_.assign(s_.lattice.size(), 0);
    placed_.assign(s_.lattice.size(), 0);
    is_line_.assign(s_.lattice.size(), 0);
    single_point_.assign(s_.lattice.size(), Eigen::Vector3d::Zero());
    rms_m_ = rms_rad_ = rms_px_ = 0.0;
  }

  bool HasRay(int node) const override { return has_ray_[node] != 0; }

  bool Initialize(const std::vector<int>& candidates, std::vector<int>* used,
                  std::vector<std::string>* unused_reason, std::string* error) override {
    EnsureGrids();
    used->clear();
    unused_reason->assign(candidates.size(), std::string());
    std::string noncentral_error;
    bool central_start = false;
    if (!InitializeFromTriple(candidates, used, &noncentral_error)) {
      // The paper's 3.2: a whole central calibration of every added image (its poses tie the
      // image together), whose centre is then dropped.
      CalibratorOptions central = s_.options;
      central.kind = CameraKind::kCentral;
      central.defer_to_finish = true;
      IncrementalCalibrator calibrator(s_.board, s_.width, s_.height, central);
      for (const CalibrationGrid& grid : s_.grids) calibrator.AddImage(grid.matches);
      GenericCamera central_camera;
      CalibrationReport report;
      std::string central_error;
      if (!calibrator.Finish(&central_camera, &report, &central_error)) {
        *error = "no non-central initial calibration: " + noncentral_error +
                 "; nor a central one: " + central_error;
        return false;
      }
      camera_in_ref_.setZero();  // the central camera frame, centre at its origin
      central_camera_ = central_camera;
      central_cam_from_board_ = report.cam_from_board;
      central_used_.clear();
      for (size_t g = 0; g < report.state.size(); ++g) {
        if (report.state[g] == ImageState::kUsed) central_used_.push_back(static_cast<int>(g));
      }
      for (int g : candidates) {
        if (report.state[g] != ImageState::kUsed) continue;
        ref_from_board_[g] = report.cam_from_board[g];
        used->push_back(g);
        if (reference_ < 0) reference_ = g;
      }
      if (used->size() < 3) {
        *error = "the central start posed fewer than three of the initial images";
        return false;
      }
      central_start = true;
    }
    for (size_t k = 0; k < candidates.size(); ++k) {
      if (std::find(used->begin(), used->end(), candidates[k]) == used->end()) {
        (*unused_reason)[k] = "not in the initial calibration; posed from the calibrated rays";
      }
    }
    std::vector<int> nodes(s_.lattice.size());
    for (int node = 0; node < s_.lattice.size(); ++node) nodes[node] = node;
    // From three grids, the camera point comes from their lines first.
    if (!central_start) {
      FitLines(*used, nodes, /*orient_from_camera=*/false);
      UpdateCameraPoint();
    }
    FitLines(*used, nodes, /*orient_from_camera=*/true);
    if (std::none_of(has_ray_.begin(), has_ray_.end(), [](uint8_t r) { return r != 0; })) {
      *error = "no pixel is seen by two of the initial grids";
      return false;
    }
    return true;
  }

  bool PoseGrid(int g, double* rms_rad, std::string* reason) override {
    EnsureGrids();
    std::vector<Ray> rays;
    std::vector<Eigen::Vector3d> x_in_board;
    for (const auto& [node, x] : s_.grids[g].coverage) {
      if (!s_.ray_calibrated[node] || !has_ray_[node]) continue;
      rays.push_back(ray_[node]);
      x_in_board.push_back(OnBoard(x));
    }
    return PoseFromCalibratedRays(rays, x_in_board, s_.options, rms_rad_, &ref_from_board_[g],
                                  rms_rad, reason);
  }

  // Every node the grid covers, not only the new ones: its point turns provisional rays into
  // lines and moves the lines it falls on.
  void AddRays(int grid, const std::vector<int>& /*nodes*/) override {
    EnsureGrids();
    std::vector<int> nodes;
    for (const auto& entry : s_.grids[grid].coverage) nodes.push_back(entry.first);
    FitLines(s_.UsedGrids(), nodes, /*orient_from_camera=*/true);
  }

  double RmsMetres() const override { return rms_m_; }
  double RmsRadians() const override { return rms_rad_; }
  double RmsPixels() const override { return rms_px_; }

  bool AdjustAll(BundleAdjustmentSummary* summary, std::string* error) override {
    EnsureGrids();
    const std::vector<int> used = s_.UsedGrids();
    RayProblem p = MakeRayProblem(used, used, {});
    if (!Solve(&p, summary, error)) return false;
    UpdateCameraPoint();
    return true;
  }

  bool AdjustLocal(int grid, const std::vector<int>& new_nodes, std::string* error) override {
    EnsureGrids();
    RayProblem p = MakeRayProblem({grid}, s_.UsedGrids(), new_nodes);
    p.problem.grid_constant.assign(s_.grids.size(), true);
    p.problem.grid_constant[grid] = grid == reference_;
    BundleAdjustmentSummary summary;
    return Solve(&p, &summary, error);
  }

  // After a central start, two candidates: the lines' model and the relaxed central model
  // (RelaxCentralModel); the one with the smaller RMS reprojection error over the used grids'
  // detected points it projects is kept. The first is exact for a rig of separate cameras (rig3),
  // whose rays no smooth field follows, the second for a smooth non-central camera (the spherical
  // mirror: 0.07 px against 0.38 px on 12 rendered images).
  bool BuildModel(std::vector<int>* final_used, GenericCamera* camera, CalibrationReport* report,
                  std::string* error) override {
    EnsureGrids();
    std::vector<int> line_used;
    GenericCamera line;
    CalibrationReport line_report = *report;
    std::string line_error;
    const bool line_ok = BuildLineModel(&line_used, &line, &line_report, &line_error);
    if (!central_used_.empty()) {
      std::vector<int> relaxed_used;
      GenericCamera relaxed;
      CalibrationReport relaxed_report = *report;
      std::string relaxed_error;
      if (RelaxCentralModel(&relaxed_used, &relaxed, &relaxed_report, &relaxed_error) &&
          (!line_ok || UsedGridsReprojectionRms(s_, relaxed, relaxed_used, relaxed_report) <=
                           UsedGridsReprojectionRms(s_, line, line_used, line_report))) {
        *final_used = std::move(relaxed_used);
        *camera = std::move(relaxed);
        *report = std::move(relaxed_report);
        return true;
      }
      if (!line_ok) line_error += "; the relaxed central model failed too: " + relaxed_error;
    }
    if (!line_ok) {
      *error = line_error;
      return false;
    }
    *final_used = std::move(line_used);
    *camera = std::move(line);
    *report = std::move(line_report);
    return true;
  }

 private:
  // The lines' model: samples at the calibrated nodes with a line, its frame and interpolants.
  bool BuildLineModel(std::vector<int>* final_used, GenericCamera* camera,
                      CalibrationReport* report, std::string* error) const {
    const std::vector<int> used = s_.UsedGrids();
    std::vector<int> count(s_.lattice.size(), 0);
    for (int g : used) {
      for (const auto& entry : s_.grids[g].coverage) ++count[entry.first];
    }
    std::vector<int> nodes;
    for (int node = 0; node < s_.lattice.size(); ++node) {
      if (s_.ray_calibrated[node] && is_line_[node]) nodes.push_back(node);
    }
    if (nodes.size() < 16) {
      *error =
          "too few calibrated rays for a non-central model (" + std::to_string(nodes.size()) + ")";
      return false;
    }
    // Camera frame: origin at the point closest to all rays, z along the ray of the image centre
    // (else the mean ray), x along the image's u direction there.
    const Eigen::Vector2d image_centre((s_.width - 1) / 2.0, (s_.height - 1) / 2.0);
    const int centre_node = s_.lattice.CellOf(image_centre);
    Eigen::Vector3d z = Eigen::Vector3d::Zero();
    if (centre_node >= 0 && is_line_[centre_node] && s_.ray_calibrated[centre_node]) {
      z = ray_[centre_node].direction;
    } else {
      for (int node : nodes) z += ray_[node].direction;
    }
    z = z.norm() > 1e-9 ? z.normalized() : Eigen::Vector3d::UnitZ();
    Eigen::Matrix3d cam_from_ref_rotation =
        Eigen::Quaterniond::FromTwoVectors(z, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    cam_from_ref_rotation =
        AlongImageU(nodes, image_centre, cam_from_ref_rotation) * cam_from_ref_rotation;
    Eigen::Isometry3d cam_from_ref = Eigen::Isometry3d::Identity();
    cam_from_ref.linear() = cam_from_ref_rotation;
    cam_from_ref.translation() = -(cam_from_ref_rotation * camera_in_ref_);

    std::vector<DirectionObservation> directions;
    std::vector<OriginObservation> origins;
    *camera = GenericCamera{};
    for (int node : nodes) {
      RaySample sample;
      sample.pixel = s_.lattice.Node(node);
      sample.ray.direction = cam_from_ref.linear() * ray_[node].direction;
      const Eigen::Vector3d o = cam_from_ref * ray_[node].origin;
      sample.ray.origin = o - o.dot(sample.ray.direction) * sample.ray.direction;
      sample.num_points = count[node];
      camera->samples.push_back(sample);
      directions.push_back({sample.pixel, sample.ray.direction});
      origins.push_back({sample.pixel, sample.ray.origin});
    }
    const auto lifting = std::find_if(s_.options.lifting_xis.begin(), s_.options.lifting_xis.end(),
                                      [&](double xi) { return LiftingAdmissible(directions, xi); });
    if (lifting == s_.options.lifting_xis.end()) {
      *error =
          "no interpolant could be fitted to the calibrated rays (with a field of view beyond "
          "120 degrees, the liftings need one xi >= 1.5)";
      return false;
    }
    Stiffness chosen = SelectStiffness(nodes, directions, origins, *lifting);
    if (!std::isfinite(chosen.validation_rms_rad)) {
      *error = "no interpolant could be fitted to the calibrated rays";
      return false;
    }
    camera->width = s_.width;
    camera->height = s_.height;
    camera->kind = CameraKind::kNonCentral;
    camera->directions = PixelSpline::Layout(s_.width, s_.height, chosen.knot_spacing_px);
    camera->origins = camera->directions;
    camera->curvature_penalty = chosen.direction_penalty;
    if (!FitDirectionSpline(directions, chosen.direction_penalty, *lifting, &camera->directions,
                            error) ||
        !FitOriginSpline(origins, chosen.origin_penalty, &camera->origins, error)) {
      return false;
    }
    report->cam_from_board.assign(s_.grids.size(), Eigen::Isometry3d::Identity());
    for (int g : used) report->cam_from_board[g] = cam_from_ref * ref_from_board_[g];
    report->statistics.noncentral_poses = "lines";
    report->statistics.knot_spacing_px = chosen.knot_spacing_px;
    report->statistics.curvature_penalty = chosen.direction_penalty;
    report->statistics.lifting_xi = *lifting;
    report->statistics.validation_rms_rad = chosen.validation_rms_rad;
    *final_used = used;
    return true;
  }

  struct RayProblem {
    NonCentralRayProblem problem;
    std::vector<int> node_of_ray;
  };

  struct Stiffness {
    double knot_spacing_px = 0.0;
    double direction_penalty = 0.0;
    double origin_penalty = 0.0;
    double validation_rms_rad = std::numeric_limits<double>::infinity();
  };

  // The paper's 3.2 to the end: the central start's model relaxed. Its direction interpolant (with
  // its parametric base) and an origin interpolant of the same layout, zero at first, refined
  // jointly with the poses of the central model's grids on every detected point (first-order
  // reprojection error in pixels, AdjustDirectionSpline with origins; its first used grid's pose
  // fixed: the frame), both curvature penalties the central model's validated one. Then the
  // frame's origin moved to the point closest to all rays; samples at every lattice node a used
  // grid covers, so the whole union of the boards is calibrated.
  bool RelaxCentralModel(std::vector<int>* final_used, GenericCamera* camera,
                         CalibrationReport* report, std::string* error) const {
    DirectionSplineProblem problem;
    problem.directions = central_camera_.directions;
    problem.lifting_xi = problem.directions.base ? problem.directions.base->lifting_xi : 0.0;
    const double spacing = kRelaxedKnotFraction * std::max(s_.width, s_.height);
    if (spacing < problem.directions.knot_spacing_px &&
        !Relayout(spacing, problem.lifting_xi, &problem.directions, error)) {
      return false;
    }
    problem.origins = PixelSpline::Layout(s_.width, s_.height, problem.directions.knot_spacing_px);
    problem.curvature_penalty = central_camera_.curvature_penalty;
    problem.origin_curvature_penalty = central_camera_.curvature_penalty;
    problem.cam_from_board = central_cam_from_board_;
    problem.grid_constant.assign(problem.cam_from_board.size(), true);
    for (int g : central_used_) {
      problem.grid_constant[g] = g == central_used_.front();
      for (const Match& m : s_.grids[g].matches.matches) {
        problem.observations.push_back({m.pixel, g, OnBoard(m.x_in_board)});
      }
    }
    BundleAdjustmentSummary summary;
    if (!AdjustDirectionSpline(s_.options.spline_adjustment, &problem, &summary, error)) {
      *error = "the non-central refinement of the central start failed: " + *error;
      return false;
    }
    *camera = central_camera_;
    camera->kind = CameraKind::kNonCentral;
    camera->directions = problem.directions;
    camera->origins = problem.origins;
    camera->samples.clear();
    std::vector<int> count(s_.lattice.size(), 0);
    for (int g : central_used_) {
      for (const auto& entry : s_.grids[g].coverage) ++count[entry.first];
    }
    std::vector<Ray> rays;
    for (int node = 0; node < s_.lattice.size(); ++node) {
      if (count[node] == 0) continue;
      RaySample sample;
      sample.pixel = s_.lattice.Node(node);
      sample.num_points = count[node];
      const Eigen::Vector3d d = camera->directions.Evaluate(sample.pixel).normalized();
      const Eigen::Vector3d o = camera->origins.Evaluate(sample.pixel);
      sample.ray = {o - o.dot(d) * d, d};
      camera->samples.push_back(sample);
      rays.push_back(sample.ray);
    }
    // The frame's origin at the point closest to all rays (the origin controls' weights sum to 1).
    const Eigen::Vector3d centre = ClosestPointToLines(rays);
    if (centre.allFinite()) {
      for (Eigen::Vector3d& c : camera->origins.control) c -= centre;
      for (RaySample& sample : camera->samples) {
        const Eigen::Vector3d o = sample.ray.origin - centre;
        sample.ray.origin = o - o.dot(sample.ray.direction) * sample.ray.direction;
      }
      for (Eigen::Isometry3d& pose : problem.cam_from_board) {
        pose.translation() -= centre;
      }
    }
    report->cam_from_board = problem.cam_from_board;
    report->spline_adjustment = summary;
    report->statistics.noncentral_poses = "interpolant";
    report->statistics.knot_spacing_px = camera->directions.knot_spacing_px;
    report->statistics.curvature_penalty = camera->curvature_penalty;
    report->statistics.lifting_xi = problem.lifting_xi;
    *final_used = central_used_;
    return true;
  }

  // *spline (the central start's directions, with their base) laid out anew at `spacing`, fitted
  // to the central model's directions at every lattice node it answers.
  bool Relayout(double spacing, double lifting_xi, PixelSpline* spline, std::string* error) const {
    PixelSpline fine = PixelSpline::Layout(s_.width, s_.height, spacing);
    fine.base = spline->base;
    std::vector<DirectionObservation> observations;
    for (int node = 0; node < s_.lattice.size(); ++node) {
      const Eigen::Vector2d pixel = s_.lattice.Node(node);
      Ray ray;
      if (central_camera_.Unproject(pixel, &ray)) {
        observations.push_back({pixel, ray.direction, fine.BaseAt(pixel)});
      }
    }
    if (!FitDirectionSpline(observations, kRelayoutPenalty, lifting_xi, &fine, error)) return false;
    *spline = std::move(fine);
    return true;
  }

  // The three candidates sharing the most lattice nodes and InitializeNonCentral on them.
  bool InitializeFromTriple(const std::vector<int>& candidates, std::vector<int>* used,
                            std::string* error) {
    const int n = static_cast<int>(candidates.size());
    std::vector<std::vector<uint8_t>> covers(n, std::vector<uint8_t>(s_.lattice.size(), 0));
    std::vector<std::vector<Eigen::Vector2d>> x_at(n,
                                                   std::vector<Eigen::Vector2d>(s_.lattice.size()));
    for (int k = 0; k < n; ++k) {
      for (const auto& [node, x] : s_.grids[candidates[k]].coverage) {
        covers[k][node] = 1;
        x_at[k][node] = x;
      }
    }
    std::array<int, 3> best = {-1, -1, -1};
    size_t best_count = 0;
    for (int a = 0; a < n; ++a) {
      for (int b = a + 1; b < n; ++b) {
        std::vector<int> common;
        for (const auto& entry : s_.grids[candidates[a]].coverage) {
          if (covers[b][entry.first]) common.push_back(entry.first);
        }
        if (common.size() <= best_count) continue;
        for (int c = b + 1; c < n; ++c) {
          size_t count = 0;
          for (int node : common) count += covers[c][node];
          if (count > best_count) {
            best_count = count;
            best = {a, b, c};
          }
        }
      }
    }
    if (best[0] < 0) {
      *error = "no three images see a common region";
      return false;
    }
    std::vector<PixelTriple> triples;
    for (int node = 0; node < s_.lattice.size(); ++node) {
      if (covers[best[0]][node] && covers[best[1]][node] && covers[best[2]][node]) {
        triples.push_back({x_at[best[0]][node], x_at[best[1]][node], x_at[best[2]][node]});
      }
    }
    NonCentralInit init;
    if (!InitializeNonCentral(triples, NonCentralInitOptions{}, &init, error)) return false;
    reference_ = candidates[best[0]];
    for (int k = 0; k < 3; ++k) {
      ref_from_board_[candidates[best[k]]] = init.ref_from_board[k];
      used->push_back(candidates[best[k]]);
    }
    std::sort(used->begin(), used->end());
    return true;
  }

  // The line of each of `nodes` through the points of `grids` it sees (at least two, spread by
  // kMinLineSpan); oriented from the camera point to the points when orient_from_camera (else
  // left for UpdateCameraPoint).
  void FitLines(const std::vector<int>& grids, const std::vector<int>& nodes,
                bool orient_from_camera) {
    std::vector<std::vector<Eigen::Vector3d>> points(s_.lattice.size());
    std::vector<uint8_t> wanted(s_.lattice.size(), 0);
    for (int node : nodes) wanted[node] = 1;
    for (int g : grids) {
      for (const auto& [node, x] : s_.grids[g].coverage) {
        if (wanted[node]) points[node].push_back(ref_from_board_[g] * OnBoard(x));
      }
    }
    for (int node : nodes) {
      has_ray_[node] = is_line_[node] = 0;
      if (points[node].empty()) continue;
      if (points[node].size() == 1) {
        if (!orient_from_camera) continue;
        // A provisional ray from the camera point through the one point (the central
        // approximation, paper 3.2), for posing further grids only.
        const Eigen::Vector3d to_point = points[node][0] - camera_in_ref_;
        if (!(to_point.norm() > kMinLineSpan)) continue;
        ray_[node].origin = camera_in_ref_;
        ray_[node].direction = to_point.normalized();
        single_point_[node] = points[node][0];
        has_ray_[node] = 1;
        continue;
      }
      Ray line = FitLine(points[node]);
      double span = 0.0;
      for (const Eigen::Vector3d& x : points[node]) {
        span = std::max(span, std::abs((x - line.origin).dot(line.direction)));
      }
      const double depth = (line.origin - camera_in_ref_).norm();
      if (!(span > kMinLineSpan) || !line.direction.allFinite() ||
          (orient_from_camera && !(2.0 * span > kMinRelativeSpan * depth))) {
        continue;
      }
      ray_[node] = line;
      has_ray_[node] = is_line_[node] = 1;
      placed_[node] = 0;
      if (orient_from_camera) {
        Place(&ray_[node]);
        placed_[node] = 1;
      }
    }
  }

  // Orients the line from the camera point towards its origin (the centroid of its points, or any
  // point beyond the camera) and moves the origin to the line's point closest to the camera.
  void Place(Ray* ray) const {
    const Eigen::Vector3d closest =
        ray->origin + (camera_in_ref_ - ray->origin).dot(ray->direction) * ray->direction;
    if ((ray->origin - closest).dot(ray->direction) < 0.0) ray->direction = -ray->direction;
    ray->origin = closest;
  }

  // The camera point (closest to all lines), then every line placed from it and every
  // provisional ray redrawn from it.
  void UpdateCameraPoint() {
    std::vector<Ray> lines;
    for (int node = 0; node < s_.lattice.size(); ++node) {
      if (is_line_[node]) lines.push_back(ray_[node]);
    }
    if (lines.empty()) return;
    // Lines fitted before any camera point have their origin at their points' centroid; they are
    // oriented from the new point. Placed lines keep their orientation.
    camera_in_ref_ = ClosestPointToLines(lines);
    for (int node = 0; node < s_.lattice.size(); ++node) {
      if (!has_ray_[node]) continue;
      Ray& ray = ray_[node];
      if (!is_line_[node]) {
        ray.origin = camera_in_ref_;
        ray.direction = (single_point_[node] - camera_in_ref_).normalized();
        continue;
      }
      const Eigen::Vector3d closest =
          ray.origin + (camera_in_ref_ - ray.origin).dot(ray.direction) * ray.direction;
      if (placed_[node] == 0 && (ray.origin - closest).dot(ray.direction) < 0.0) {
        ray.direction = -ray.direction;
      }
      ray.origin = closest;
      placed_[node] = 1;
    }
  }

  // The problem over the lines of the calibrated nodes `grids` see, with the observations of
  // `grids` and, at free_nodes (sorted; empty: every line free), of all `observers`.
  RayProblem MakeRayProblem(const std::vector<int>& grids, const std::vector<int>& observers,
                            const std::vector<int>& free_nodes) const {
    RayProblem out;
    NonCentralRayProblem& p = out.problem;
    p.ref_from_board = ref_from_board_;
    p.grid_constant.assign(s_.grids.size(), false);
    if (reference_ >= 0) p.grid_constant[reference_] = true;
    std::vector<int> ray_of_node(s_.lattice.size(), -1);
    auto ray_index = [&](int node) {
      if (ray_of_node[node] < 0) {
        ray_of_node[node] = static_cast<int>(out.node_of_ray.size());
        out.node_of_ray.push_back(node);
        p.lines_in_ref.push_back(ray_[node]);
        p.ray_constant.push_back(!free_nodes.empty() &&
                                 !std::binary_search(free_nodes.begin(), free_nodes.end(), node));
      }
      return ray_of_node[node];
    };
    std::vector<uint8_t> in_grids(s_.grids.size(), 0);
    for (int g : grids) in_grids[g] = 1;
    for (int g : observers) {
      for (const auto& [node, x] : s_.grids[g].coverage) {
        if (!s_.ray_calibrated[node] || !is_line_[node]) continue;
        const bool free_node =
            free_nodes.empty() || std::binary_search(free_nodes.begin(), free_nodes.end(), node);
        if (!in_grids[g] && !free_node) continue;
        p.observations.push_back({ray_index(node), g, OnBoard(x)});
      }
    }
    return out;
  }

  bool Solve(RayProblem* p, BundleAdjustmentSummary* summary, std::string* error) {
    if (p->problem.observations.empty()) return true;
    BundleAdjustmentOptions options = s_.options.ray_adjustment;
    options.huber_scale = rms_m_ > 0.0 ? kHuberFactor * rms_m_ : 0.0;
    if (!AdjustNonCentralRays(options, &p->problem, summary, error)) return false;
    ref_from_board_ = p->problem.ref_from_board;
    for (size_t r = 0; r < p->node_of_ray.size(); ++r) {
      ray_[p->node_of_ray[r]] = p->problem.lines_in_ref[r];
    }
    // The RMS over the lines with three or more points (two points fit any line exactly), its
    // angle at the points' depths and that in pixels by the lattice's radians per pixel.
    double sum_m = 0.0, sum_rad = 0.0;
    size_t count = 0;
    for (const RayObservation& o : p->problem.observations) {
      const Ray& line = p->problem.lines_in_ref[o.ray];
      const Eigen::Vector3d x = p->problem.ref_from_board[o.grid] * o.x_in_board;
      const double d = line.DistanceTo(x);
      const double depth = std::max((x - camera_in_ref_).norm(), 1e-6);
      sum_m += d * d;
      sum_rad += (d / depth) * (d / depth);
      ++count;
    }
    rms_m_ = count > 0 ? std::sqrt(sum_m / count) : 0.0;
    rms_rad_ = count > 0 ? std::sqrt(sum_rad / count) : 0.0;
    const double per_px = RadiansPerPixel();
    rms_px_ = per_px > 0.0 ? rms_rad_ / per_px : 0.0;
    return true;
  }

  // The mean angle between the directions of horizontally adjacent calibrated nodes, per pixel.
  double RadiansPerPixel() const {
    double sum = 0.0;
    int count = 0;
    for (int node = 0; node + 1 < s_.lattice.size(); ++node) {
      if ((node + 1) % s_.lattice.cols == 0 || !is_line_[node] || !is_line_[node + 1]) continue;
      const double c = std::clamp(ray_[node].direction.dot(ray_[node + 1].direction), -1.0, 1.0);
      sum += std::acos(c);
      ++count;
    }
    return count > 0 ? sum / count / s_.lattice.spacing : 0.0;
  }

  // The turn about z after `turn` that puts x along the image's u direction at the calibrated
  // node nearest `centre`: the part orthogonal to z of the difference between its direction and
  // its right (else left) neighbour's. Identity when there is no such pair.
  Eigen::Matrix3d AlongImageU(const std::vector<int>& nodes, const Eigen::Vector2d& centre,
                              const Eigen::Matrix3d& turn) const {
    int nearest = -1;
    double best = std::numeric_limits<double>::infinity();
    for (int node : nodes) {
      const int col = node % s_.lattice.cols;
      const bool pair =
          (col + 1 < s_.lattice.cols && is_line_[node + 1]) || (col > 0 && is_line_[node - 1]);
      const double d = (s_.lattice.Node(node) - centre).squaredNorm();
      if (pair && d < best) {
        best = d;
        nearest = node;
      }
    }
    if (nearest < 0) return Eigen::Matrix3d::Identity();
    const int col = nearest % s_.lattice.cols;
    const bool right = col + 1 < s_.lattice.cols && is_line_[nearest + 1];
    const Eigen::Vector3d a = turn * ray_[right ? nearest : nearest - 1].direction;
    const Eigen::Vector3d b = turn * ray_[right ? nearest + 1 : nearest].direction;
    const Eigen::Vector2d u = (b - a).head<2>();
    if (!(u.norm() > 1e-12)) return Eigen::Matrix3d::Identity();
    return Eigen::AngleAxisd(-std::atan2(u.y(), u.x()), Eigen::Vector3d::UnitZ())
        .toRotationMatrix();
  }

  // Knot spacing and penalties by held-out validation: folds of 4 x 4 lattice-node blocks; the
  // directions' (spacing, penalty) with the smallest held-out RMS angle, then the origins'
  // penalty at that spacing with the smallest held-out RMS distance across the rays.
  Stiffness SelectStiffness(const std::vector<int>& nodes,
                            const std::vector<DirectionObservation>& directions,
                            const std::vector<OriginObservation>& origins, double xi) const {
    const int folds = std::max(2, s_.options.validation_folds);
    std::vector<std::vector<size_t>> in_fold(folds);
    for (size_t i = 0; i < nodes.size(); ++i) {
      const int col = nodes[i] % s_.lattice.cols, row = nodes[i] / s_.lattice.cols;
      in_fold[(col / 4 + 3 * (row / 4)) % folds].push_back(i);
    }
    const double extent = std::max(s_.width, s_.height);
    Stiffness best;
    for (double fraction : s_.options.knot_spacing_fractions) {
      const double spacing = fraction * extent;
      const PixelSpline layout = PixelSpline::Layout(s_.width, s_.height, spacing);
      const bool coarsest = fraction == s_.options.knot_spacing_fractions.front();
      if (!coarsest &&
          (spacing < s_.options.min_knot_spacing_px || 2 * layout.control.size() > nodes.size())) {
        continue;
      }
      bool improved = false;
      for (double penalty : s_.options.curvature_penalties) {
        double sum = 0.0;
        size_t count = 0;
        for (int f = 0; f < folds; ++f) {
          std::vector<DirectionObservation> train;
          for (int k = 0; k < folds; ++k) {
            if (k == f) continue;
            for (size_t i : in_fold[k]) train.push_back(directions[i]);
          }
          PixelSpline spline = layout;
          std::string error;
          if (train.empty() || !FitDirectionSpline(train, penalty, xi, &spline, &error)) {
            sum = std::numeric_limits<double>::infinity();
            break;
          }
          for (size_t i : in_fold[f]) {
            sum += (spline.Evaluate(directions[i].pixel).normalized() - directions[i].direction)
                       .squaredNorm();
            ++count;
          }
        }
        const double rms =
            count > 0 ? std::sqrt(sum / count) : std::numeric_limits<double>::infinity();
        if (rms < best.validation_rms_rad) {
          best.knot_spacing_px = spacing;
          best.direction_penalty = penalty;
          best.validation_rms_rad = rms;
          improved = true;
        }
      }
      if (!improved) break;
    }
    if (!std::isfinite(best.validation_rms_rad)) return best;
    const PixelSpline layout = PixelSpline::Layout(s_.width, s_.height, best.knot_spacing_px);
    double best_origin = std::numeric_limits<double>::infinity();
    for (double penalty : s_.options.curvature_penalties) {
      double sum = 0.0;
      for (int f = 0; f < folds; ++f) {
        std::vector<OriginObservation> train;
        for (int k = 0; k < folds; ++k) {
          if (k == f) continue;
          for (size_t i : in_fold[k]) train.push_back(origins[i]);
        }
        PixelSpline spline = layout;
        std::string error;
        if (train.empty() || !FitOriginSpline(train, penalty, &spline, &error)) {
          sum = std::numeric_limits<double>::infinity();
          break;
        }
        for (size_t i : in_fold[f]) {
          const Eigen::Vector3d& d = directions[i].direction;
          const Eigen::Vector3d e = spline.Evaluate(origins[i].pixel) - origins[i].origin;
          sum += (e - e.dot(d) * d).squaredNorm();
        }
      }
      if (sum < best_origin) {
        best_origin = sum;
        best.origin_penalty = penalty;
      }
    }
    return best;
  }

  // One pose per added grid (the scheduler adds and removes grids between calls).
  void EnsureGrids() { ref_from_board_.resize(s_.grids.size(), Eigen::Isometry3d::Identity()); }

  const CalibrationState& s_;
  // The central start (Initialize): its model, poses (camera frame) and used grids; empty used
  // grids when the start was non-central.
  GenericCamera central_camera_;
  std::vector<Eigen::Isometry3d> central_cam_from_board_;
  std::vector<int> central_used_;
  int reference_ = -1;
  Eigen::Vector3d camera_in_ref_ = Eigen::Vector3d::Zero();  // the point closest to all rays
  std::vector<Ray> ray_;                                     // per lattice node, ref frame
  std::vector<uint8_t> has_ray_;  // per lattice node: a line or a provisional ray
  std::vector<uint8_t> is_line_;  // per lattice node: a line through two or more grid points
  std::vector<uint8_t> placed_;   // per lattice node: oriented from a camera point
  std::vector<Eigen::Vector3d> single_point_;      // per lattice node: a provisional ray's point
  std::vector<Eigen::Isometry3d> ref_from_board_;  // per grid
  double rms_m_ = 0.0;
  double rms_rad_ = 0.0;
  double rms_px_ = 0.0;
};

}  // namespace

std::unique_ptr<CameraKindSolver> MakeNonCentralKindSolver(const CalibrationState& state) {
  return std::make_unique<NonCentralKindSolver>(state);
}

}  // namespace raycal
