// The parametric central cameras of calib/: the pose anchor's families (calib/anchor_camera.h,
// which fits them) and the base of the direction interpolant (calib/generic_camera.h). Implemented
// in calib/anchor_camera.cc.
//
// Families (pixels for the focal lengths and principal point, the rest dimensionless):
//  * kUnified: Mei's unified model with radial and tangential distortion (OpenCV's omnidir, plus
//    a third radial term): m = (x, y) / (z + xi |x|), m_d = m (1 + k1 r^2 + k2 r^4 + k3 r^6) +
//    tangential (p1, p2), pixel = (fx m_d.x + cx, fy m_d.y + cy). With xi = 0 it is OpenCV's
//    five-term pinhole (Brown-Conrady k1 k2 p1 p2 k3) exactly; exact for central catadioptric
//    cameras; close for fisheyes. (Without k3 the anchor misfit the synthetic Brown-Conrady
//    pinhole and its poses put raycal at 1.8 times OpenCV's ray error.)
//  * kKannalaBrandt: theta = angle off the z axis, theta_d = theta (1 + k1 theta^2 + ... +
//    k4 theta^8), pixel = (fx, fy) * theta_d * (x, y) / |(x, y)| + (cx, cy) (OpenCV's fisheye,
//    beyond 90 degrees too). Exact for equidistant and polynomial fisheyes.
// Frames: the camera's frame has z along its optical axis, metres.
#ifndef RAYCAL_CALIB_PARAMETRIC_CAMERA_H_
#define RAYCAL_CALIB_PARAMETRIC_CAMERA_H_

#include <Eigen/Core>
#include <array>
#include <string>

namespace raycal {

enum class AnchorFamily { kUnified, kKannalaBrandt };

// "unified", "kannala-brandt".
std::string AnchorFamilyName(AnchorFamily family);

struct AnchorCamera {
  AnchorFamily family = AnchorFamily::kUnified;
  // fx, fy, cx, cy, then kUnified: xi, k1, k2, p1, p2, k3; kKannalaBrandt: k1, k2, k3, k4 (the
  // last two unused, 0).
  std::array<double, 10> params{};

  // The pixel of x_in_cam (metres). False where the family has no projection (behind the unified
  // model's mirror, on the axis behind the camera).
  bool Project(const Eigen::Vector3d& x_in_cam, Eigen::Vector2d* pixel) const;
  // The unit direction of `pixel`: the distortion inverted by Newton's method, checked by
  // projecting back to within 1e-6 px. False where the family has no ray there.
  bool Unproject(const Eigen::Vector2d& pixel, Eigen::Vector3d* direction) const;
};

// "unified" -> kUnified, "kannala-brandt" -> kKannalaBrandt; false for anything else.
bool ParseAnchorFamily(const std::string& name, AnchorFamily* family);

}  // namespace raycal

#endif  // RAYCAL_CALIB_PARAMETRIC_CAMERA_H_
