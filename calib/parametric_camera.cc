#include "calib/parametric_camera.h"

#include <Eigen/LU>
#include <cmath>

namespace raycal {

using parametric::DistortUnified;
using parametric::KannalaBrandtThetaD;
using parametric::ProjectWith;

std::string AnchorFamilyName(AnchorFamily family) {
  return family == AnchorFamily::kUnified ? "unified" : "kannala-brandt";
}

bool ParseAnchorFamily(const std::string& name, AnchorFamily* family) {
  for (AnchorFamily f : {AnchorFamily::kUnified, AnchorFamily::kKannalaBrandt}) {
    if (name == AnchorFamilyName(f)) {
      *family = f;
      return true;
    }
  }
  return false;
}

bool AnchorCamera::Project(const Eigen::Vector3d& x_in_cam, Eigen::Vector2d* pixel) const {
  return ProjectWith(family, params.data(), x_in_cam, pixel->data());
}

bool AnchorCamera::Unproject(const Eigen::Vector2d& pixel, Eigen::Vector3d* direction) const {
  const double* p = params.data();
  const Eigen::Vector2d distorted((pixel.x() - p[2]) / p[0], (pixel.y() - p[3]) / p[1]);
  if (family == AnchorFamily::kKannalaBrandt) {
    const double theta_d = distorted.norm();
    double theta = theta_d;
    for (int i = 0; i < 20; ++i) {
      const double t2 = theta * theta;
      const double slope =
          1.0 + t2 * (3.0 * p[4] + t2 * (5.0 * p[5] + t2 * (7.0 * p[6] + t2 * 9.0 * p[7])));
      if (!(slope > 0.0)) return false;
      theta -= (KannalaBrandtThetaD(p, theta) - theta_d) / slope;
    }
    const Eigen::Vector2d unit =
        theta_d > 1e-12 ? Eigen::Vector2d(distorted / theta_d) : Eigen::Vector2d::Zero();
    *direction =
        Eigen::Vector3d(std::sin(theta) * unit.x(), std::sin(theta) * unit.y(), std::cos(theta));
  } else {
    // Undistort m by Newton's method on the distortion map (numeric Jacobian), then lift it onto
    // the sphere: eta = (xi + sqrt(1 + (1 - xi^2) r^2)) / (r^2 + 1), d = (eta m, eta - xi).
    auto distort = [p](const Eigen::Vector2d& m) {
      Eigen::Vector2d d;
      DistortUnified(p, m.x(), m.y(), &d.x(), &d.y());
      return d;
    };
    Eigen::Vector2d m = distorted;
    for (int i = 0; i < 20; ++i) {
      constexpr double kStep = 1e-7;
      Eigen::Matrix2d jacobian;
      for (int axis = 0; axis < 2; ++axis) {
        const Eigen::Vector2d delta = kStep * Eigen::Vector2d::Unit(axis);
        jacobian.col(axis) = (distort(m + delta) - distort(m - delta)) / (2.0 * kStep);
      }
      m -= jacobian.partialPivLu().solve(distort(m) - distorted);
    }
    const double xi = p[4];
    const double r2 = m.squaredNorm();
    const double discriminant = 1.0 + (1.0 - xi * xi) * r2;
    if (!m.allFinite() || !(discriminant >= 0.0)) return false;
    const double eta = (xi + std::sqrt(discriminant)) / (r2 + 1.0);
    *direction = Eigen::Vector3d(eta * m.x(), eta * m.y(), eta - xi).normalized();
  }
  Eigen::Vector2d back;
  return direction->allFinite() && Project(*direction, &back) && (back - pixel).norm() < 1e-6;
}

}  // namespace raycal
