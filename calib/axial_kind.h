// Internal to calib/: the axial camera kind's geometry for IncrementalCalibrator (Ramalingam,
// Sturm, Lodha 2005, section 3.3; docs/calibration.md, "Axial model"). An axial camera's rays all
// cut one line, the axis (a spherical mirror seen on its axis, two cameras on their baseline).
//
// The calibration is the non-central kind's (calib/noncentral_kind.h: its initial calibration,
// posing of further grids and line adjustments). In BuildModel two candidates are made axial and
// the one with the smaller RMS reprojection error over its grids' detected points is kept: the
// non-central model (the relaxed central start or the lines'), and a central calibration of every
// added image (axis through its centre along its z axis, t = 0; for cameras the non-central
// calibration cannot handle, a central one first of all). The axial constraint is imposed so:
//  1. the axis of the non-central candidate, the line all its rays cut (least squares): linear
//     in Plücker coordinates (a ray (d, m) and the axis (u, m_a) meet when d . m_a + m . u = 0),
//     the right singular vector of the smallest singular value, projected onto a line;
//  2. t(pixel), a scalar spline of the directions' layout: origin(pixel) = a + t(pixel) u, fitted
//     to where each ray passes closest to the axis (rays within kMinAxisAngleRad of the axis do
//     not say where);
//  3. a joint refinement of the axis (ceres::LineManifold<3>), t's control points, the direction
//     interpolant's control points and the poses of the model's grids (one held fixed: the frame)
//     on every detected point: the chord between the pixel's direction and the direction from its
//     origin to the point, in pixels (over the field's radians per pixel), Huber loss; both
//     curvature penalties the candidate's; the spline's scale held by a residual on |s|.
// The model stores the origins as 3-D points on the axis (each control point a + t_c u), so the
// origin field, project, unproject and the model file are the non-central ones unchanged.
//
// For a central camera the axis is any line through the centre (a three-dimensional null space of
// step 1); the central candidate takes its z axis and t stays nearly constant, so the axial model
// is then the central one with a little more freedom, which the model selection's held-out error
// weighs.
#ifndef RAYCAL_CALIB_AXIAL_KIND_H_
#define RAYCAL_CALIB_AXIAL_KIND_H_

#include <memory>
#include <vector>

#include "calib/camera_kind_solver.h"
#include "calib/ray.h"

namespace raycal {

std::unique_ptr<CameraKindSolver> MakeAxialKindSolver(const CalibrationState& state);

// Step 1 above: the line that `rays` cut, least squares in Plücker coordinates, as a point (the
// axis' point closest to the frame's origin) and a unit direction. False when there are fewer
// than four rays or the system is not finite.
[[nodiscard]] bool FitAxis(const std::vector<Ray>& rays, Ray* axis);

// The parameter t of the point of `axis` (unit direction) closest to `ray`, and sin^2 of the angle
// between them (0: parallel, t undefined).
double AxisParameter(const Ray& axis, const Ray& ray, double* sin2);

}  // namespace raycal

#endif  // RAYCAL_CALIB_AXIAL_KIND_H_
