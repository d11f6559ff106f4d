// Private to calib/'s Ceres problems: a rigid pose as one 7-double parameter block, Eigen
// quaternion coefficients (x, y, z, w) then the translation (metres), on
// ceres::EigenQuaternionManifold x R^3.
#ifndef RAYCAL_CALIB_POSE_BLOCK_H_
#define RAYCAL_CALIB_POSE_BLOCK_H_

#include <ceres/manifold.h>
#include <ceres/product_manifold.h>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace raycal {

using PoseBlock = Eigen::Matrix<double, 7, 1>;

inline PoseBlock ToBlock(const Eigen::Isometry3d& pose) {
  PoseBlock block;
  block.head<4>() = Eigen::Quaterniond(pose.linear()).normalized().coeffs();
  block.tail<3>() = pose.translation();
  return block;
}

inline Eigen::Isometry3d FromBlock(const PoseBlock& block) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = Eigen::Quaterniond(block.head<4>()).normalized().toRotationMatrix();
  pose.translation() = block.tail<3>();
  return pose;
}

// pose * x for a pose block (or a block's first 7 values).
template <typename T>
Eigen::Matrix<T, 3, 1> TransformPoint(const T* pose, const Eigen::Vector3d& x_in_board) {
  const Eigen::Map<const Eigen::Quaternion<T>> rotation(pose);
  const Eigen::Map<const Eigen::Matrix<T, 3, 1>> translation(pose + 4);
  return rotation * x_in_board.cast<T>() + translation;
}

// d(pose * x)/d(pose block), 3 x 7 (ambient: quaternion x, y, z, w, then translation). With Eigen's
// rotation of x by q = (w, u), R(q) x = x + 2 w (u × x) + 2 u × (u × x): d/dw = 2 (u × x) and
// d/du = -2 w [x]× + 2 ((u . x) I + u x^T - 2 x u^T), the expression automatic differentiation
// evaluates (the analytic Jacobians of calib/'s pose costs).
inline Eigen::Matrix<double, 3, 7> TransformPointJacobian(const double* pose,
                                                          const Eigen::Vector3d& x) {
  const Eigen::Map<const Eigen::Vector3d> u(pose);
  const double w = pose[3];
  Eigen::Matrix3d x_cross;
  x_cross << 0.0, -x.z(), x.y(), x.z(), 0.0, -x.x(), -x.y(), x.x(), 0.0;
  Eigen::Matrix<double, 3, 7> jacobian;
  jacobian.leftCols<3>() = -2.0 * w * x_cross + 2.0 * (u.dot(x) * Eigen::Matrix3d::Identity() +
                                                       u * x.transpose() - 2.0 * x * u.transpose());
  jacobian.col(3) = 2.0 * u.cross(x);
  jacobian.rightCols<3>().setIdentity();
  return jacobian;
}

// The manifold of a whole pose block; the caller owns it.
inline ceres::Manifold* NewPoseManifold() {
  return new ceres::ProductManifold<ceres::EigenQuaternionManifold, ceres::EuclideanManifold<3>>();
}

}  // namespace raycal

#endif  // RAYCAL_CALIB_POSE_BLOCK_H_
