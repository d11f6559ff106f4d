// A projection ray: the half-line of 3D points that a pixel sees.
#ifndef RAYCAL_CALIB_RAY_H_
#define RAYCAL_CALIB_RAY_H_

#include <Eigen/Core>

namespace raycal {

struct Ray {
  // For a central camera the optical centre; otherwise, by convention, the ray's point closest
  // to the frame's origin. Metres.
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  // Unit vector pointing from the camera into the scene.
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();

  Eigen::Vector3d At(double depth_m) const { return origin + depth_m * direction; }
  // Distance from x to the ray's supporting line, metres.
  double DistanceTo(const Eigen::Vector3d& x) const {
    const Eigen::Vector3d v = x - origin;
    return (v - v.dot(direction) * direction).norm();
  }
};

}  // namespace raycal

#endif  // RAYCAL_CALIB_RAY_H_
