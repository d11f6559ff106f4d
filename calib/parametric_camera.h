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

// OpenCV's distortion of the plane point m with its first num_k coefficients k, in OpenCV's order
// (k1 k2 p1 p2 k3 k4 k5 k6 s1 s2 s3 s4 tau_x tau_y; num_k 4, 5, 8, 12 or 14, the missing ones 0):
// radial (1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6), tangential (p1, p2),
// thin prism (s1 r^2 + s2 r^4, s3 r^2 + s4 r^4), then the tilted sensor's projective map of
// (tau_x, tau_y) (OpenCV's computeTiltProjectionMatrix: R = R_y(tau_y) R_x(tau_x), the point
// R (xd, yd, 1) projected back along R's z axis onto the plane z = 1).
template <typename T>
void DistortOpenCV(const T* k, int num_k, const T& mx, const T& my, T* xd, T* yd) {
  const T r2 = mx * mx + my * my;
  T radial = T(1.0) + r2 * (k[0] + r2 * (k[1] + r2 * (num_k >= 5 ? k[4] : T(0.0))));
  if (num_k >= 8) radial = radial / (T(1.0) + r2 * (k[5] + r2 * (k[6] + r2 * k[7])));
  *xd = mx * radial + T(2.0) * k[2] * mx * my + k[3] * (r2 + T(2.0) * mx * mx);
  *yd = my * radial + k[2] * (r2 + T(2.0) * my * my) + T(2.0) * k[3] * mx * my;
  if (num_k >= 12) {
    *xd += r2 * (k[8] + r2 * k[9]);
    *yd += r2 * (k[10] + r2 * k[11]);
  }
  if (num_k >= 14) {
    using std::cos;
    using std::sin;
    const T cx = cos(k[12]), sx = sin(k[12]), cy = cos(k[13]), sy = sin(k[13]);
    // R = R_y R_x with R_x = [1 0 0; 0 cx sx; 0 -sx cx], R_y = [cy 0 -sy; 0 1 0; sy 0 cy].
    const T r00 = cy, r01 = sy * sx, r02 = -sy * cx;
    const T r10 = T(0.0), r11 = cx, r12 = sx;
    const T r20 = sy, r21 = -cy * sx, r22 = cy * cx;
    // Tilt = [r22 0 -r02; 0 r22 -r12; 0 0 1] * R.
    const T x = r00 * *xd + r01 * *yd + r02, y = r10 * *xd + r11 * *yd + r12;
    const T z = r20 * *xd + r21 * *yd + r22;
    const T tx = r22 * x - r02 * z, ty = r22 * y - r12 * z;
    *xd = tx / z;
    *yd = ty / z;
  }
}

// The unified family's distortion of the plane point m (params as AnchorCamera::params: its
// k1 k2 p1 p2 k3 are OpenCV's first five).
template <typename T>
void DistortUnified(const T* p, const T& mx, const T& my, T* xd, T* yd) {
  DistortOpenCV(p + 5, 5, mx, my, xd, yd);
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
