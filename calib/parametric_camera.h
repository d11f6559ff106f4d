// The parametric central cameras of calib/: the pose anchor's families (calib/anchor_camera.h,
// which fits them) and the base of the direction interpolant (calib/generic_camera.h). Implemented
// in calib/parametric_camera.cc (no Ceres: the model file's readers link it alone).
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
#include <cmath>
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

// The families' projection for any scalar type (Ceres' Jets in the anchor's fit, double in
// AnchorCamera::Project): params as AnchorCamera::params.
namespace parametric {

// The unified family's distortion of the plane point m (params as AnchorCamera::params).
template <typename T>
void DistortUnified(const T* p, const T& mx, const T& my, T* xd, T* yd) {
  const T r2 = mx * mx + my * my;
  const T radial = T(1.0) + r2 * (p[5] + r2 * (p[6] + r2 * p[9]));
  *xd = mx * radial + T(2.0) * p[7] * mx * my + p[8] * (r2 + T(2.0) * mx * mx);
  *yd = my * radial + p[7] * (r2 + T(2.0) * my * my) + T(2.0) * p[8] * mx * my;
}

// The Kannala-Brandt family's distorted angle theta_d(theta).
template <typename T>
T KannalaBrandtThetaD(const T* p, const T& theta) {
  const T t2 = theta * theta;
  return theta * (T(1.0) + t2 * (p[4] + t2 * (p[5] + t2 * (p[6] + t2 * p[7]))));
}

// The family's projection of x_in_cam (header comment); params as AnchorCamera::params.
template <typename T>
bool ProjectWith(AnchorFamily family, const T* p, const Eigen::Matrix<T, 3, 1>& x, T* pixel) {
  T xd, yd;
  if (family == AnchorFamily::kUnified) {
    const T norm = x.norm();
    const T den = x.z() + p[4] * norm;
    if (!(den > T(1e-9) * norm)) return false;
    DistortUnified(p, T(x.x() / den), T(x.y() / den), &xd, &yd);
  } else {
    const T r2 = x.x() * x.x() + x.y() * x.y();
    if (r2 < T(1e-24) * x.squaredNorm()) {  // on the axis: theta / r tends to 1 / z
      if (!(x.z() > T(0.0))) return false;
      xd = x.x() / x.z();
      yd = x.y() / x.z();
    } else {
      using std::atan2;
      using std::sqrt;
      const T r = sqrt(r2);
      const T theta_d = KannalaBrandtThetaD(p, T(atan2(r, x.z())));
      xd = theta_d * x.x() / r;
      yd = theta_d * x.y() / r;
    }
  }
  pixel[0] = p[0] * xd + p[2];
  pixel[1] = p[1] * yd + p[3];
  return true;
}

}  // namespace parametric

}  // namespace raycal

#endif  // RAYCAL_CALIB_PARAMETRIC_CAMERA_H_
