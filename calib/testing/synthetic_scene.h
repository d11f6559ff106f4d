// Synthetic scenes for calib/'s tests and benchmarks: an analytic camera, a board, a pose plan of
// the synthetic rig (calib/synthetic/synthetic_rig.h) and the views' matches with Gaussian pixel
// noise. One helper, so that every test measures against the same construction.
//
// Frames and units as in synthetic_rig.h: cam_from_board per view, metres, pixels.
#ifndef RAYCAL_CALIB_TESTING_SYNTHETIC_SCENE_H_
#define RAYCAL_CALIB_TESTING_SYNTHETIC_SCENE_H_

#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "calib/board.h"
#include "calib/match.h"
#include "calib/synthetic/analytic_camera.h"
#include "calib/synthetic/synthetic_rig.h"

namespace raycal {

// The board of most calib/ tests: 9x6 inner corners of 30 mm squares.
inline constexpr char kTestBoardSpec[] = "checkerboard:9x6:0.03";

struct SyntheticScene {
  std::unique_ptr<AnalyticCamera> camera;
  Board board;
  std::vector<SyntheticView> views;  // exact
  std::vector<ImageMatches> noisy;   // the views' matches, each pixel coordinate + N(0, noise_px^2)
};

// Makes `camera_name` (calib/synthetic/analytic_camera.h) at width_px x height_px (0 x 0: its
// default size), parses `board_spec`, makes the plan of `rig` and adds the noise (its own
// generator, seeded with noise_seed; noise_px = 0 copies the exact matches). False with a sentence
// in *error when the camera, the board or the plan cannot be made.
[[nodiscard]] bool MakeSyntheticScene(const std::string& camera_name, const std::string& board_spec,
                                      const SyntheticRigOptions& rig, double noise_px,
                                      uint64_t noise_seed, SyntheticScene* scene,
                                      std::string* error, int width_px = 0, int height_px = 0);

// Like MakeSyntheticScene, but num_images views whose board planes all lie within tilt_rad of one
// another, as when a board lies on a table and the camera moves around it (the four images of
// opencv_charuco_tutorial differ by at most 4 degrees): the board is tilted 25 degrees about the
// image's u axis, each view tilts it by up to tilt_rad / 2 more about a random axis in the image
// plane, turns it about its normal by up to 20 degrees and shifts it by up to 10% of its distance.
// The distance is the smallest (in 10% steps from one board diagonal) at which every view sees
// every point. False with a sentence in *error when the camera or the board cannot be made.
[[nodiscard]] bool MakeNearlyParallelScene(const std::string& camera_name,
                                           const std::string& board_spec, int num_images,
                                           double tilt_rad, double noise_px, uint64_t seed,
                                           SyntheticScene* scene, std::string* error);

// Renumbers the noisy matches' board points as a detector numbers the images of a camera that sees
// the board through a mirror: the mirror reverses the board, so its rows come in reverse order
// (point (col, row) becomes (col, rows - 1 - row), its board position with it).
void NumberAsMirrorReversed(SyntheticScene* scene);

// The angle of the rotation between two poses, radians.
double RotationErrorRad(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b);

}  // namespace raycal

#endif  // RAYCAL_CALIB_TESTING_SYNTHETIC_SCENE_H_
