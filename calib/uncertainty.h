// The uncertainty of a generic camera's rays: how far the direction of a pixel's ray may be off
// because the observations it was fitted to are noisy (docs/model-file.md, "Uncertainty").
//
// Method: the direction interpolant's control points c are the least-squares fit of the observed
// directions (calib/generic_camera.h, FitDirectionSpline and its refinement) with a curvature
// penalty. Linearised at the final interpolant, with the board poses held fixed, the fit is
// c = A^-1 J^T y, A = J^T J + penalty (curvature, scale gauge, ridge), J the Jacobian of the
// observations' angle residuals (radians, two per observation, tangent to the ray). Observation
// noise of sigma^2 per angle component gives Cov(c) = sigma^2 A^-1 J^T J A^-1, and the ray of a
// pixel, d = s / |s|, the 2x2 covariance G Cov(c) G^T (G: d's tangent components by c). sigma^2 is
// estimated from the residuals, sum r^2 / (2 N - p_eff), p_eff = trace(A^-1 J^T J) the fit's
// effective parameter count (Hutchinson's estimator, fixed seed). The poses' own uncertainty and
// any model error (bias) are not in it: beyond the boards the map says how well the data pin the
// interpolant, not how true its extrapolation is.
//
// Frames and units: directions in the camera frame; angles in degrees in the map; cells of the
// map laid out like ValidityMask (cell (cx, cy) covers u in [cx * cell_px - 0.5, (cx + 1) *
// cell_px - 0.5), likewise v), the uncertainty evaluated at the cell's centre (clamped into the
// image).
#ifndef RAYCAL_CALIB_UNCERTAINTY_H_
#define RAYCAL_CALIB_UNCERTAINTY_H_

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

namespace raycal {

struct GenericCamera;
struct DirectionObservation;

struct RayUncertainty {
  int cell_px = 0;  // pixels per map cell (a multiple of the validity mask's)
  int cols = 0;
  int rows = 0;
  // Per cell, row-major: the RMS angle between the ray and the true ray, degrees (square root of
  // the trace of the direction's 2x2 covariance); 180 where the interpolant has no ray.
  std::vector<double> std_deg;
  // The observed noise: the RMS angle of one observed direction about the fit (both tangent
  // components), degrees.
  double noise_deg = 0.0;
  // Per cell: 1 where the cell's centre is calibrated (the validity mask) and std_deg < noise_deg:
  // the region where the calibration knows a ray better than one observation does (like mrcal's
  // valid-intrinsics region).
  std::vector<uint8_t> region;

  bool empty() const { return std_deg.empty(); }
  // The cell holding `pixel`, or -1 outside the map.
  int CellOf(const Eigen::Vector2d& pixel) const;
  // The centre of cell (cx, cy), clamped into a width x height image.
  Eigen::Vector2d CellCentre(int cx, int cy, int width, int height) const;
  // Fraction of the cells in the region.
  double RegionFraction() const;
  // Checks sizes and values (finite, non-negative, region 0 or 1 and consistent with std_deg and
  // noise_deg) for a width x height image. False with a sentence.
  [[nodiscard]] bool IsValid(int width, int height, std::string* error) const;
};

// The map has at most this many cells: the cell is the smallest multiple of the validity mask's
// cell that keeps it so (the cost is two sparse solves per cell).
inline constexpr int kMaxUncertaintyCells = 1024;

// The uncertainty of camera's direction interpolant (central: the origins are not covered) from
// the observations it was fitted to (camera frame, the final poses). The curvature penalty is
// camera.curvature_penalty. False with a sentence when there are too few observations for a noise
// estimate (2 N must exceed the effective parameter count) or the system cannot be factorised.
[[nodiscard]] bool ComputeRayUncertainty(const std::vector<DirectionObservation>& observations,
                                         const GenericCamera& camera, RayUncertainty* uncertainty,
                                         std::string* error);

}  // namespace raycal

#endif  // RAYCAL_CALIB_UNCERTAINTY_H_
