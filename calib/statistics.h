// Calibration statistics in the style of the paper's Table 3 (Ramalingam, Sturm, Lodha 2005):
// images, rays, points, RMS of the ray-to-point distances in percent of the scene size (largest
// distance between grid points) and in millimetres; plus the reprojection error in pixels, per
// image and for held-out images (poses refitted with the model fixed).
#ifndef RAYCAL_CALIB_STATISTICS_H_
#define RAYCAL_CALIB_STATISTICS_H_

#include <Eigen/Geometry>
#include <limits>
#include <string>
#include <vector>

#include "calib/generic_camera.h"
#include "calib/match.h"

namespace raycal {

struct ImageStatistics {
  std::string name;
  // "used", "held out", or "unused" (then `reason` says why).
  std::string role = "unused";
  std::string reason;
  int num_points = 0;
  double rms_distance_m = 0.0;  // point-to-ray distance, metres
  double rms_angle_rad = 0.0;   // angle between ray and point
  // Reprojection RMS over the points the model projects (Project); NaN when none projects.
  double rms_reprojection_px = std::numeric_limits<double>::quiet_NaN();
  int num_not_projected = 0;  // points outside the calibrated field of view
};

// The evidence of an automatic choice of the camera kind (calib/model_selection.h): each kind's
// k-fold held-out errors (poses of the held-out images refitted with the fold's model fixed) and
// its training residuals. Pixels and millimetres as named; NaN where a value does not exist.
struct KindEvidence {
  CameraKind kind = CameraKind::kCentral;
  bool fitted = false;                   // calibrated in every fold
  bool eligible = false;                 // fitted and predicting enough of the held-out points
  std::string reason;                    // why not fitted or not eligible; empty otherwise
  std::vector<double> fold_held_out_px;  // per fold: RMS over its predicted held-out points
  std::vector<double> fold_training_px;  // per fold: the training reprojection RMS
  int held_out_points = 0;               // detected points of the held-out images
  int predicted_points = 0;              // of those, the points the fold's model projected
  double held_out_rms_px = std::numeric_limits<double>::quiet_NaN();  // over its predicted points
  double common_rms_px = std::numeric_limits<double>::quiet_NaN();    // over the common points
  double held_out_rms_m = std::numeric_limits<double>::quiet_NaN();   // point-to-ray, metres
  double training_rms_px = std::numeric_limits<double>::quiet_NaN();  // pooled over the folds
  double training_rms_m = std::numeric_limits<double>::quiet_NaN();   // point-to-ray, metres
};

struct ModelSelectionEvidence {
  bool selected = false;  // the kind was chosen automatically (else the rest is empty)
  CameraKind chosen = CameraKind::kCentral;
  int folds = 0;          // 0: too few images to choose, the simplest kind taken (`reason`)
  int images = 0;         // images the folds were made of
  int common_points = 0;  // held-out points every eligible kind projected: the comparison's points
  double cpu_seconds = 0.0;         // CPU time of the folds' calibrations and evaluations
  std::string reason;               // one sentence: why this kind
  std::vector<KindEvidence> kinds;  // every kind tried, simplest first
  // Plain-text lines for the statistics table.
  std::string Table() const;
};

struct CalibrationStatistics {
  int num_images = 0;
  int num_images_used = 0;
  int num_rays = 0;           // calibrated ray samples of the model
  int num_points = 0;         // detected grid points of the used images
  double scene_size_m = 0.0;  // largest distance between grid points of the used images
  double rms_distance_m = 0.0;
  double rms_angle_rad = 0.0;
  double rms_reprojection_px = std::numeric_limits<double>::quiet_NaN();
  int num_outliers = 0;              // final bundle adjustment outliers (BundleAdjustmentOptions)
  double calibrated_fraction = 0.0;  // of the image area
  // Interpolant stiffness chosen by k-fold validation and its held-out RMS angle.
  double knot_spacing_px = 0.0;
  double curvature_penalty = 0.0;
  double validation_rms_rad = 0.0;
  double lifting_xi = 0.0;  // the interpolant's scale (calib/calibrator.h, lifting_xis)
  // The parametric family that fixed the grid poses (calib/anchor_camera.h, AnchorFamilyName), or
  // empty when the poses were refined with the interpolant; its RMS reprojection error.
  std::string pose_anchor;
  // Non-central models, how the grid poses were fixed (calib/noncentral_kind.h): "lines" (the line
  // adjustment, point-to-line distances at the lattice nodes) or "interpolant" (the relaxed
  // central start, refined with the interpolant on every detected point); neither uses a
  // parametric family. Empty for central models.
  std::string noncentral_poses;
  double anchor_rms_px = std::numeric_limits<double>::quiet_NaN();
  int num_held_out = 0;
  double held_out_rms_px = std::numeric_limits<double>::quiet_NaN();
  std::vector<ImageStatistics> images;  // one per input image, held-out ones included
  ModelSelectionEvidence selection;     // --model auto: how the kind was chosen

  double RmsDistancePercent() const {
    return scene_size_m > 0.0 ? 100.0 * rms_distance_m / scene_size_m : 0.0;
  }
  // The summary table and the per-image table, plain text.
  std::string Table() const;
};

// One detected point against the model with its board's pose known: the distance and angle to the
// ray of its pixel (has_ray) and its reprojection error (projected), with the model's extended
// reach (calib/generic_camera.h, Reach::kExtended).
struct PointError {
  bool has_ray = false;
  double distance_m = std::numeric_limits<double>::quiet_NaN();  // point to ray, metres
  double angle_rad =
      std::numeric_limits<double>::quiet_NaN();  // ray to point, seen from its origin
  bool projected = false;
  double reprojection_px = std::numeric_limits<double>::quiet_NaN();
};
// Per point of `image`, in its order.
std::vector<PointError> EvaluatePoints(const GenericCamera& camera, const ImageMatches& image,
                                       const Eigen::Isometry3d& cam_from_board);

// Statistics of one image whose pose is known: each detected point's distance and angle to the
// ray of its pixel, and its reprojection, as far as the model answers (Reach::kExtended: beyond
// the calibrated region where the model has a parametric base, calib/generic_camera.h). Points
// it does not answer count as not projected and are left out of the distances.
ImageStatistics EvaluateImage(const GenericCamera& camera, const ImageMatches& image,
                              const Eigen::Isometry3d& cam_from_board);

// Held-out evaluation: estimates the pose of `image` from the model's rays (RANSAC,
// calib/ray_pose.h), refines it with the model fixed on every point it answers (pixel residual,
// AdjustDirectionSpline; a model with ray origins: the direction to each point from its pixel's
// origin), then evaluates it; all three on the points the model answers with its extended reach,
// as EvaluateImage. Returns false
// with a sentence when fewer than 6 of its points have a ray or no pose is found.
[[nodiscard]] bool EvaluateHeldOutImage(const GenericCamera& camera, const ImageMatches& image,
                                        ImageStatistics* statistics,
                                        Eigen::Isometry3d* cam_from_board, std::string* error);

// Fills the totals of *statistics (points, RMS values) from its used images.
void SummariseImages(CalibrationStatistics* statistics);

}  // namespace raycal

#endif  // RAYCAL_CALIB_STATISTICS_H_
