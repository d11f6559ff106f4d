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
// Families (pixels for the focal lengths and principal point, the rest dimensionless):
//  * kUnified: Mei's unified model with radial and tangential distortion (OpenCV's omnidir):
//    m = (x, y) / (z + xi |x|), m_d = m (1 + k1 r^2 + k2 r^4) + tangential (p1, p2),
//    pixel = (fx m_d.x + cx, fy m_d.y + cy). Exact for pinholes (xi = 0) and central
//    catadioptric cameras; close for fisheyes.
//  * kKannalaBrandt: theta = angle off the z axis, theta_d = theta (1 + k1 theta^2 + ... +
//    k4 theta^8), pixel = (fx, fy) * theta_d * (x, y) / |(x, y)| + (cx, cy) (OpenCV's fisheye,
//    beyond 90 degrees too). Exact for equidistant and polynomial fisheyes.
// Frames: the anchor's camera frame has z along its optical axis; poses map board to that frame.
#ifndef RAYCAL_CALIB_ANCHOR_CAMERA_H_
#define RAYCAL_CALIB_ANCHOR_CAMERA_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <string>
#include <vector>

#include "calib/bundle_adjustment.h"

namespace raycal {

enum class AnchorFamily { kUnified, kKannalaBrandt };

// "unified", "kannala-brandt".
std::string AnchorFamilyName(AnchorFamily family);

struct AnchorCamera {
  AnchorFamily family = AnchorFamily::kUnified;
  // fx, fy, cx, cy, then kUnified: xi, k1, k2, p1, p2; kKannalaBrandt: k1, k2, k3, k4, (unused).
  std::array<double, 9> params{};

  // The pixel of x_in_cam (metres). False where the family has no projection (behind the unified
  // model's mirror, on the axis behind the camera).
  bool Project(const Eigen::Vector3d& x_in_cam, Eigen::Vector2d* pixel) const;
  // The unit direction of `pixel`: the distortion inverted by Newton's method, checked by
  // projecting back to within 1e-6 px. False where the family has no ray there.
  bool Unproject(const Eigen::Vector2d& pixel, Eigen::Vector3d* direction) const;
};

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

// Levenberg-Marquardt on fit's intrinsics and the poses of every grid in `observations` (family
// kept; the poses of grids new to it must be set in fit->cam_from_board first). False when the
// solver fails.
bool RefineAnchorFit(const std::vector<PixelObservation>& observations, AnchorFit* fit);

}  // namespace raycal

#endif  // RAYCAL_CALIB_ANCHOR_CAMERA_H_
