// Multi-camera rigs: several generic cameras calibrated together from boards that two or more of
// them see at the same instant (method: docs/rig-set.md, "Rig calibration").
//
// Frames: the rig frame is the first camera's frame (cameras[0]); rig_from_camera maps a point of
// a camera's frame (calib/generic_camera.h) to the rig frame; an instant's board pose is
// rig_from_board. Metres, radians, pixels.
//
// Pipeline (CalibrateRig):
//  1. Each camera alone by the IncrementalCalibrator (calib/calibrator.h, central kind): its rays
//     and a cam_from_board per used image.
//  2. For every pair of cameras, the instants both used: camera_a_from_camera_b = cam_from_board_a
//     * cam_from_board_b^-1 per instant, robustly averaged (the medoid of the instants, then the
//     mean of those within RigCalibratorOptions' angle and distance of it).
//  3. A spanning tree from camera 0 over the pairs, the pair with most shared instants first, so
//     cameras linked only through a chain of pairs are placed. A camera no chain reaches is an
//     error naming it.
//  4. One rig_from_board per instant (from the first camera of the tree that used it).
//  5. A Ceres adjustment of every rig_from_camera but the first and every instant's pose, with
//     each camera's rays fixed: residual the point's angle off the ray of its pixel, divided by
//     the camera's radians per pixel there (a reprojection error in pixels), Huber loss. Then the
//     joint adjustment of everything: every camera's interpolant (the single camera's final
//     refinement's residuals and curvature penalty, calib/bundle_adjustment.h), the translation
//     of every rig_from_camera but the first and every instant's pose, Huber loss; the rotations
//     of rig_from_camera stay at the first adjustment's and one instant's rotation is held (each
//     interpolant absorbs a turn of its camera almost freely). The reported RMS are the first
//     adjustment's residual at the final model and poses.
//  6. Each camera's centre in the rig frame: the least-squares point of its calibrated rays
//     (LeastSquaresRayPoint, calib/ray_clustering.h) and the RMS distance of the rays from it.
//  7. The whole rig as one non-central camera (the paper's Table 5): every camera's calibrated
//     rays in the rig frame, without their camera, clustered into rays through one point each
//     (calib/ray_clustering.h); each cluster named by the camera most of its rays come from.
#ifndef RAYCAL_CALIB_RIG_CALIBRATOR_H_
#define RAYCAL_CALIB_RIG_CALIBRATOR_H_

#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "calib/board.h"
#include "calib/calibrator.h"
#include "calib/generic_camera.h"
#include "calib/match.h"
#include "calib/ray.h"
#include "calib/ray_clustering.h"

namespace raycal {

// One camera's input: its images' matches, each ImageMatches::name naming the instant (the same
// name in two cameras = the same board pose).
struct RigCameraData {
  std::string name;
  int width = 0;  // pixels
  int height = 0;
  std::vector<ImageMatches> images;
};

struct RigCalibratorOptions {
  CalibratorOptions camera;  // each camera's own calibration (central)
  // A pair's per-instant estimates of camera_a_from_camera_b join its average when within these of
  // their medoid: an angle (radians) and a distance relative to the medoid's baseline (plus
  // pair_inlier_distance_floor_m, so that cameras at nearly one place still average).
  double pair_inlier_angle_rad = 2.0 * 3.14159265358979323846 / 180.0;
  double pair_inlier_distance_fraction = 0.1;
  double pair_inlier_distance_floor_m = 0.005;
  // The joint adjustment: Huber scale of the reprojection residuals (pixels) and its iterations.
  double huber_px = 1.0;
  int max_iterations = 100;
  // Step 5's joint adjustment of the cameras' interpolants with the poses (false: the poses
  // only, each camera's rays as its own calibration left them).
  bool joint_adjustment = true;
  // Step 7: the clustering of the rig's rays (num_clusters 0: chosen from the data).
  RayClusteringOptions clustering;

  [[nodiscard]] bool IsValid(std::string* error) const;
};

struct RigCameraResult {
  std::string name;
  GenericCamera camera;      // in its own camera frame
  CalibrationReport report;  // its own calibration (per input image)
  Eigen::Isometry3d rig_from_camera = Eigen::Isometry3d::Identity();
  int num_shared_instants = 0;  // instants it used that another camera used too
  // The least-squares point of its calibrated rays in the rig frame, metres, and the RMS distance
  // of the rays from it (0 for an exactly central model).
  Eigen::Vector3d centre_in_rig = Eigen::Vector3d::Zero();
  double centre_spread_m = 0.0;
  // After the joint adjustment: reprojection RMS of its points with the rig's poses
  // (camera_from_rig * rig_from_board), over the points its model projects.
  double rig_rms_px = 0.0;
  int rig_num_points = 0;
};

struct RigInstant {
  std::string name;
  int num_cameras = 0;  // cameras that used it
  bool posed = false;   // some camera used it
  Eigen::Isometry3d rig_from_board = Eigen::Isometry3d::Identity();
};

struct RigCalibration {
  std::vector<RigCameraResult> cameras;  // in input order; cameras[0] defines the rig frame
  std::vector<RigInstant> instants;  // every image name of any camera, in order of first appearance
                                     // (camera 0's images, then new names of camera 1, ...)
  // The spanning tree: for every camera but the first, the camera it was placed from and the
  // instants the two share.
  std::vector<int> tree_parent;  // -1 for camera 0
  std::vector<int> tree_shared_instants;
  // The joint adjustment's RMS reprojection error over all cameras, pixels, before and after.
  double initial_rms_px = 0.0;
  double final_rms_px = 0.0;
  int iterations = 0;
  // Step 7: the rig's rays (every camera's ray samples in the rig frame, camera 0's first) as one
  // non-central camera, clustered; per cluster the camera that most of its rays come from and
  // the fraction of its rays that do.
  RayClustering ray_clusters;
  std::vector<int> ray_cluster_camera;
  std::vector<double> ray_cluster_purity;
};

// Calibrates the rig. False with a sentence for fewer than two cameras, duplicate or empty camera
// names, two images of one camera with the same name, invalid options, a camera whose own
// calibration fails (naming it), or a camera that shares no board with the others (naming it:
// checked first on the image names, before any calibration, then on the images the cameras'
// calibrations used).
[[nodiscard]] bool CalibrateRig(const Board& board, const std::vector<RigCameraData>& cameras,
                                const RigCalibratorOptions& options, RigCalibration* rig,
                                std::string* error);

// Held-out instants evaluated with the rig fixed (`raycal calibrate RIG_DIR --holdout N`).
struct RigHeldOut {
  std::vector<double> rms_px;   // per camera (rig order): reprojection RMS of its held-out points
  std::vector<int> num_points;  // per camera: the points of that RMS (0: none, rms_px NaN)
  int num_posed = 0;            // held-out instants that got a pose
  std::vector<std::string> not_posed;  // "instant: reason" of the others
};

// Each instant of `held_out` (cameras in rig order, as CalibrateRig's input; ImageMatches::name the
// instant) gets one rig_from_board: first from the first camera whose model poses its image alone
// (EvaluateHeldOutImage, calib/statistics.h), then refined over every camera that sees it with the
// cameras' rays and rig_from_camera fixed (step 5's residuals, no robust loss); then each camera's
// reprojection RMS over the points of the posed instants its model answers. False with a sentence
// when held_out does not have rig's cameras.
[[nodiscard]] bool EvaluateRigHeldOut(const RigCalibration& rig,
                                      const std::vector<RigCameraData>& held_out,
                                      RigHeldOut* result, std::string* error);

// The rotation and translation averages used for pairs: the chordal mean of the rotations
// (projected back onto SO(3)) and the mean translation. `poses` must not be empty.
Eigen::Isometry3d AveragePoses(const std::vector<Eigen::Isometry3d>& poses);

}  // namespace raycal

#endif  // RAYCAL_CALIB_RIG_CALIBRATOR_H_
