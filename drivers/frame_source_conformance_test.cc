// The FrameSource contract (drivers/frame_source.h, drivers/source_lifecycle.h), checked the same
// way against every backend that can run here: the replay of a folder, the V4L2 backend on the
// fake kernel device, the libcamera backend on the fake adapter, and the aravis: backend against
// a GigE Vision camera simulator (drivers/aravis/gige_server.h) on 127.0.0.1 inside a private
// network namespace. Backend-specific behaviour (formats, controls, faults) stays in each
// backend's own test.
#include <gtest/gtest.h>
#include <stdlib.h>

#include <filesystem>
#include <functional>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "drivers/frame_source.h"
#if RAYCAL_WITH_V4L2
#include "drivers/v4l2/fake_v4l2_device.h"
#include "drivers/v4l2/v4l2_source.h"
#endif
#if RAYCAL_WITH_LIBCAMERA
#include "drivers/libcamera/fake_camera_adapter.h"
#include "drivers/libcamera/libcamera_source.h"
#include "drivers/pixel_conversion.h"
#endif
#if RAYCAL_WITH_ARAVIS
#include "drivers/aravis/gige_server.h"
#include "drivers/aravis/private_network.h"
#endif

namespace raycal {
namespace {

using std::chrono::milliseconds;

// Long enough never to expire on a loaded machine while frames flow; a contract check that waits
// this long has failed.
constexpr milliseconds kWait{5000};
constexpr int kWidth = 64;
constexpr int kHeight = 48;

// Frames that differ from each other and have no two equal neighbours.
std::vector<cv::Mat> GreyFrames(int count, int type = CV_8UC1) {
  std::vector<cv::Mat> frames;
  for (int i = 0; i < count; ++i) {
    cv::Mat frame(kHeight, kWidth, CV_8UC1);
    for (int y = 0; y < kHeight; ++y)
      for (int x = 0; x < kWidth; ++x)
        frame.at<uint8_t>(y, x) = static_cast<uint8_t>(x * 7 + y * 13 + i * 29);
    if (type == CV_8UC3) cv::merge(std::vector<cv::Mat>{frame, frame, frame}, frame);
    frames.push_back(frame);
  }
  return frames;
}

// One backend with a camera (or recording) of kWidth x kHeight grey frames that never runs out.
class Backend {
 public:
  virtual ~Backend() = default;
  // Why this backend cannot run here; empty when it can.
  virtual std::string Unavailable() { return ""; }
  virtual Status Open(std::unique_ptr<FrameSource>* source) = 0;
  virtual bool HasSoftwareTrigger() const { return false; }
};

class ReplayBackend : public Backend {
 public:
  ReplayBackend() {
    std::string pattern = testing::TempDir() + "/conformance_replay.XXXXXX";
    if (::mkdtemp(pattern.data()) == nullptr) return;
    dir_ = pattern;
    const std::vector<cv::Mat> frames = GreyFrames(3);
    for (size_t i = 0; i < frames.size(); ++i)
      cv::imwrite(dir_ + "/000" + std::to_string(i) + ".png", frames[i]);
  }
  ~ReplayBackend() override {
    if (!dir_.empty()) std::filesystem::remove_all(dir_);
  }
  std::string Unavailable() override { return dir_.empty() ? "cannot make a temp folder" : ""; }
  Status Open(std::unique_ptr<FrameSource>* source) override {
    return OpenFrameSource("replay:" + dir_ + "?loop=1", source);
  }

 private:
  std::string dir_;
};

#if RAYCAL_WITH_V4L2
class V4l2Backend : public Backend {
 public:
  V4l2Backend() : device_(MakeCamera()) {}
  Status Open(std::unique_ptr<FrameSource>* source) override {
    SourceUri uri;
    if (Status status = SourceUri::Parse("v4l2:/dev/video0", &uri); !status.ok()) return status;
    return OpenV4l2Source(uri, device_, source);
  }

 private:
  static FakeV4l2Camera MakeCamera() {
    FakeV4l2Camera camera;
    camera.formats = {{V4L2_PIX_FMT_GREY, {{kWidth, kHeight}}}};
    camera.frames = GreyFrames(3);
    return camera;
  }
  FakeV4l2Device device_;
};
#endif

#if RAYCAL_WITH_LIBCAMERA
class LibcameraBackend : public Backend {
 public:
  LibcameraBackend() {
    FakeLibcamera camera;
    camera.drm_fourccs = {MakeFourcc('R', '8', ' ', ' ')};
    camera.frames = GreyFrames(3, CV_8UC3);
    system_ = std::make_shared<FakeCameraSystem>(std::vector{camera});
    system_->DeliverForever();
  }
  Status Open(std::unique_ptr<FrameSource>* source) override {
    SourceUri uri;
    if (Status status = SourceUri::Parse("libcamera:/base/fake/camera@0", &uri); !status.ok())
      return status;
    return OpenLibcameraSource(uri, system_, source);
  }

 private:
  std::shared_ptr<FakeCameraSystem> system_;
};
#endif

#if RAYCAL_WITH_ARAVIS
class AravisBackend : public Backend {
 public:
  std::string Unavailable() override {
    // Aravis sends packets: only ever inside this process's own network, entered once.
    static std::string error;
    static const bool in_private_network = EnterPrivateNetwork(&error);
    if (!in_private_network) return "GigE Vision tests need a private network: " + error;
    GigeServerOptions options;
    options.frames_per_second = 200;
    if (Status status = GigeServer::Start(GreyFrames(3), options, &server_); !status.ok())
      return "the GigE Vision simulator does not start: " + status.ToString();
    return "";
  }
  Status Open(std::unique_ptr<FrameSource>* source) override {
    return OpenFrameSource("aravis:127.0.0.1", source);
  }
  bool HasSoftwareTrigger() const override { return true; }

 private:
  std::unique_ptr<GigeServer> server_;
};
#endif

struct BackendKind {
  std::string name;
  std::function<std::unique_ptr<Backend>()> make;
};

std::vector<BackendKind> AllBackends() {
  std::vector<BackendKind> kinds = {{"replay", [] { return std::make_unique<ReplayBackend>(); }}};
#if RAYCAL_WITH_V4L2
  kinds.push_back({"v4l2", [] { return std::make_unique<V4l2Backend>(); }});
#endif
#if RAYCAL_WITH_LIBCAMERA
  kinds.push_back({"libcamera", [] { return std::make_unique<LibcameraBackend>(); }});
#endif
#if RAYCAL_WITH_ARAVIS
  kinds.push_back({"aravis", [] { return std::make_unique<AravisBackend>(); }});
#endif
  return kinds;
}

class FrameSourceConformance : public testing::TestWithParam<BackendKind> {
 protected:
  void SetUp() override {
    backend_ = GetParam().make();
    if (const std::string why = backend_->Unavailable(); !why.empty()) GTEST_SKIP() << why;
    source_ = OpenSource();
    ASSERT_NE(source_, nullptr);
  }
  // The source goes before the backend that serves it.
  void TearDown() override { source_.reset(); }

  std::unique_ptr<FrameSource> OpenSource() {
    std::unique_ptr<FrameSource> source;
    const Status status = backend_->Open(&source);
    EXPECT_TRUE(status.ok()) << status.ToString();
    return source;
  }

  // The code Trigger answers on a free-running (or unstarted) source.
  StatusCode TriggerRefusal() const {
    return backend_->HasSoftwareTrigger() ? StatusCode::kWrongState : StatusCode::kUnsupported;
  }

  std::unique_ptr<Backend> backend_;
  std::unique_ptr<FrameSource> source_;
};

TEST_P(FrameSourceConformance, CallsOutOfOrderAreWrongState) {
  Frame frame;
  EXPECT_EQ(source_->Start().code(), StatusCode::kWrongState);
  EXPECT_EQ(source_->NextFrame(&frame, milliseconds(10)).code(), StatusCode::kWrongState);
  EXPECT_EQ(source_->Stop().code(), StatusCode::kWrongState);
  EXPECT_EQ(source_->Trigger().code(), TriggerRefusal());
  ASSERT_TRUE(source_->Configure({}).ok());
  EXPECT_EQ(source_->NextFrame(&frame, milliseconds(10)).code(), StatusCode::kWrongState);
  EXPECT_EQ(source_->Stop().code(), StatusCode::kWrongState);
  ASSERT_TRUE(source_->Start().ok());
  const Status again = source_->Start();
  EXPECT_EQ(again.code(), StatusCode::kWrongState);
  EXPECT_NE(again.message().find("Stop()"), std::string::npos) << again.message();
  EXPECT_EQ(source_->Configure({}).code(), StatusCode::kWrongState);
  EXPECT_EQ(source_->Trigger().code(), TriggerRefusal());  // free-running
  ASSERT_TRUE(source_->Stop().ok());
  EXPECT_EQ(source_->Stop().code(), StatusCode::kWrongState);
  EXPECT_EQ(source_->NextFrame(&frame, milliseconds(10)).code(), StatusCode::kWrongState);
  // Start may follow Stop, with the configuration kept.
  ASSERT_TRUE(source_->Start().ok());
  const Status status = source_->NextFrame(&frame, kWait);
  EXPECT_TRUE(status.ok()) << status.ToString();
  EXPECT_TRUE(source_->Stop().ok());
}

TEST_P(FrameSourceConformance, ARefusedConfigureLeavesTheSourceUnconfigured) {
  ASSERT_TRUE(source_->Configure({}).ok());
  StreamConfig impossible;
  impossible.width = 100000;
  impossible.height = 100000;
  const Status refused = source_->Configure(impossible);
  EXPECT_FALSE(refused.ok());
  EXPECT_NE(refused.code(), StatusCode::kWrongState) << refused.ToString();
  const Status start = source_->Start();
  EXPECT_EQ(start.code(), StatusCode::kWrongState) << start.ToString();
  ASSERT_TRUE(source_->Configure({}).ok());
  ASSERT_TRUE(source_->Start().ok());
  Frame frame;
  const Status status = source_->NextFrame(&frame, kWait);
  EXPECT_TRUE(status.ok()) << status.ToString();
  EXPECT_EQ(frame.image.size(), cv::Size(kWidth, kHeight));
}

// Every backend refuses a hardware trigger input its controls do not list, and locks an exposure
// only while streaming, or not at all.
TEST_P(FrameSourceConformance, ControlsTriggerLinesAndTheExposureLockFollowTheRules) {
  const SourceControls controls = source_->Controls();
  StreamConfig config;
  config.trigger_line = "NoSuchLine";
  const Status refused = source_->Configure(config);
  EXPECT_EQ(refused.code(), StatusCode::kUnsupported) << refused.ToString();
  EXPECT_NE(refused.message().find("'NoSuchLine'"), std::string::npos) << refused.message();
  const StatusCode unstarted_lock = source_->LockAutoExposure().code();
  EXPECT_EQ(unstarted_lock,
            controls.auto_exposure_lock ? StatusCode::kWrongState : StatusCode::kUnsupported);
  ASSERT_TRUE(source_->Configure({}).ok());
  EXPECT_EQ(source_->Info().trigger, "");
}

TEST_P(FrameSourceConformance, SoftwareTriggerGivesFramesOrIsRefusedAtConfigure) {
  StreamConfig triggered;
  triggered.software_trigger = true;
  if (!backend_->HasSoftwareTrigger()) {
    EXPECT_EQ(source_->Configure(triggered).code(), StatusCode::kUnsupported);
    EXPECT_EQ(source_->Start().code(), StatusCode::kWrongState);
    ASSERT_TRUE(source_->Configure({}).ok());  // the refusal left the source usable
    EXPECT_TRUE(source_->Start().ok());
    return;
  }
  ASSERT_TRUE(source_->Configure(triggered).ok());
  EXPECT_EQ(source_->Trigger().code(), StatusCode::kWrongState);  // before Start
  ASSERT_TRUE(source_->Start().ok());
  for (int i = 0; i < 2; ++i) {
    ASSERT_TRUE(source_->Trigger().ok());
    Frame frame;
    const Status status = source_->NextFrame(&frame, kWait);
    ASSERT_TRUE(status.ok()) << status.ToString();
  }
}

TEST_P(FrameSourceConformance, DeliversOwnedFramesOfItsSizeInOrder) {
  ASSERT_TRUE(source_->Configure({}).ok());
  const SourceInfo info = source_->Info();
  EXPECT_EQ(info.driver, GetParam().name);
  EXPECT_EQ(info.width, kWidth);
  EXPECT_EQ(info.height, kHeight);
  EXPECT_FALSE(info.pixel_format.empty());
  EXPECT_EQ(info.uri.rfind(GetParam().name + ":", 0), 0u) << info.uri;
  ASSERT_TRUE(source_->Start().ok());
  Frame first;
  ASSERT_TRUE(source_->NextFrame(&first, kWait).ok());
  const cv::Mat first_pixels = first.image.clone();
  uint64_t sequence = first.sequence;
  int64_t timestamp = first.timestamp_ns;
  constexpr int kFrames = 5;
  for (int i = 1; i < kFrames; ++i) {
    Frame frame;
    const Status status = source_->NextFrame(&frame, kWait);
    ASSERT_TRUE(status.ok()) << "frame " << i << ": " << status.ToString();
    EXPECT_EQ(frame.image.type(), CV_8UC1);
    EXPECT_EQ(frame.image.size(), cv::Size(kWidth, kHeight));
    EXPECT_GT(frame.sequence, sequence) << "frame " << i;
    EXPECT_GE(frame.timestamp_ns, timestamp) << "frame " << i;
    sequence = frame.sequence;
    timestamp = frame.timestamp_ns;
  }
  EXPECT_GE(source_->Stats().completed, static_cast<uint64_t>(kFrames));
  ASSERT_TRUE(source_->Stop().ok());
  // The source never writes into a frame it has handed out.
  EXPECT_EQ(cv::norm(first.image, first_pixels, cv::NORM_INF), 0.0);
}

TEST_P(FrameSourceConformance, ReconfiguresWhenStoppedAndStreamsAgain) {
  ASSERT_TRUE(source_->Configure({}).ok());
  for (int round = 0; round < 2; ++round) {
    ASSERT_TRUE(source_->Start().ok()) << "round " << round;
    Frame frame;
    const Status status = source_->NextFrame(&frame, kWait);
    ASSERT_TRUE(status.ok()) << "round " << round << ": " << status.ToString();
    ASSERT_TRUE(source_->Stop().ok());
    StreamConfig same_size;
    same_size.width = kWidth;
    same_size.height = kHeight;
    ASSERT_TRUE(source_->Configure(same_size).ok());
  }
}

TEST_P(FrameSourceConformance, DestroyingAStreamingSourceReleasesTheCamera) {
  ASSERT_TRUE(source_->Configure({}).ok());
  ASSERT_TRUE(source_->Start().ok());
  Frame frame;
  ASSERT_TRUE(source_->NextFrame(&frame, kWait).ok());
  source_.reset();  // without Stop
  source_ = OpenSource();
  ASSERT_NE(source_, nullptr);
  ASSERT_TRUE(source_->Configure({}).ok());
  ASSERT_TRUE(source_->Start().ok());
  const Status status = source_->NextFrame(&frame, kWait);
  EXPECT_TRUE(status.ok()) << status.ToString();
}

INSTANTIATE_TEST_SUITE_P(EveryBackend, FrameSourceConformance, testing::ValuesIn(AllBackends()),
                         [](const testing::TestParamInfo<BackendKind>& info) {
                           return info.param.name;
                         });

}  // namespace
}  // namespace raycal
