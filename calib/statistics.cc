#include "calib/statistics.h"

#include <cmath>
#include <cstdio>
#include <sstream>

#include "calib/bundle_adjustment.h"
#include "calib/ray_pose.h"

namespace raycal {

std::vector<PointError> EvaluatePoints(const GenericCamera& camera, const ImageMatches& image,
                                       const Eigen::Isometry3d& cam_from_board) {
  std::vector<PointError> errors;
  GenericCamera::ProjectOptions extended;
  extended.reach = Reach::kExtended;
  for (const Match& match : image.matches) {
    PointError error;
    const Eigen::Vector3d x_in_cam =
        cam_from_board * Eigen::Vector3d(match.x_in_board.x(), match.x_in_board.y(), 0.0);
    Ray ray;
    if (camera.Unproject(match.pixel, &ray, Reach::kExtended)) {
      const Eigen::Vector3d to_point = (x_in_cam - ray.origin).normalized();
      error.has_ray = true;
      error.distance_m = ray.DistanceTo(x_in_cam);
      error.angle_rad =
          std::atan2(to_point.cross(ray.direction).norm(), to_point.dot(ray.direction));
    }
    Eigen::Vector2d pixel;
    if (camera.Project(x_in_cam, extended, &pixel)) {
      error.projected = true;
      error.reprojection_px = (pixel - match.pixel).norm();
    }
    errors.push_back(error);
  }
  return errors;
}

ImageStatistics EvaluateImage(const GenericCamera& camera, const ImageMatches& image,
                              const Eigen::Isometry3d& cam_from_board) {
  ImageStatistics stats;
  stats.name = image.name;
  double sum_distance = 0.0, sum_angle = 0.0, sum_px = 0.0;
  int num_rays = 0, num_projected = 0;
  for (const PointError& point : EvaluatePoints(camera, image, cam_from_board)) {
    ++stats.num_points;
    if (point.has_ray) {
      sum_distance += point.distance_m * point.distance_m;
      sum_angle += point.angle_rad * point.angle_rad;
      ++num_rays;
    }
    if (point.projected) {
      sum_px += point.reprojection_px * point.reprojection_px;
      ++num_projected;
    } else {
      ++stats.num_not_projected;
    }
  }
  if (num_rays > 0) {
    stats.rms_distance_m = std::sqrt(sum_distance / num_rays);
    stats.rms_angle_rad = std::sqrt(sum_angle / num_rays);
  }
  if (num_projected > 0) stats.rms_reprojection_px = std::sqrt(sum_px / num_projected);
  return stats;
}

bool EvaluateHeldOutImage(const GenericCamera& camera, const ImageMatches& image,
                          ImageStatistics* statistics, Eigen::Isometry3d* cam_from_board,
                          std::string* error) {
  std::vector<Ray> rays;
  std::vector<Eigen::Vector3d> x_in_board;
  for (const Match& match : image.matches) {
    Ray ray;
    if (!camera.Unproject(match.pixel, &ray, Reach::kExtended)) continue;
    rays.push_back(ray);
    x_in_board.emplace_back(match.x_in_board.x(), match.x_in_board.y(), 0.0);
  }
  if (rays.size() < 6) {
    *error = "held-out image " + image.name + " has only " + std::to_string(rays.size()) +
             " points with a ray of the model (need 6)";
    return false;
  }
  std::vector<int> inliers;
  std::string pose_error;
  if (!EstimatePoseFromRays(rays, x_in_board, RayPoseOptions{}, cam_from_board, &inliers,
                            &pose_error)) {
    *error = "no pose found for held-out image " + image.name + ": " + pose_error;
    return false;
  }
  // Refine on every point the model answers (Reach::kExtended) with the interpolants held fixed
  // (a model with ray origins: the direction to each point taken from its pixel's origin).
  DirectionSplineProblem problem;
  problem.directions = camera.directions;
  problem.origins = camera.origins;
  problem.cam_from_board = {*cam_from_board};
  problem.grid_constant = {false};
  problem.spline_constant = true;
  for (const Match& match : image.matches) {
    Ray ray;
    if (!camera.Unproject(match.pixel, &ray, Reach::kExtended)) continue;
    problem.observations.push_back(
        {match.pixel, 0, Eigen::Vector3d(match.x_in_board.x(), match.x_in_board.y(), 0.0)});
  }
  BundleAdjustmentSummary summary;
  if (!AdjustDirectionSpline(BundleAdjustmentOptions{}, &problem, &summary, error)) return false;
  *cam_from_board = problem.cam_from_board[0];
  *statistics = EvaluateImage(camera, image, *cam_from_board);
  statistics->role = "held out";
  return true;
}

void SummariseImages(CalibrationStatistics* statistics) {
  double sum_distance = 0.0, sum_angle = 0.0, sum_px = 0.0, sum_held_out_px = 0.0;
  int n_rays = 0, n_px = 0, n_held_out_px = 0;
  statistics->num_images = static_cast<int>(statistics->images.size());
  statistics->num_images_used = 0;
  statistics->num_points = 0;
  statistics->num_held_out = 0;
  for (const ImageStatistics& image : statistics->images) {
    const int n_image_rays = image.num_points - image.num_not_projected;
    const int n_image_px = image.num_points - image.num_not_projected;
    if (image.role == "used") {
      ++statistics->num_images_used;
      statistics->num_points += image.num_points;
      sum_distance += image.rms_distance_m * image.rms_distance_m * n_image_rays;
      sum_angle += image.rms_angle_rad * image.rms_angle_rad * n_image_rays;
      n_rays += n_image_rays;
      if (n_image_px > 0) {
        sum_px += image.rms_reprojection_px * image.rms_reprojection_px * n_image_px;
        n_px += n_image_px;
      }
    } else if (image.role == "held out") {
      ++statistics->num_held_out;
      if (n_image_px > 0) {
        sum_held_out_px += image.rms_reprojection_px * image.rms_reprojection_px * n_image_px;
        n_held_out_px += n_image_px;
      }
    }
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  statistics->rms_distance_m = n_rays > 0 ? std::sqrt(sum_distance / n_rays) : 0.0;
  statistics->rms_angle_rad = n_rays > 0 ? std::sqrt(sum_angle / n_rays) : 0.0;
  statistics->rms_reprojection_px = n_px > 0 ? std::sqrt(sum_px / n_px) : nan;
  statistics->held_out_rms_px =
      n_held_out_px > 0 ? std::sqrt(sum_held_out_px / n_held_out_px) : nan;
}

std::string ModelSelectionEvidence::Table() const {
  if (!selected) return "";
  std::ostringstream out;
  char line[320];
  if (folds == 0)
    return "model: " + CameraKindName(chosen) + ", not chosen by held-out error: " + reason + "\n";
  std::snprintf(line, sizeof(line),
                "model: %s, chosen by %d-fold held-out error over %d images (%d common points, "
                "%.1f s CPU): %s\n",
                CameraKindName(chosen).c_str(), folds, images, common_points, cpu_seconds,
                reason.c_str());
  out << line;
  out << "  kind        held-out px  common px   predicted      held-out mm  training px  "
         "training mm\n";
  for (const KindEvidence& k : kinds) {
    if (!k.fitted) {
      out << "  " << CameraKindName(k.kind) << ": not fitted (" << k.reason << ")\n";
      continue;
    }
    std::snprintf(line, sizeof(line), "  %-11s %-12.4f %-11.4f %6d/%-7d %-12.4f %-12.4f %-11.4f",
                  CameraKindName(k.kind).c_str(), k.held_out_rms_px, k.common_rms_px,
                  k.predicted_points, k.held_out_points, 1e3 * k.held_out_rms_m, k.training_rms_px,
                  1e3 * k.training_rms_m);
    out << line;
    if (!k.reason.empty()) out << "  (" << k.reason << ")";
    out << "\n";
  }
  return out.str();
}

std::string CalibrationStatistics::Table() const {
  std::ostringstream out;
  char line[256];
  out << "images  used  rays    points  RMS %scene  RMS mm    RMS px    RMS mrad\n";
  std::snprintf(line, sizeof(line), "%-7d %-5d %-7d %-7d %-11.5f %-9.4f %-9.4f %-9.4f\n",
                num_images, num_images_used, num_rays, num_points, RmsDistancePercent(),
                1e3 * rms_distance_m, rms_reprojection_px, 1e3 * rms_angle_rad);
  out << line;
  // The relaxed non-central model keeps the central start's penalty without validating it again.
  char validation[64] = "not validated: the central start's penalty";
  if (noncentral_poses != "interpolant") {
    std::snprintf(validation, sizeof(validation), "validation RMS %.4f mrad",
                  1e3 * validation_rms_rad);
  }
  std::snprintf(line, sizeof(line),
                "scene size %.4f m, calibrated %.1f%% of the image, %d outliers, interpolant: "
                "knots every %.1f px, curvature penalty %g, lifting xi %g (%s)\n",
                scene_size_m, 100.0 * calibrated_fraction, num_outliers, knot_spacing_px,
                curvature_penalty, lifting_xi, validation);
  out << line;
  if (noncentral_poses == "lines") {
    out << "grid poses: from the non-central line adjustment (point-to-line distances at the "
           "lattice nodes; no parametric family)\n";
  } else if (noncentral_poses == "interpolant") {
    out << "grid poses: the central start's, refined with the non-central interpolant on every "
           "detected point (no parametric family)\n";
  } else if (pose_anchor.empty()) {
    out << "grid poses: refined with the interpolant (no parametric family fits as well)\n";
  } else {
    std::snprintf(line, sizeof(line),
                  "grid poses: fixed by the %s model (reprojection RMS %.4f px)\n",
                  pose_anchor.c_str(), anchor_rms_px);
    out << line;
  }
  if (num_held_out > 0) {
    std::snprintf(line, sizeof(line), "held out: %d images, reprojection RMS %.4f px\n",
                  num_held_out, held_out_rms_px);
    out << line;
  }
  out << selection.Table();
  out << "\nimage                          role      points  RMS mm    RMS px    not projected\n";
  for (const ImageStatistics& image : images) {
    std::snprintf(line, sizeof(line), "%-30s %-9s %-7d %-9.4f %-9.4f %d", image.name.c_str(),
                  image.role.c_str(), image.num_points, 1e3 * image.rms_distance_m,
                  image.rms_reprojection_px, image.num_not_projected);
    out << line;
    if (!image.reason.empty()) out << "  (" << image.reason << ")";
    out << "\n";
  }
  return out.str();
}

}  // namespace raycal
