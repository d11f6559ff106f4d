// The options and summaries of calib/'s solvers, without the solvers: what CalibratorOptions and
// CalibrationReport (calib/calibrator.h) embed. The solvers that read them are internal to calib/:
// the initial central calibration (calib/central_init.h), the pose from rays (calib/ray_pose.h)
// and the bundle adjustments (calib/bundle_adjustment.h); each option is documented here.
#ifndef RAYCAL_CALIB_SOLVER_OPTIONS_H_
#define RAYCAL_CALIB_SOLVER_OPTIONS_H_

#include <cstdint>
#include <string>
#include <vector>

namespace raycal {

// InitializeCentral (calib/central_init.h).
struct CentralInitOptions {
  // Reference grid points whose pixels must also see another grid (inside its interpolated region)
  // for that grid to take part; at least 9 (the tensors have 8 degrees of freedom, two equations
  // per point, and the rest averages noise).
  int min_shared_points = 12;
  // A grid's matching tensors are rejected as degenerate when the ratio of the second smallest to
  // the largest singular value of its linear system is below this (shared points nearly collinear
  // or repeated).
  double min_tensor_conditioning = 1e-9;
  // The stacked orthonormality rows in (|O|^2, O1, O2, 1) (each grid's from its unit-norm tensors
  // in normalised board coordinates) are rank-deficient when their third singular value is below
  // this (the fourth vanishes on exact data): every grid parallel to the reference gives zero
  // rows, grids parallel to one another give proportional rows.
  double min_centre_conditioning = 1e-8;
  // Fails with "too nearly parallel" when the centre's 1-sigma uncertainty (CentralInit::
  // centre_uncertainty_m) exceeds this fraction of its distance from the reference grid. Measured
  // with bench_calib_init (docs/central-init.md, "Numbers"): sets of the synthetic rig stay below
  // 0.2 up to 1 px (hypercata, 3 to 5 grids; pinhole 0.03 at 0.3 px), board planes within 4
  // degrees of one another have a median above 0.5.
  double max_centre_uncertainty = 0.2;
  // Fails with "too nearly parallel" when the largest angle between the planes of two used grids
  // (CentralInit::largest_tilt_rad) is below this: nearly parallel boards leave a flat valley of
  // centres that fit the matches about equally well, and a covariance taken at one point of it
  // can look small (bench_calib_init's BM_NearlyParallel, docs/central-init.md).
  double min_tilt_rad = 10.0 * 3.14159265358979323846 / 180.0;
  // Polish the linear solution by non-linear least squares (Ceres) of the transfer error: for every
  // pair of used grids (k, y) and pixel of grid k's matches inside grid y, the line from the centre
  // through grid k's point, cut with grid y's plane, against grid y's interpolated point (metres on
  // grid y). The reference pose stays fixed. Exact data stay exact.
  bool polish = true;
  int polish_max_iterations = 50;
  // The polish uses at most this many points of each pair of grids (evenly spread over the pair's
  // shared points), which keeps it fast when many grids overlap (24 grids: 552 pairs); the
  // linear steps use every shared point.
  int polish_points_per_pair = 32;

  [[nodiscard]] bool IsValid(std::string* error) const;
};

// EstimatePoseFromRays (calib/ray_pose.h).
struct RayPoseOptions {
  // A ray and a point agree when the angle between the ray's direction and the direction from the
  // ray's origin to the point is below this, radians.
  double inlier_angle_rad = 2e-3;
  int max_iterations = 500;
  // Stop early once a sample free of outliers has been drawn with this probability.
  double confidence = 0.999;
  uint64_t seed = 1;
  // Fewer inliers than this fails with "no consensus".
  int min_inliers = 6;
  // Board triangles whose area is below this fraction of 4 s1 s2 (s1, s2: the board points'
  // principal standard deviations; a third of the area of a uniformly covered rectangle) are not
  // sampled: nearly collinear points make the minimal solver unstable.
  double min_sample_area_fraction = 0.01;
  // Refine the best pose on its inliers (Ceres: rotation on EigenQuaternionManifold, translation;
  // residual the sine of each ray-to-point angle), then recompute the inliers.
  bool refine = true;
  int refine_max_iterations = 50;

  [[nodiscard]] bool IsValid(std::string* error) const;
};

// AdjustCentralRays and AdjustDirectionSpline (calib/bundle_adjustment.h).
struct BundleAdjustmentOptions {
  // Robust loss: 0 = plain least squares; otherwise a Huber loss with this scale, in the
  // residual's units (metres for CentralResidual::kPointToRay, radians for kAngle, pixels for
  // the spline).
  double huber_scale = 0.0;
  int max_iterations = 50;
  // Residuals above this many times the final RMS are reported as outliers.
  double outlier_factor = 4.0;
  double function_tolerance = 1e-10;

  [[nodiscard]] bool IsValid(std::string* error) const;
};

struct BundleAdjustmentSummary {
  int iterations = 0;
  bool converged = false;
  int num_residuals = 0;
  double initial_rms = 0.0;  // residual units (see the problem)
  double final_rms = 0.0;
  // Indices into the problem's observations whose residual norm exceeds outlier_factor * final_rms.
  std::vector<int> outliers;

  std::string BriefReport() const;
};

}  // namespace raycal

#endif  // RAYCAL_CALIB_SOLVER_OPTIONS_H_
