// The incremental generic calibrator (Ramalingam, Sturm, Lodha 2005, sections 2.1 to 2.3), central
// model. Method, options and statistics: docs/calibration.md. The scheduler lives here
// (calib/calibrator.cc); each camera kind's geometry behind calib/camera_kind_solver.h.
//
// Pipeline, run as far as the images allow after each AddImage (or only in Finish, see
// CalibratorOptions::defer_to_finish):
//  1. Every image's detected points are turned into board coordinates at the nodes of a pixel
//     lattice (calib/board_interpolation.h); a lattice node seen by a used grid is a calibrated
//     ray.
//  2. Initial calibration from the grids overlapping a reference grid (calib/central_init.h), rays
//     through the optical centre and the centroid of their grid points, central bundle adjustment.
//  3. Repeatedly the pending grid sharing the most rays with the calibrated region: its pose from
//     those rays (calib/ray_pose.h, RANSAC), its new rays, a local bundle adjustment of that pose
//     and those rays. Grids without enough shared rays wait; grids whose pose fails are rejected.
//  4. Finish: a global bundle adjustment; the pose anchor (calib/anchor_camera.h), a parametric
//     camera that fixes the poses when it fits as well as the interpolant and poses the grids
//     still pending; then the model (calib/generic_camera.h): camera frame at the optical centre
//     with z along the ray of the image centre and x along the image's u direction there
//     (docs/calibration.md, "Camera frame"), the interpolant's stiffness chosen by k-fold
//     validation over images, and its refinement on every detected point (jointly with the poses
//     when the anchor does not fit).
//
// Threads: AddImage, RemoveLastImage and Finish must be called from one thread at a time (they
// serialise on a lock); Progress and CalibratedMask may be called from any thread at any time and
// return a snapshot of the state after the last completed step, without waiting for a running one.
#ifndef RAYCAL_CALIB_CALIBRATOR_H_
#define RAYCAL_CALIB_CALIBRATOR_H_

#include <Eigen/Geometry>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "calib/board.h"
#include "calib/generic_camera.h"
#include "calib/match.h"
#include "calib/solver_options.h"
#include "calib/statistics.h"

namespace raycal {

struct CalibratorOptions {
  CameraKind kind = CameraKind::kCentral;  // kCentral, kAxial or kNonCentral
  // Lattice spacing of the calibrated rays, pixels; 0 = min(width, height) / 64, at least 2. It is
  // also the cell size of the model's validity mask.
  int ray_spacing_px = 0;
  // A pending grid needs this many lattice rays inside the calibrated region to be posed.
  int min_shared_rays = 12;
  // Fraction of its shared rays that a posed grid's RANSAC inliers must reach; otherwise the grid
  // is rejected as inconsistent with the calibration.
  double min_inlier_fraction = 0.5;
  // Global bundle adjustment after every this many added grids, or a tenth of the used grids
  // when that is more (local adjustment after each).
  int global_adjustment_every = 4;
  // The initial calibration sees at most this many grids (the one whose lattice nodes the others
  // cover most often, and grids covering a quarter of its nodes, spread over the set); the others
  // join one by one (step 3). Its cost grows with the square of its grids (every pair of
  // overlapping grids): 200 images took 0.84 GB, 1,000 exhausted the memory.
  int max_initial_grids = 24;
  // Only store images in AddImage; run the whole pipeline in Finish (batch calibration, where the
  // reference grid is chosen among all images).
  bool defer_to_finish = false;
  // Interpolant candidates, tried by k-fold validation over images: knot spacings as fractions of
  // max(width, height) (kept if at least min_knot_spacing_px and the spline has fewer control
  // points than data points / 2) and curvature penalties (calib/generic_camera.h). The lifting of
  // the spline's scale is the first of lifting_xis that is LiftingAdmissible for the observations,
  // not validated: xi = 0 (the plane, exact for pinholes) whenever the field of view allows it,
  // else xi = 2 (which straightens an equidistant fisheye's field). On the synthetic rig
  // validation preferred xi = 2 for the pinhole, at twice the true error of xi = 0.
  std::vector<double> knot_spacing_fractions = {1.0 / 3, 1.0 / 6, 1.0 / 12, 1.0 / 24, 1.0 / 48};
  double min_knot_spacing_px = 8.0;
  // A factor 10 apart, and about 3 from 1 up. With the anchor's poses validation takes the
  // stiffest offered on every real set (docs/calibration.md, step 6); of 10, 30 and 1e4 as the
  // last, 30 gave the lowest held-out error on 4 of the 5 sets of ../shared. Not 100 either: the
  // joint refinement bends the poses under so stiff a penalty where the linear fit validated it
  // (hypercata, 40 images: 1.32 degrees of ray error against 0.22 with 10).
  std::vector<double> curvature_penalties = {1e-4, 1e-3, 1e-2, 1e-1, 1.0, 3.0, 1e1, 3e1};
  std::vector<double> lifting_xis = {0.0, 2.0};
  int validation_folds = 4;
  // A final joint refinement of interpolant and poses on the detected points.
  bool refine_interpolant = true;
  // The grid poses are fixed by a parametric camera (calib/anchor_camera.h) when its RMS
  // reprojection error is at most 1 + anchor_tolerance times that of the interpolant refined on
  // the same poses; 0 never anchors. Needs refine_interpolant.
  double anchor_tolerance = 0.1;

  CentralInitOptions init;
  // Pose of added grids; its inlier angle is raised to 4 times the current RMS ray angle when
  // that is larger (the calibrated rays are only as good as the data so far).
  RayPoseOptions pose;
  BundleAdjustmentOptions ray_adjustment;     // residuals in radians (CentralResidual::kAngle)
  BundleAdjustmentOptions spline_adjustment;  // residuals in radians

  // Called with one line saying which step starts (the initial calibration, each image added, the
  // global adjustment, the interpolant's fit, the uncertainty), from the thread running it; empty:
  // silent. For the progress line of long calibrations.
  std::function<void(const std::string&)> progress;

  [[nodiscard]] bool IsValid(std::string* error) const;
};

enum class ImageState { kPending, kUsed, kRejected };

// The held-out error of CalibrationProgress is over this many of the latest grids.
inline constexpr size_t kPredictedGrids = 3;

struct CalibrationProgress {
  int images_added = 0;
  int images_used = 0;
  int images_rejected = 0;
  std::vector<ImageState> state;    // per image
  std::vector<std::string> reason;  // per image: why pending or rejected (empty when used)
  bool initialized = false;
  // What the calibrator waits for or why its last step failed; empty when all is well.
  std::string message;
  double calibrated_fraction = 0.0;  // of the image area
  int num_rays = 0;
  // RMS point-to-ray distance of the last bundle adjustment, and an estimate in pixels (the angle
  // divided by the lattice's mean angle per pixel).
  double rms_mm = 0.0;
  double rms_px = 0.0;
  // Held-out error: the RMS, over the last kPredictedGrids grids posed from the calibrated rays,
  // of each one's rays-to-points angle in its pose (the pose fitted to that image, the rays not:
  // made before the image's own rays joined), as pixels by the lattice's angle per pixel; < 0
  // until a grid has joined so (the initial calibration's grids do not count).
  double predicted_rms_px = -1.0;
  int predicted_grids = 0;
};

struct CalibrationReport {
  CalibrationStatistics statistics;
  // Per image: camera-frame pose of its board (meaningful for used images only).
  std::vector<Eigen::Isometry3d> cam_from_board;
  std::vector<ImageState> state;
  BundleAdjustmentSummary final_ray_adjustment;
  BundleAdjustmentSummary spline_adjustment;
};

class IncrementalCalibrator {
 public:
  // width x height: the image size, pixels. Options are checked in AddImage/Finish (IsValid).
  IncrementalCalibrator(const Board& board, int width, int height,
                        const CalibratorOptions& options = {});
  ~IncrementalCalibrator();
  IncrementalCalibrator(const IncrementalCalibrator&) = delete;
  IncrementalCalibrator& operator=(const IncrementalCalibrator&) = delete;

  // Adds an image's matches (detected points, Match::point_id set) and runs the next steps when it
  // can. Returns the image's index.
  int AddImage(const ImageMatches& image);
  // Removes the last added image and redoes the calibration of the others (undo at the rig).
  void RemoveLastImage();

  CalibrationProgress Progress() const;
  // Cells of cell_px x cell_px pixels, row-major (ceil(width / cell_px) per row), 1 = calibrated.
  std::vector<uint8_t> CalibratedMask(int cell_px) const;

  // Runs the remaining steps and builds the model. Returns false with a sentence in *error when
  // no model can be made: invalid options, fewer than three grids overlapping a reference, grids
  // all parallel, a failed adjustment. Unusable images do not fail it; the report says why each
  // was left out.
  [[nodiscard]] bool Finish(GenericCamera* camera, CalibrationReport* report, std::string* error);

 private:
  class Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace raycal

#endif  // RAYCAL_CALIB_CALIBRATOR_H_
