// Internal to calib/: the non-central camera kind's geometry for IncrementalCalibrator (Ramalingam,
// Sturm, Lodha 2005, sections 3.1, 3.2 and 2.3.2; docs/calibration.md). A line (origin and
// direction) per calibrated lattice node, in the reference grid's board frame `ref`; a node is
// calibrated once two used grids see it (a line needs two points):
//  - Initialize: the three candidates sharing the most nodes, InitializeNonCentral
//    (calib/noncentral_init.h); when that fails (the camera is only slightly non-central over
//    their common region, or no three grids share enough pixels) the central initial calibration
//    (calib/central_init.h) of the candidates, whose centre is then dropped (the paper's 3.2).
//    Every node seen by two used grids gets the least-squares line through its points;
//  - PoseGrid: EstimatePoseFromRays (calib/ray_pose.h, RANSAC) on the grid's calibrated lines;
//  - AdjustLocal / AdjustAll: AdjustNonCentralRays (calib/bundle_adjustment.h), Huber loss at
//    three times the last RMS point-to-line distance;
//  - BuildModel: camera frame at the point closest to all rays, z along the ray of the image
//    centre (else the mean ray), x along the image's u direction there; direction and origin
//    interpolants (calib/generic_camera.h) on the calibrated lines, their stiffness by held-out
//    validation over blocks of lattice nodes. No parametric base: the model answers only inside
//    the calibrated region.
// Ray orientation and origin: each line points away from the camera point (the point closest to
// all lines) towards its grid points, and its origin is its point closest to the camera point.
#ifndef RAYCAL_CALIB_NONCENTRAL_KIND_H_
#define RAYCAL_CALIB_NONCENTRAL_KIND_H_

#include <memory>

#include "calib/camera_kind_solver.h"

namespace raycal {

std::unique_ptr<CameraKindSolver> MakeNonCentralKindSolver(const CalibrationState& state);

}  // namespace raycal

#endif  // RAYCAL_CALIB_NONCENTRAL_KIND_H_
