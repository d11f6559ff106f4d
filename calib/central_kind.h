// Internal to calib/: the central camera kind's geometry for IncrementalCalibrator (Ramalingam,
// Sturm, Lodha 2005, sections 2.1 to 2.3; docs/calibration.md). One optical centre and a direction
// per calibrated lattice node, in the reference grid's board frame `ref`:
//  - Initialize: InitializeCentral (calib/central_init.h), each node's ray through the centre and
//    the mean direction of the grid points it sees;
//  - PoseGrid: EstimatePoseFromRays (calib/ray_pose.h, RANSAC) on the grid's calibrated rays;
//  - AdjustLocal / AdjustAll: AdjustCentralRays (calib/bundle_adjustment.h), centre held fixed;
//  - BuildModel: the pose anchor (calib/anchor_camera.h), the interpolant's stiffness by k-fold
//    validation, its refinement on every detected point, the camera frame (docs/calibration.md).
#ifndef RAYCAL_CALIB_CENTRAL_KIND_H_
#define RAYCAL_CALIB_CENTRAL_KIND_H_

#include <memory>

#include "calib/camera_kind_solver.h"

namespace raycal {

std::unique_ptr<CameraKindSolver> MakeCentralKindSolver(const CalibrationState& state);

}  // namespace raycal

#endif  // RAYCAL_CALIB_CENTRAL_KIND_H_
