// Pose of a planar grid from calibrated rays (Ramalingam, Sturm, Lodha 2005, section 2.2): a
// minimal three-ray solver and RANSAC around it. Works for central and non-central rays.
//
// Frames and units: rays are in a common frame `ref` (the calibration's reference frame), origins
// in metres, unit directions. Board points are in their board frame, metres, z = 0.
// ref_from_board maps x_in_board to x_in_ref.
//
// Rays are half-lines: a point is on a ray only at positive depth along its direction. That is what
// picks the right one of the paper's reflected pairs of solutions (for a central camera the
// reflection through the centre puts every point behind the camera); no other prior is needed.
#ifndef RAYCAL_CALIB_RAY_POSE_H_
#define RAYCAL_CALIB_RAY_POSE_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "calib/ray.h"
#include "calib/solver_options.h"

namespace raycal {

// Minimal solver: the poses ref_from_board that put each of three board points on the supporting
// line of its ray: the depths l_i solve |A_i + l_i B_i - A_j - l_j B_j|^2 = d_ij^2 for the three
// pairs (a degree-8 polynomial in l_1 by elimination; at most 8 real solutions). Every real
// solution is returned, also those with negative depths (for central rays they come in pairs l,
// -l); each is refined by Newton's method on the three equations. Returns the number of poses
// written to *ref_from_board (cleared first); 0 when the points are collinear or no real solution
// exists.
int SolveThreeRayPose(const std::array<Ray, 3>& rays_in_ref,
                      const std::array<Eigen::Vector3d, 3>& x_in_board,
                      std::vector<Eigen::Isometry3d>* ref_from_board);

// RANSAC over SolveThreeRayPose: every candidate is scored on all rays (a solution's inliers count
// only points at positive depth), the best refined on its inliers. rays_in_ref[i] sees
// x_in_board[i]. *inliers gets the indices of the final inliers (sorted). The refined pose replaces
// the RANSAC one only if it scores better. Returns false with a sentence in *error: fewer rays than
// options.min_inliers or mismatched sizes, board points (nearly) collinear, or no pose with at
// least options.min_inliers inliers ("no consensus").
[[nodiscard]] bool EstimatePoseFromRays(const std::vector<Ray>& rays_in_ref,
                                        const std::vector<Eigen::Vector3d>& x_in_board,
                                        const RayPoseOptions& options,
                                        Eigen::Isometry3d* ref_from_board,
                                        std::vector<int>* inliers, std::string* error);

}  // namespace raycal

#endif  // RAYCAL_CALIB_RAY_POSE_H_
