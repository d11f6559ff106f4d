// The pose anchor: a parametric central camera fitted, with every grid pose, to the detected
// points, whose only use is to fix the grid poses before the generic interpolant is fitted.
//
// Why: a generic field and the grid poses are nearly interchangeable. Where a board is seen by
// few others (overlapping chains never all overlap), moving it and bending the field under it
// changes the reprojection error very little, so the joint refinement of poses and interpolant
// lets the noise move both: on the synthetic 190-degree fisheye, starting from the true poses, it
// lowers the RMS reprojection error from 0.431 to 0.419 px and raises the ray error from 0.032 to
// 0.18 degrees. A parametric model ties all regions of the image together and fixes the poses to
// a few hundredths of a degree. The calibrator uses the anchor's poses only when the anchor fits
// the points nearly as well as the generic model does on the same poses (calib/calibrator.h), so
// a camera outside the families keeps the generic poses.
//
// Families: calib/parametric_camera.h.
// Frames: the anchor's camera frame has z along its optical axis; poses map board to that frame.
#ifndef RAYCAL_CALIB_ANCHOR_CAMERA_H_
#define RAYCAL_CALIB_ANCHOR_CAMERA_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <string>
#include <vector>

#include "calib/bundle_adjustment.h"
#include "calib/parametric_camera.h"

namespace raycal {

struct AnchorFit {
  AnchorCamera camera;
  std::vector<Eigen::Isometry3d> cam_from_board;  // per grid; anchor frame
  double rms_px = 0.0;  // RMS of the reprojection error norms over the observations
};

// Fits both families, from initial intrinsics found linearly on the directions
// cam_from_board * x_in_board (poses of an earlier calibration, camera frame with z near the
// optical axis), then all intrinsics and the poses of the observed grids by Levenberg-Marquardt;
// keeps the family with the smaller RMS. False with a sentence when no family can be fitted.
[[nodiscard]] bool FitAnchorCamera(const std::vector<PixelObservation>& observations,
                                   const std::vector<Eigen::Isometry3d>& cam_from_board,
                                   AnchorFit* fit, std::string* error);

// FitAnchorCamera without earlier poses, so without any overlap between the grids: every grid posed
// by the linear method of a radially symmetric central camera (Scaramuzza et al. 2006; the
// distortion centre searched within 8% of the image size around its centre), then both families
// fitted from those poses. `observations` name grids 0 .. num_grids - 1; *posed says which grids
// got a pose (fewer than 6 points or a degenerate grid get none; their fit->cam_from_board is the
// identity). width x height: the image size, pixels. False with a sentence when no family fits.
[[nodiscard]] bool BootstrapAnchorCamera(const std::vector<PixelObservation>& observations,
                                         int num_grids, int width, int height, AnchorFit* fit,
                                         std::vector<bool>* posed, std::string* error);

// Initial intrinsics of `family` without distortion (fx, fy, cx, cy; the unified family's xi) for
// pixels that see unit `directions` (a camera frame with z near the optical axis), by linear least
// squares on pixel = f m + c, m the family's undistorted plane point of the direction. The unified
// family's xi is *fixed_xi, or (null) the best of 0, 0.25, ..., 2 by that fit's residual. False
// when no candidate can be fitted (a direction without a projection, a focal length not positive).
[[nodiscard]] bool InitialAnchorCamera(AnchorFamily family,
                                       const std::vector<Eigen::Vector2d>& pixels,
                                       const std::vector<Eigen::Vector3d>& directions,
                                       const double* fixed_xi, AnchorCamera* camera);

// Levenberg-Marquardt on fit's intrinsics and the poses of every grid in `observations` (family
// kept; the poses of grids new to it must be set in fit->cam_from_board first). False when the
// solver fails.
bool RefineAnchorFit(const std::vector<PixelObservation>& observations, AnchorFit* fit);

}  // namespace raycal

#endif  // RAYCAL_CALIB_ANCHOR_CAMERA_H_
