#include "drivers/replay/video_file.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <opencv2/videoio.hpp>
#include <thread>

#include "drivers/source_lifecycle.h"

namespace raycal {
namespace {

using Clock = std::chrono::steady_clock;

class VideoReplaySource final : public LifecycleSource {
 public:
  VideoReplaySource(std::string path, double fps, bool loop, SourceInfo info)
      : LifecycleSource("the replay of '" + path + "'", /*has_software_trigger=*/false),
        path_(std::move(path)),
        fps_(fps),
        loop_(loop),
        info_(std::move(info)) {}

  SourceInfo Info() const override { return info_; }
  SourceStats Stats() const override { return stats_; }

 private:
  Status DoConfigure(const StreamConfig& config) override {
    return ConfigureReplay(info_, config, &fps_);
  }

  Status DoStart() override {
    if (!capture_.open(path_, cv::CAP_FFMPEG)) {
      return Status(StatusCode::kIoError, "cannot open the video '" + path_ + "'");
    }
    sequence_ = 0;
    stats_ = {};
    start_time_ = Clock::now();
    return Status::Ok();
  }

  Status DoNextFrame(Frame* frame, std::chrono::milliseconds timeout) override {
    if (Status waited = WaitForReplayFrame(start_time_, sequence_, fps_, timeout); !waited.ok()) {
      return waited;
    }
    cv::Mat image;
    if (!capture_.read(image) || image.empty()) {
      if (!loop_ || !capture_.set(cv::CAP_PROP_POS_FRAMES, 0) || !capture_.read(image) ||
          image.empty()) {
        return Status(StatusCode::kEndOfStream,
                      "the replay of '" + path_ + "' has delivered its last frame");
      }
    }
    // After a read, FFmpeg's position is the time of the frame just decoded.
    const double position_ms = capture_.get(cv::CAP_PROP_POS_MSEC);
    if (image.cols != info_.width || image.rows != info_.height || image.type() != CV_8UC3) {
      ++stats_.failed;
      ++sequence_;
      return Status(StatusCode::kIoError, "a frame of '" + path_ + "' is not " +
                                              std::to_string(info_.width) + "x" +
                                              std::to_string(info_.height) + " BGR8; skipped");
    }
    frame->image = std::move(image);
    frame->sequence = sequence_++;
    frame->timestamp_ns = std::llround(position_ms * 1e6);
    ++stats_.completed;
    return Status::Ok();
  }

  Status DoStop() override {
    capture_.release();
    return Status::Ok();
  }

  const std::string path_;
  double fps_;
  const bool loop_;
  const SourceInfo info_;
  cv::VideoCapture capture_;
  uint64_t sequence_ = 0;
  Clock::time_point start_time_;
  SourceStats stats_;
};

}  // namespace

bool IsVideoFileName(const std::string& path) {
  std::string extension = std::filesystem::path(path).extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return extension == ".mp4" || extension == ".avi" || extension == ".mkv" || extension == ".mov";
}

Status OpenVideoReplaySource(const SourceUri& uri, double fps, bool loop,
                             std::unique_ptr<FrameSource>* source) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(uri.path, ec)) {
    return Status(StatusCode::kNotFound,
                  "cannot replay: video '" + uri.path + "' does not exist or is not a file");
  }
  cv::VideoCapture capture;
  cv::Mat first;
  if (!capture.open(uri.path, cv::CAP_FFMPEG) || !capture.read(first) || first.empty()) {
    return Status(StatusCode::kIoError, "cannot replay '" + uri.path +
                                            "': OpenCV (FFmpeg) cannot decode its first frame");
  }
  SourceInfo info;
  info.driver = "replay";
  info.device_id = uri.path;
  info.uri = uri.ToString();
  info.width = first.cols;
  info.height = first.rows;
  info.pixel_format = "BGR8";
  *source = std::make_unique<VideoReplaySource>(uri.path, fps, loop, std::move(info));
  return Status::Ok();
}

}  // namespace raycal
