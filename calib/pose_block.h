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

// The manifold of a whole pose block; the caller owns it.
inline ceres::Manifold* NewPoseManifold() {
  return new ceres::ProductManifold<ceres::EigenQuaternionManifold, ceres::EuclideanManifold<3>>();
}

}  // namespace raycal

#endif  // RAYCAL_CALIB_POSE_BLOCK_H_
