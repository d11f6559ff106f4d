// The aravis: backend against a real GigE Vision peer: GigeServer (Aravis's camera simulator) in
// this process, spoken to over UDP on 127.0.0.1 inside a private network namespace.
#include "drivers/aravis/aravis_source.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <opencv2/core.hpp>
#include <thread>

#include "drivers/aravis/gige_server.h"
#include "drivers/aravis/private_network.h"

namespace raycal {
namespace {

using std::chrono::milliseconds;

std::vector<cv::Mat> RandomFrames(int count, int width, int height, int type) {
  std::vector<cv::Mat> frames;
  cv::RNG rng(42);
  for (int i = 0; i < count; ++i) {
    cv::Mat frame(height, width, type);
    rng.fill(frame, cv::RNG::UNIFORM, 0, type == CV_16UC1 ? 65536 : 256);
    frames.push_back(frame);
  }
  return frames;
}

// Index of the served frame equal to `image`, or -1.
int MatchIndex(const std::vector<cv::Mat>& frames, const cv::Mat& image) {
  for (size_t i = 0; i < frames.size(); ++i) {
    if (frames[i].size() == image.size() && frames[i].type() == image.type() &&
        cv::norm(frames[i], image, cv::NORM_INF) == 0) {
      return static_cast<int>(i);
    }
  }
  return -1;
}

class AravisSourceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    static std::string error;
    static const bool in_private_network = EnterPrivateNetwork(&error);
    if (!in_private_network) GTEST_SKIP() << "GigE Vision tests need a private network: " << error;
  }

  void Serve(std::vector<cv::Mat> frames, GigeServerOptions options = {}) {
    frames_ = frames;
    const Status status = GigeServer::Start(std::move(frames), options, &server_);
    ASSERT_TRUE(status.ok()) << status.ToString();
  }

  std::unique_ptr<FrameSource> Open(const std::string& uri = "aravis:127.0.0.1") {
    std::unique_ptr<FrameSource> source;
    const Status status = OpenFrameSource(uri, &source);
    EXPECT_TRUE(status.ok()) << status.ToString();
    return source;
  }

  // Serves `frames` and returns the source opened at `uri`, configured with `config` and started;
  // nullptr after a failure.
  std::unique_ptr<FrameSource> ServeAndStart(std::vector<cv::Mat> frames,
                                             const StreamConfig& config = {},
                                             GigeServerOptions options = Fast(),
                                             const std::string& uri = "aravis:127.0.0.1") {
    Serve(std::move(frames), options);
    std::unique_ptr<FrameSource> source = Open(uri);
    if (source == nullptr) return nullptr;
    Status status = source->Configure(config);
    if (status.ok()) status = source->Start();
    EXPECT_TRUE(status.ok()) << status.ToString();
    return status.ok() ? std::move(source) : nullptr;
  }

  static GigeServerOptions Fast() {
    GigeServerOptions options;
    options.frames_per_second = 200;
    return options;
  }

  // Receives `count` frames and checks that each is a served frame, in serving order.
  void ExpectServedInOrder(FrameSource* source, int count) {
    int previous = -1;
    for (int i = 0; i < count; ++i) {
      Frame frame;
      const Status status = source->NextFrame(&frame, milliseconds(3000));
      ASSERT_TRUE(status.ok()) << status.ToString();
      const int index = MatchIndex(frames_, frame.image);
      ASSERT_GE(index, 0) << "frame " << i << " is not one of the served frames";
      if (previous >= 0) {
        EXPECT_EQ(index, (previous + 1) % static_cast<int>(frames_.size()));
      }
      previous = index;
    }
  }

  std::vector<cv::Mat> frames_;
  std::unique_ptr<GigeServer> server_;
};

TEST_F(AravisSourceTest, Mono8FramesArrivePixelExactInOrder) {
  auto source = ServeAndStart(RandomFrames(3, 640, 480, CV_8UC1));
  ASSERT_NE(source, nullptr);
  ExpectServedInOrder(source.get(), 7);
  const SourceInfo info = source->Info();
  EXPECT_EQ(info.driver, "aravis");
  EXPECT_EQ(info.pixel_format, "Mono8");
  EXPECT_EQ(info.width, 640);
  EXPECT_EQ(info.height, 480);
  EXPECT_GE(source->Stats().completed, 7u);
  EXPECT_EQ(source->Stats().failed, 0u);
  EXPECT_TRUE(source->Stop().ok());
}

TEST_F(AravisSourceTest, Mono16FramesArrivePixelExact) {
  auto source = ServeAndStart(RandomFrames(2, 320, 240, CV_16UC1));
  ASSERT_NE(source, nullptr);
  EXPECT_EQ(source->Info().pixel_format, "Mono16");
  ExpectServedInOrder(source.get(), 4);
}

TEST_F(AravisSourceTest, ColourFramesAsRgb8AreExactAndAsBayerKeepTheirSamples) {
  StreamConfig config;
  config.pixel_format = "RGB8";
  auto source = ServeAndStart(RandomFrames(2, 160, 120, CV_8UC3), config);
  ASSERT_NE(source, nullptr);
  ExpectServedInOrder(source.get(), 3);
  ASSERT_TRUE(source->Stop().ok());

  config.pixel_format = "BayerRG8";
  ASSERT_TRUE(source->Configure(config).ok());
  EXPECT_EQ(source->Info().pixel_format, "BayerRG8");
  ASSERT_TRUE(source->Start().ok());
  Frame frame;
  ASSERT_TRUE(source->NextFrame(&frame, milliseconds(3000)).ok());
  ASSERT_EQ(frame.image.type(), CV_8UC3);
  // R G / G B: the channel sampled at each interior pixel must match one served frame exactly.
  const int channel[2][2] = {{2, 1}, {1, 0}};
  int matches = 0;
  for (const cv::Mat& served : frames_) {
    bool equal = true;
    for (int y = 1; y + 1 < served.rows && equal; ++y)
      for (int x = 1; x + 1 < served.cols && equal; ++x)
        equal = frame.image.at<cv::Vec3b>(y, x)[channel[y % 2][x % 2]] ==
                served.at<cv::Vec3b>(y, x)[channel[y % 2][x % 2]];
    matches += equal;
  }
  EXPECT_EQ(matches, 1);
}

TEST_F(AravisSourceTest, RegionIsCentredOnTheSensor) {
  StreamConfig config;
  config.width = 32;
  config.height = 24;
  auto source = ServeAndStart(RandomFrames(2, 64, 48, CV_8UC1), config);
  ASSERT_NE(source, nullptr);
  EXPECT_EQ(source->Info().width, 32);
  Frame frame;
  ASSERT_TRUE(source->NextFrame(&frame, milliseconds(3000)).ok());
  std::vector<cv::Mat> crops;
  for (const cv::Mat& served : frames_) crops.push_back(served(cv::Rect(16, 12, 32, 24)));
  EXPECT_GE(MatchIndex(crops, frame.image), 0);
}

TEST_F(AravisSourceTest, SoftwareTriggerGivesOneFramePerTrigger) {
  StreamConfig config;
  config.software_trigger = true;
  auto source = ServeAndStart(RandomFrames(3, 64, 48, CV_8UC1), config);
  ASSERT_NE(source, nullptr);
  Frame frame;
  EXPECT_EQ(source->NextFrame(&frame, milliseconds(300)).code(), StatusCode::kTimeout);
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(source->Trigger().ok());
    const Status status = source->NextFrame(&frame, milliseconds(3000));
    ASSERT_TRUE(status.ok()) << status.ToString();
    EXPECT_GE(MatchIndex(frames_, frame.image), 0);
  }
  EXPECT_EQ(source->NextFrame(&frame, milliseconds(300)).code(), StatusCode::kTimeout);
}

// The simulator's GenICam description: ExposureTimeAbs 10..10000000 us without automatic mode,
// GainRaw 0..10 with GainAuto, AcquisitionFrameRate from its 1000..10000000 us frame period,
// trigger sources Line0 and Software.
TEST_F(AravisSourceTest, ControlsAreTheCamerasFeaturesWithTheirRanges) {
  Serve(RandomFrames(2, 320, 240, CV_8UC1), Fast());
  auto source = Open();
  ASSERT_NE(source, nullptr);
  const SourceControls controls = source->Controls();
  EXPECT_EQ(controls.max_region_width, 320);
  EXPECT_EQ(controls.max_region_height, 240);
  EXPECT_NE(std::find(controls.formats.begin(), controls.formats.end(), "Mono8 320x240"),
            controls.formats.end());
  EXPECT_TRUE(controls.exposure_us.available);
  EXPECT_EQ(controls.exposure_us.min, 10.0);
  EXPECT_EQ(controls.exposure_us.max, 1e7);
  EXPECT_FALSE(controls.exposure_us.has_auto);
  EXPECT_TRUE(controls.gain_db.available);
  EXPECT_EQ(controls.gain_db.min, 0.0);
  EXPECT_EQ(controls.gain_db.max, 10.0);
  EXPECT_TRUE(controls.gain_db.has_auto);
  EXPECT_TRUE(controls.auto_exposure_lock);
  EXPECT_NEAR(controls.frames_per_second.min, 0.1, 1e-9);
  EXPECT_NEAR(controls.frames_per_second.max, 1000.0, 1e-9);
  EXPECT_TRUE(controls.software_trigger);
  EXPECT_EQ(controls.trigger_lines, std::vector<std::string>{"Line0"});

  StreamConfig config;
  config.trigger_line = "Line7";
  const Status refused = source->Configure(config);
  EXPECT_EQ(refused.code(), StatusCode::kUnsupported);
  EXPECT_NE(refused.message().find("has Line0"), std::string::npos) << refused.message();
  config.trigger_line = "Line0";
  ASSERT_TRUE(source->Configure(config).ok());
  EXPECT_EQ(source->Info().trigger, "Line0");
}

TEST_F(AravisSourceTest, LockKeepsTheGainTheAutomaticModeReached) {
  StreamConfig config;
  config.exposure_us = 5000;
  config.gain_db = -1;  // GainAuto Continuous
  auto source = ServeAndStart(RandomFrames(2, 64, 48, CV_8UC1), config);
  ASSERT_NE(source, nullptr);
  EXPECT_EQ(source->Info().exposure_mode, kExposureAuto);
  const double gain = source->Info().gain_db;
  ASSERT_TRUE(source->LockAutoExposure().ok());
  const SourceInfo locked = source->Info();
  EXPECT_EQ(locked.exposure_mode, kExposureLocked);
  EXPECT_EQ(locked.gain_db, gain);
  EXPECT_EQ(locked.exposure_us, 5000.0);
  // The camera itself says its automatic gain is off now: reopened, it reports manual.
  ASSERT_TRUE(source->Stop().ok());
  source.reset();
  auto reopened = Open();
  ASSERT_NE(reopened, nullptr);
  ASSERT_TRUE(reopened->Configure({}).ok());
  EXPECT_EQ(reopened->Info().exposure_mode, kExposureManual);
}

TEST_F(AravisSourceTest, LostPacketsGiveCountedIncompleteFramesAndNoDamagedOnes) {
  GigeServerOptions options = Fast();
  options.lost_packet_ratio = 0.002;
  auto source = ServeAndStart(RandomFrames(2, 640, 480, CV_8UC1), {}, options,
                              "aravis:127.0.0.1?packet_size=1500");
  ASSERT_NE(source, nullptr);
  int whole = 0, incomplete = 0;
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while ((incomplete < 3 || whole < 3) && std::chrono::steady_clock::now() < give_up) {
    Frame frame;
    const Status status = source->NextFrame(&frame, milliseconds(3000));
    if (status.code() == StatusCode::kIncompleteFrame) {
      ++incomplete;
    } else {
      ASSERT_TRUE(status.ok()) << status.ToString();
      EXPECT_GE(MatchIndex(frames_, frame.image), 0) << "a damaged frame was delivered as whole";
      ++whole;
    }
  }
  EXPECT_GE(incomplete, 3);
  EXPECT_GE(whole, 3);
  EXPECT_GE(source->Stats().failed, static_cast<uint64_t>(incomplete));
}

TEST_F(AravisSourceTest, VanishedCameraIsDeviceLostAndStartReopens) {
  auto source = ServeAndStart(RandomFrames(2, 64, 48, CV_8UC1));
  ASSERT_NE(source, nullptr);
  ExpectServedInOrder(source.get(), 2);
  Frame kept;
  ASSERT_TRUE(source->NextFrame(&kept, milliseconds(3000)).ok());
  const cv::Mat kept_copy = kept.image.clone();

  server_.reset();
  const auto lost_at = std::chrono::steady_clock::now();
  // Frames still in flight, then timeouts, until the loss shows; the deadline only ends a
  // source that never notices (a failure, below), far beyond the bound asserted.
  const auto give_up = lost_at + std::chrono::seconds(30);
  Status status;
  Frame frame;
  do {
    status = source->NextFrame(&frame, milliseconds(200));
  } while ((status.ok() || status.code() == StatusCode::kTimeout ||
            status.code() == StatusCode::kIncompleteFrame) &&
           std::chrono::steady_clock::now() < give_up);
  const auto detection = std::chrono::steady_clock::now() - lost_at;
  EXPECT_EQ(status.code(), StatusCode::kDeviceLost) << status.ToString();
  // A protocol bound (3 x the 3 s heartbeat timeout), not a speed test.
  EXPECT_LT(detection, std::chrono::seconds(9));
  EXPECT_EQ(source->NextFrame(&frame, milliseconds(10)).code(), StatusCode::kDeviceLost);
  EXPECT_EQ(cv::norm(kept.image, kept_copy, cv::NORM_INF), 0);

  ASSERT_TRUE(source->Stop().ok());
  Serve(frames_, Fast());
  status = source->Start();
  ASSERT_TRUE(status.ok()) << status.ToString();
  ExpectServedInOrder(source.get(), 2);
}

TEST_F(AravisSourceTest, ImpossibleRequestsAreClearErrors) {
  Serve(RandomFrames(1, 64, 48, CV_8UC1));
  auto source = Open();
  StreamConfig config;
  config.pixel_format = "YUV422_8";
  EXPECT_EQ(source->Configure(config).code(), StatusCode::kUnsupported);
  config.pixel_format.clear();
  config.width = 128;
  config.height = 96;
  const Status too_big = source->Configure(config);
  EXPECT_EQ(too_big.code(), StatusCode::kUnsupported);
  EXPECT_NE(too_big.message().find("64x48"), std::string::npos) << too_big.message();

  std::unique_ptr<FrameSource> other;
  EXPECT_EQ(OpenFrameSource("aravis:127.0.0.1?frames=3", &other).code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(OpenFrameSource("aravis:127.0.0.1?buffers=0", &other).code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(OpenFrameSource("aravis:127.0.0.2", &other).code(), StatusCode::kNotFound);
}

TEST_F(AravisSourceTest, TheServerRefusesALongSerialNumberAndABusyPort) {
  GigeServerOptions options = Fast();
  options.serial_number = std::string(kMaxSerialNumberLength + 1, 'S');
  std::unique_ptr<GigeServer> refused;
  Status status = GigeServer::Start(RandomFrames(1, 64, 48, CV_8UC1), options, &refused);
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("16 characters"), std::string::npos) << status.message();
  EXPECT_EQ(refused, nullptr);
  options.serial_number = std::string(kMaxSerialNumberLength, 'S');
  Serve(RandomFrames(1, 64, 48, CV_8UC1), options);
  auto source = Open();
  ASSERT_NE(source, nullptr);
  EXPECT_NE(source->Info().device_id.find("-" + options.serial_number), std::string::npos)
      << source->Info().device_id;

  status = GigeServer::Start(RandomFrames(1, 64, 48, CV_8UC1), Fast(), &refused);
  EXPECT_EQ(status.code(), StatusCode::kBusy);
  EXPECT_NE(status.message().find("3956"), std::string::npos) << status.message();
  EXPECT_EQ(CheckGigeServerOptions(Fast()).code(), StatusCode::kBusy);
  source.reset();
  server_.reset();
  EXPECT_TRUE(CheckGigeServerOptions(Fast()).ok());  // free again once the first is gone
}

TEST_F(AravisSourceTest, DiscoveryIsOffUnlessAskedForAndFindsTheServerWhenAsked) {
  Serve(RandomFrames(1, 64, 48, CV_8UC1));
  unsetenv("RAYCAL_GIGE_DISCOVERY");
  std::vector<DeviceInfo> devices;
  EXPECT_EQ(ListAravisDevices(&devices).code(), StatusCode::kUnsupported);
  EXPECT_TRUE(devices.empty());
  // Safe here: the broadcast stays in this test's private network.
  setenv("RAYCAL_GIGE_DISCOVERY", "1", 1);
  ASSERT_TRUE(ListAravisDevices(&devices).ok());
  unsetenv("RAYCAL_GIGE_DISCOVERY");
  ASSERT_EQ(devices.size(), 1u);
  EXPECT_EQ(devices[0].uri, "aravis:127.0.0.1");
  EXPECT_NE(std::find(devices[0].formats.begin(), devices[0].formats.end(), "Mono8 64x48"),
            devices[0].formats.end());
}

}  // namespace
}  // namespace raycal
