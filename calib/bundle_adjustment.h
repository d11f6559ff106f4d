// Bundle adjustment for the generic camera (Ramalingam, Sturm, Lodha 2005, section 2.3), with
// Ceres.
//
// Two problems:
//  * AdjustCentralRays, the paper's central bundle adjustment: the optical centre C, one direction
//    D_i per calibrated ray (2 degrees of freedom, ceres::SphereManifold<3>) and the pose of every
//    grid but the constant ones (rotation on ceres::EigenQuaternionManifold, translation; one
//    ProductManifold block per pose). Residual (CentralResidual): the paper's point-to-ray vector
//    v - (v . D) D in metres (its energy E), v = x - C for the grid point x = ref_from_board * P
//    (the default), or the chord v / |v| - D (radians for small angles). The chord is only allowed
//    with a constant centre: with a free centre and free rays it is degenerate (a far centre makes
//    every angle small).
//  * AdjustDirectionSpline, the final refinement of the model: the control points of the direction
//    interpolant (calib/generic_camera.h) and the grid poses, on every detected point. Residual:
//    the first-order reprojection error in pixels, dp = (J^T J)^-1 J^T (t - d) with d the pixel's
//    ray direction, t = normalise(cam_from_board * P) and J = dd/dpixel, plus the interpolant's
//    curvature penalty and its lifting residual s_z + xi |s| - 1 per observation (s is a direction
//    up to scale; calib/generic_camera.h), both converted from angular to pixel data by the
//    spline's mean radians per pixel, so that they weigh here as in FitDirectionSpline. In pixels,
//    so that moving every board away (which shrinks all angles) does not lower the cost. For a
//    non-central model the origin interpolant joins: t = normalise(cam_from_board * P - o) with o
//    the pixel's origin, plus the origins' curvature penalty.
//    With options.huber_scale > 0 the Huber loss is on each observation's block: its two pixel
//    residuals and its lifting residual together.
//
//  * AdjustNonCentralRays, the paper's non-central bundle adjustment (2.3.2): one line per
//    calibrated ray, origin and unit direction on ceres::LineManifold<3> (4 degrees of freedom:
//    the origin moves only across the line), and the pose of every grid but the constant ones.
//    Residual: the point-to-line vector v - (v . D) D in metres, v = x - origin for the grid point
//    x = ref_from_board * P; robust with a Huber loss when options.huber_scale > 0 (metres).
//
// Frames: poses map board to the problem's frame (`ref` for rays, `cam` for the spline), metres.
#ifndef RAYCAL_CALIB_BUNDLE_ADJUSTMENT_H_
#define RAYCAL_CALIB_BUNDLE_ADJUSTMENT_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "calib/generic_camera.h"
#include "calib/solver_options.h"

namespace ceres {
class CostFunction;
class Problem;
}  // namespace ceres

namespace raycal {

// A grid point seen by a calibrated ray.
struct RayObservation {
  int ray = 0;
  int grid = 0;
  Eigen::Vector3d x_in_board = Eigen::Vector3d::Zero();
};

enum class CentralResidual { kPointToRay, kAngle };

struct CentralRayProblem {
  CentralResidual residual = CentralResidual::kPointToRay;
  Eigen::Vector3d centre_in_ref = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> directions_in_ref;  // unit
  std::vector<Eigen::Isometry3d> ref_from_board;   // one per grid
  // Per grid: held fixed. The frame needs a constant grid, or constant rays and centre.
  std::vector<bool> grid_constant;
  // With a free centre only kPointToRay is allowed (see above).
  std::vector<bool> ray_constant;  // per ray: held fixed (local adjustment)
  bool centre_constant = false;
  std::vector<RayObservation> observations;
};

// Refines the problem in place. Grids without observations are left alone. Returns false with a
// sentence for an inconsistent problem (sizes, indices, no constant grid) or a solver failure.
[[nodiscard]] bool AdjustCentralRays(const BundleAdjustmentOptions& options,
                                     CentralRayProblem* problem, BundleAdjustmentSummary* summary,
                                     std::string* error);

struct NonCentralRayProblem {
  std::vector<Ray> lines_in_ref;                  // origin any point of the line, unit direction
  std::vector<Eigen::Isometry3d> ref_from_board;  // one per grid
  std::vector<bool> grid_constant;                // per grid: held fixed; at least one
  std::vector<bool> ray_constant;                 // per line: held fixed (local adjustment)
  std::vector<RayObservation> observations;
};

// Refines the problem in place (each line's origin then moved to its point closest to the old
// origin's projection, i.e. kept where it was along the line). Grids without observations are left
// alone. Returns false with a sentence for an inconsistent problem or a solver failure.
[[nodiscard]] bool AdjustNonCentralRays(const BundleAdjustmentOptions& options,
                                        NonCentralRayProblem* problem,
                                        BundleAdjustmentSummary* summary, std::string* error);

// A detected grid point for the spline refinement.
struct PixelObservation {
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
  int grid = 0;
  Eigen::Vector3d x_in_board = Eigen::Vector3d::Zero();
};

struct DirectionSplineProblem {
  PixelSpline directions;
  double curvature_penalty = 0.0;
  double lifting_xi = 0.0;  // the spline's scale (calib/generic_camera.h, LiftingAdmissible)
  std::vector<Eigen::Isometry3d> cam_from_board;  // one per grid
  std::vector<bool> grid_constant;                // per grid: pose held fixed
  // The grid whose rotation is held fixed (its translation stays free, so the optical centre is
  // refined): the rotation gauge. -1 when a constant grid or a constant spline fixes it.
  int reference_grid = -1;
  bool spline_constant = false;  // true: refit poses only (held-out images)
  // Non-central models: the origin interpolant (calib/generic_camera.h, the directions' layout),
  // refined with the directions, and its curvature penalty (metres, converted to pixels by the
  // spline's radians per pixel times the points' RMS distance); empty for central models. The
  // direction to a point is then taken from the pixel's origin, and a constant grid must fix the
  // frame (with free origins a grid's translation is a gauge too).
  PixelSpline origins;
  double origin_curvature_penalty = 0.0;
  std::vector<PixelObservation> observations;
};

[[nodiscard]] bool AdjustDirectionSpline(const BundleAdjustmentOptions& options,
                                         DirectionSplineProblem* problem,
                                         BundleAdjustmentSummary* summary, std::string* error);

// AdjustDirectionSpline's terms for a central interpolant, for problems built elsewhere (the rig's
// joint adjustment, calib/rig_calibrator.h), weighted as there:
//  * NewSplineReprojectionCost: one observation's block, parameter blocks cam_from_board's
//    rotation (4, Eigen quaternion coefficients) and translation (3), then the 16 control points
//    of spline.SupportAt(pixel) (control (col0 + i, row0 + j), j then i); residuals the two pixels
//    and, with lifting_weight > 0, lifting_weight (s_z + xi |s| - 1) (kLiftingWeight / the
//    spline's radians per pixel in AdjustDirectionSpline).
//  * SplineRadiansPerPixel: the spline's RMS radians per pixel over `pixels`.
//  * AddSplineCurvaturePenalty: the curvature penalty's residuals on every control point, weight
//    sqrt(curvature_penalty) / rad_per_px.
[[nodiscard]] ceres::CostFunction* NewSplineReprojectionCost(const PixelSpline& spline,
                                                             const Eigen::Vector2d& pixel,
                                                             const Eigen::Vector3d& x_in_board,
                                                             double lifting_xi,
                                                             double lifting_weight);
double SplineRadiansPerPixel(const PixelSpline& spline, const std::vector<Eigen::Vector2d>& pixels);
void AddSplineCurvaturePenalty(double curvature_penalty, double rad_per_px, PixelSpline* spline,
                               ceres::Problem* problem);

}  // namespace raycal

#endif  // RAYCAL_CALIB_BUNDLE_ADJUSTMENT_H_
