#include "tests/capture_test_scene.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "calib/atomic_file.h"
#include "calib/synthetic/synthetic_rig.h"

namespace raycal::testing {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kTexturePxPerSquare = 24.0;

}  // namespace

Eigen::Isometry3d PinholeScene::Pose(double x_m, double y_m, double depth_m, double tilt_deg,
                                     double axis_deg) const {
  const double axis = axis_deg * kPi / 180.0;
  Eigen::Isometry3d cam_from_board = Eigen::Isometry3d::Identity();
  cam_from_board.linear() =
      Eigen::AngleAxisd(tilt_deg * kPi / 180.0, Eigen::Vector3d(std::cos(axis), std::sin(axis), 0))
          .matrix();
  const Eigen::Vector3d centre_in_board(board.square_m * (board.PointCols() - 1) / 2.0,
                                        board.square_m * (board.PointRows() - 1) / 2.0, 0.0);
  cam_from_board.translation() =
      Eigen::Vector3d(x_m, y_m, depth_m) - cam_from_board.linear() * centre_in_board;
  return cam_from_board;
}

cv::Mat PinholeScene::Render(const Eigen::Isometry3d& cam_from_board, double blur_px) const {
  // Texture: squares of kTexturePxPerSquare, one white square of margin around the
  // (cols + 1) x (rows + 1) squares; board point (0, 0) at texture pixel (2 s - 0.5, 2 s - 0.5).
  const int s = static_cast<int>(kTexturePxPerSquare);
  const int squares_x = board.PointCols() + 1, squares_y = board.PointRows() + 1;
  cv::Mat texture((squares_y + 2) * s, (squares_x + 2) * s, CV_8UC1, cv::Scalar(235));
  for (int y = 0; y < squares_y; ++y)
    for (int x = 0; x < squares_x; ++x)
      if ((x + y) % 2 == 0) texture(cv::Rect((x + 1) * s, (y + 1) * s, s, s)).setTo(25);
  // texture pixel -> board metres -> camera -> pixel.
  Eigen::Matrix3d board_from_texture;
  const double metres_per_px = board.square_m / s;
  board_from_texture << metres_per_px, 0, -(2 * s - 0.5) * metres_per_px, 0, metres_per_px,
      -(2 * s - 0.5) * metres_per_px, 0, 0, 1;
  Eigen::Matrix3d camera;
  camera << focal_px, 0, (width - 1) / 2.0, 0, focal_px, (height - 1) / 2.0, 0, 0, 1;
  Eigen::Matrix3d plane;
  plane.col(0) = cam_from_board.linear().col(0);
  plane.col(1) = cam_from_board.linear().col(1);
  plane.col(2) = cam_from_board.translation();
  const Eigen::Matrix3d pixel_from_texture = camera * plane * board_from_texture;
  cv::Mat h(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) h.at<double>(r, c) = pixel_from_texture(r, c);
  cv::Mat image;
  cv::warpPerspective(texture, image, h, cv::Size(width, height), cv::INTER_LINEAR,
                      cv::BORDER_CONSTANT, cv::Scalar(110));
  cv::GaussianBlur(image, image, cv::Size(0, 0), std::sqrt(0.5 * 0.5 + blur_px * blur_px));
  return image;
}

Detection PinholeScene::Truth(const Eigen::Isometry3d& cam_from_board) const {
  Detection detection;
  for (int id = 0; id < board.NumPoints(); ++id) {
    const Eigen::Vector2d x_in_board = board.PointInBoard(id);
    const Eigen::Vector3d x_in_cam =
        cam_from_board * Eigen::Vector3d(x_in_board.x(), x_in_board.y(), 0.0);
    const Eigen::Vector2d pixel(focal_px * x_in_cam.x() / x_in_cam.z() + (width - 1) / 2.0,
                                focal_px * x_in_cam.y() / x_in_cam.z() + (height - 1) / 2.0);
    if (pixel.x() >= 0 && pixel.y() >= 0 && pixel.x() <= width - 1 && pixel.y() <= height - 1)
      detection.points.push_back({id, pixel});
  }
  return detection;
}

PinholeScene DefaultScene() {
  PinholeScene scene;
  std::string error;
  if (!ParseBoardSpec("checkerboard:9x6:0.03", &scene.board, &error))
    throw std::runtime_error(error);
  return scene;
}

const std::vector<std::array<double, 5>>& VariedPoses() {
  static const std::vector<std::array<double, 5>> poses = {
      {0, 0, 0.6, 0, 90},          {0.05, 0.02, 0.6, 30, 90},    {-0.05, 0.02, 0.6, 30, 0},
      {0.06, -0.05, 0.55, 35, 45}, {-0.06, -0.05, 0.6, 25, 135}, {0.1, 0.07, 0.65, 20, 80},
      {-0.1, 0.07, 0.6, 30, 20},   {0.0, 0.1, 0.5, 40, 0},       {0.0, -0.1, 0.55, 35, 60},
      {0.14, 0.0, 0.6, 30, 90},    {-0.14, 0.0, 0.6, 30, 90},    {0.1, -0.1, 0.6, 30, 30}};
  return poses;
}

namespace {

// The pose a fraction `t` (0..1, eased) of the way from poses[a] to poses[a + 1].
Eigen::Isometry3d PoseBetween(const std::vector<Eigen::Isometry3d>& poses, size_t a, double t) {
  const double eased = 0.5 - 0.5 * std::cos(kPi * t);
  const Eigen::Quaterniond from(poses[a].linear()), to(poses[a + 1].linear());
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = from.slerp(eased, to).toRotationMatrix();
  pose.translation() = (1 - eased) * poses[a].translation() + eased * poses[a + 1].translation();
  return pose;
}

// Calls frame(held_pose, segment, t_mid) for each frame of the recording in order: held_pose >= 0
// for a held frame, else a moving frame of the segment from poses[segment] at time t_mid (0..1).
template <typename Frame>
void ForEachFrame(size_t num_poses, const RecordingOptions& options, Frame frame) {
  for (size_t a = 0; a < num_poses; ++a) {
    for (int k = 0; k < options.held_frames; ++k) frame(static_cast<int>(a), a, 0.0);
    if (a + 1 == num_poses) break;
    // Moving frame k of n spans t in [k - 0.5, k + 0.5] / (n + 1).
    for (int k = 1; k <= options.moving_frames; ++k)
      frame(-1, a, k / (options.moving_frames + 1.0));
  }
}

}  // namespace

std::vector<RecordedFrame> RecordingFrames(const std::vector<Eigen::Isometry3d>& poses,
                                           const RecordingOptions& options) {
  std::vector<RecordedFrame> frames;
  ForEachFrame(poses.size(), options, [&](int held_pose, size_t segment, double t) {
    frames.push_back({held_pose >= 0 ? poses[segment] : PoseBetween(poses, segment, t), held_pose});
  });
  return frames;
}

std::vector<RecordedFrame> RenderRecording(const AnalyticCamera& camera, const Board& board,
                                           const std::vector<Eigen::Isometry3d>& poses,
                                           const RecordingOptions& options,
                                           const std::string& dir) {
  std::string error;
  const std::unique_ptr<BoardRenderer> renderer =
      BoardRenderer::Create(camera, board, options.render, &error);
  if (!renderer) throw std::runtime_error(error);
  if (!std::filesystem::create_directories(dir))
    throw std::runtime_error("could not make the recording folder " + dir);
  int index = 0, still_of = -1;
  cv::Mat still;
  ForEachFrame(poses.size(), options, [&](int held_pose, size_t segment, double t) {
    cv::Mat image;
    if (held_pose >= 0) {
      // A held pose is one picture, its noise the same on each of its frames.
      if (held_pose != still_of) still = renderer->Render(poses[segment], index);
      still_of = held_pose;
      image = still;
    } else {
      const double span = options.exposure_fraction / (options.moving_frames + 1.0);
      cv::Mat sum = cv::Mat::zeros(camera.Height(), camera.Width(), CV_32F);
      for (int b = 0; b < options.blur_samples; ++b)
        cv::accumulate(
            renderer->Render(
                PoseBetween(poses, segment, t + span * ((b + 0.5) / options.blur_samples - 0.5)),
                index),
            sum);
      sum.convertTo(image, CV_8U, 1.0 / options.blur_samples);
    }
    char name[16];
    std::snprintf(name, sizeof(name), "/%04d.png", index++);
    std::vector<uint8_t> png;
    if (!cv::imencode(".png", image, png) ||
        !WriteFileAtomically(
            dir + name, std::string_view(reinterpret_cast<const char*>(png.data()), png.size()),
            &error))
      throw std::runtime_error(dir + name + ": " + error);
  });
  return RecordingFrames(poses, options);
}

std::vector<Eigen::Isometry3d> PlannedPoses(const AnalyticCamera& camera, const Board& board,
                                            int count, uint64_t seed) {
  SyntheticRigOptions rig;
  rig.num_images = count;
  rig.seed = seed;
  std::vector<SyntheticView> views;
  std::string error;
  if (!MakeSyntheticViews(camera, board, rig, &views, &error)) throw std::runtime_error(error);
  std::vector<Eigen::Isometry3d> poses;
  for (const SyntheticView& view : views) poses.push_back(view.cam_from_board);
  return poses;
}

Status VectorSource::NextFrame(Frame* frame, std::chrono::milliseconds) {
  if (lose_after_ >= 0 && next_ >= static_cast<size_t>(lose_after_))
    return Status(StatusCode::kDeviceLost, "test camera unplugged");
  if (next_ >= frames_.size()) return Status(StatusCode::kEndOfStream, "no more test frames");
  frame->image = frames_[next_];
  frame->sequence = next_;
  frame->timestamp_ns = static_cast<int64_t>(next_) * 33'333'333;
  ++next_;
  return Status::Ok();
}

SourceInfo VectorSource::Info() const {
  SourceInfo info;
  info.driver = "test";
  info.device_id = "vector";
  info.uri = "test:vector";
  if (!frames_.empty()) {
    info.width = frames_.front().cols;
    info.height = frames_.front().rows;
  }
  info.pixel_format = "Mono8";
  return info;
}

std::string TemporaryPath(const std::string& name) {
  const char* base = std::getenv("TMPDIR");
  const std::filesystem::path path = std::filesystem::path(base ? base : "/tmp") /
                                     ("raycal_capture_" + std::to_string(getpid()) + "_" + name);
  std::filesystem::remove_all(path);
  return path.string();
}

}  // namespace raycal::testing
