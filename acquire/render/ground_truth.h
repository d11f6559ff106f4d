// The ground truth of rendered sets: the per-frame truth RenderCapturedSet
// (acquire/render/renderer.h) writes under a set's gt/ folder (camera.json, poses.json,
// points.json: docs/ground-truth.md), read back, and the scoring of detections against it (`raycal
// eval-detect`). gt/rays.npy is not read: it is a function of the camera, which GroundTruthCamera
// rebuilds exactly.
#ifndef RAYCAL_ACQUIRE_RENDER_GROUND_TRUTH_H_
#define RAYCAL_ACQUIRE_RENDER_GROUND_TRUTH_H_

#include <Eigen/Geometry>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "acquire/detection.h"
#include "calib/board.h"
#include "calib/synthetic/analytic_camera.h"
#include "calib/synthetic/synthetic_rig.h"

namespace raycal {

struct GroundTruthPoint {
  int id = -1;                                           // row-major board point (calib/board.h)
  Eigen::Vector2d x_in_board = Eigen::Vector2d::Zero();  // metres
  bool visible = false;                                  // some pixel sees the point
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();       // exact projection; (0, 0) if not visible
};

struct GroundTruthFrame {
  std::string file;  // the frame's file in the set, e.g. "0003.png"
  Eigen::Isometry3d cam_from_board = Eigen::Isometry3d::Identity();
  std::vector<GroundTruthPoint> points;  // every board point, in id order
};

struct GroundTruth {
  std::string camera_name;  // an AnalyticCamera name (calib/synthetic/analytic_camera.h)
  int width = 0, height = 0;
  bool central = true;
  std::vector<std::pair<std::string, double>> camera_parameters;  // as in camera.json
  std::string board_spec;
  std::vector<GroundTruthFrame> frames;  // in the order of poses.json
};

// The truth of one view as gt/points.json records it: every board point, visible where `camera`
// projects it (calib/synthetic/analytic_camera.h), with its exact pixel.
GroundTruthFrame MakeGroundTruthFrame(const AnalyticCamera& camera, const Board& board,
                                      const SyntheticView& view);

// Reads set_dir/gt/{camera,poses,points}.json. Returns false and a sentence naming the file and
// what is wrong in *error when a file is missing, not JSON, of another version, or when poses.json
// and points.json disagree on the board or the frames.
[[nodiscard]] bool ReadGroundTruth(const std::string& set_dir, GroundTruth* truth,
                                   std::string* error);

// The analytic camera the truth was rendered with: MakeAnalyticCamera(name, width, height), checked
// against camera.json's parameters (relative difference at most 1e-9). Returns nullptr and a
// sentence in *error for an unknown camera or parameters raycal's camera of that name and size
// does not have (a set written by another version or edited by hand).
std::unique_ptr<AnalyticCamera> GroundTruthCamera(const GroundTruth& truth, std::string* error);

// A detection scored against the truth of its frame.
struct DetectionScore {
  // Distance in pixels from each detected point to the exact projection of its board point, in the
  // detection's order; points whose board point no pixel sees are left out and counted in `unseen`.
  std::vector<double> errors_px;
  int unseen = 0;  // detected points the truth does not see: false detections
};

// Scores `detection` of `board` against `frame` (points of that board). Detectors may number a
// board up to the symmetries of its point lattice (acquire/detect/grid_orientation.h), so ids are
// first relabelled by the lattice map (identity, column flip, row flip, both; and their transposes
// for square grids; ChArUco: identity only) with the fewest unseen points, then the least squared
// error. Matching by id, not by the nearest projection, so a point numbered one row off shows as an
// error of one row's spacing.
DetectionScore ScoreDetection(const Board& board, const GroundTruthFrame& frame,
                              const Detection& detection);

}  // namespace raycal

#endif  // RAYCAL_ACQUIRE_RENDER_GROUND_TRUTH_H_
