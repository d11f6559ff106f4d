// Test scenes for the capture session: a checkerboard seen by an ideal pinhole camera at known
// poses, rendered by a homography warp, with the exact pixel of every board point. Small and
// exact on purpose (the session tests need known answers, not a camera zoo: acquire/render and
// `raycal render` make those). And rendered recordings of any synthetic camera (held poses, moving
// boards with motion blur between them) for the replay tests and benchmarks.
#ifndef RAYCAL_TESTS_CAPTURE_TEST_SCENE_H_
#define RAYCAL_TESTS_CAPTURE_TEST_SCENE_H_

#include <Eigen/Geometry>
#include <array>
#include <chrono>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "acquire/detection.h"
#include "acquire/render/renderer.h"
#include "calib/board.h"
#include "calib/synthetic/analytic_camera.h"
#include "drivers/frame_source.h"

namespace raycal::testing {

struct PinholeScene {
  Board board;
  int width = 640;
  int height = 480;
  double focal_px = 520.0;

  // The board centred at (x_m, y_m, depth_m) in the camera frame, rotated by tilt_deg about the
  // camera-frame axis (cos axis_deg, sin axis_deg, 0).
  Eigen::Isometry3d Pose(double x_m, double y_m, double depth_m, double tilt_deg = 0.0,
                         double axis_deg = 90.0) const;
  // 8-bit grey frame: grey background, the board with a one-square white margin; Gaussian blur
  // of `blur_px` on top of a light anti-aliasing blur.
  cv::Mat Render(const Eigen::Isometry3d& cam_from_board, double blur_px = 0.0) const;
  // Exact pixels of the board points inside the image.
  Detection Truth(const Eigen::Isometry3d& cam_from_board) const;
};

// A checkerboard:9x6:0.03 scene of 640x480 pixels.
PinholeScene DefaultScene();

// Twelve board poses spread over the image, the first fronto-parallel, the others tilted 20 to 40
// degrees about various axes, each overlapping earlier ones: {x_m, y_m, depth_m, tilt_deg,
// axis_deg} as PinholeScene::Pose takes them.
const std::vector<std::array<double, 5>>& VariedPoses();

// A rendered recording (acquire/render/renderer.h): a folder of frames NNNN.png and nothing else,
// so that a replay of it is a video (docs/capture.md), of a board held still at each pose for
// `held_frames` frames and moving from each pose to the next for `moving_frames` frames (0: the
// board jumps), with the motion blur of an exposure of `exposure_fraction` of the frame time
// (`blur_samples` renders averaged over it). The motion eases in and out (the board's speed goes
// as sin); rotation by slerp, translation linear.
struct RecordingOptions {
  int held_frames = 8;
  int moving_frames = 6;
  double exposure_fraction = 0.5;
  int blur_samples = 4;
  RenderOptions render;
};

// One frame of a recording: the board's pose (at mid-exposure) and the held pose it shows, -1
// while moving.
struct RecordedFrame {
  Eigen::Isometry3d cam_from_board = Eigen::Isometry3d::Identity();
  int held_pose = -1;
};

// The frames of the recording of `poses`, in order, without rendering them.
std::vector<RecordedFrame> RecordingFrames(const std::vector<Eigen::Isometry3d>& poses,
                                           const RecordingOptions& options);

// Writes the recording of `poses` into `dir` (made; must not exist) and returns its frames in
// order (RecordingFrames). Throws std::runtime_error naming the file on a failed write.
std::vector<RecordedFrame> RenderRecording(const AnalyticCamera& camera, const Board& board,
                                           const std::vector<Eigen::Isometry3d>& poses,
                                           const RecordingOptions& options, const std::string& dir);

// Views of the synthetic rig's pose plan (calib/synthetic/synthetic_rig.h, overlapping chains) for
// `camera`: `count` board poses spread over its field of view. Throws std::runtime_error when the
// plan fails.
std::vector<Eigen::Isometry3d> PlannedPoses(const AnalyticCamera& camera, const Board& board,
                                            int count, uint64_t seed);

// A FrameSource serving the given frames in order, then kEndOfStream; `lose_after` >= 0 makes it
// answer kDeviceLost after that many frames (the camera unplugged).
class VectorSource : public FrameSource {
 public:
  explicit VectorSource(std::vector<cv::Mat> frames, int lose_after = -1)
      : frames_(std::move(frames)), lose_after_(lose_after) {}
  Status Configure(const StreamConfig&) override { return Status::Ok(); }
  Status Start() override { return Status::Ok(); }
  Status Stop() override { return Status::Ok(); }
  Status NextFrame(Frame* frame, std::chrono::milliseconds) override;
  SourceInfo Info() const override;

 private:
  std::vector<cv::Mat> frames_;
  int lose_after_;
  size_t next_ = 0;
};

// A fresh, empty temporary folder path (not created) under the test's temporary directory.
std::string TemporaryPath(const std::string& name);

}  // namespace raycal::testing

#endif  // RAYCAL_TESTS_CAPTURE_TEST_SCENE_H_
