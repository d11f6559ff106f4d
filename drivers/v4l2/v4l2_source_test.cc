// The V4L2 backend against the fake kernel device: formats, controls, faults and call orders.
#include "drivers/v4l2/v4l2_source.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "drivers/v4l2/fake_v4l2_device.h"

namespace raycal {
namespace {

using std::chrono::milliseconds;

constexpr milliseconds kWait{1000};

// A grey ramp that differs per frame and has no two equal neighbours.
cv::Mat GreyFrame(int width, int height, int seed) {
  cv::Mat image(height, width, CV_8UC1);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      image.at<uint8_t>(y, x) = static_cast<uint8_t>(x * 7 + y * 13 + seed * 29);
  return image;
}

// Colour blocks two pixels wide, so YUYV chroma subsampling loses nothing.
cv::Mat ColourFrame(int width, int height, int seed) {
  cv::Mat image(height, width, CV_8UC3);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const int block = x / 2;
      image.at<cv::Vec3b>(y, x) =
          cv::Vec3b(uint8_t(40 + (block * 11 + seed) % 170), uint8_t(40 + (y * 5 + seed) % 170),
                    uint8_t(40 + (block * 3 + y * 7) % 170));
    }
  return image;
}

FakeV4l2Camera Camera(uint32_t fourcc, int width, int height, std::vector<cv::Mat> frames = {}) {
  FakeV4l2Camera camera;
  camera.formats = {{fourcc, {{width, height}}}};
  camera.frames = std::move(frames);
  return camera;
}

std::unique_ptr<FrameSource> Open(FakeV4l2Device& device, const std::string& uri) {
  SourceUri parsed;
  EXPECT_TRUE(SourceUri::Parse(uri, &parsed).ok());
  std::unique_ptr<FrameSource> source;
  const Status status = OpenV4l2Source(parsed, device, &source);
  EXPECT_TRUE(status.ok()) << status.ToString();
  return source;
}

Status OpenStatus(FakeV4l2Device& device, const std::string& uri) {
  SourceUri parsed;
  EXPECT_TRUE(SourceUri::Parse(uri, &parsed).ok());
  std::unique_ptr<FrameSource> source;
  return OpenV4l2Source(parsed, device, &source);
}

void ExpectSameImage(const cv::Mat& actual, const cv::Mat& expected) {
  ASSERT_EQ(actual.type(), expected.type());
  ASSERT_EQ(actual.size(), expected.size());
  EXPECT_EQ(cv::norm(actual, expected, cv::NORM_INF), 0.0);
}

TEST(V4l2Source, GreyFramesArrivePixelExactInOrder) {
  const int width = 66, height = 50;  // rows padded to an odd pitch below
  std::vector<cv::Mat> frames = {GreyFrame(width, height, 0), GreyFrame(width, height, 1),
                                 GreyFrame(width, height, 2)};
  FakeV4l2Camera camera = Camera(V4L2_PIX_FMT_GREY, width, height, frames);
  camera.row_padding = 13;
  FakeV4l2Device device(camera);
  auto source = Open(device, "v4l2:/dev/video0");
  StreamConfig config;
  config.pixel_format = "GREY";
  config.width = width;
  config.height = height;
  ASSERT_TRUE(source->Configure(config).ok());
  ASSERT_TRUE(source->Start().ok());
  int64_t last_timestamp = 0;
  for (int i = 0; i < 7; ++i) {
    Frame frame;
    const Status status = source->NextFrame(&frame, kWait);
    ASSERT_TRUE(status.ok()) << status.ToString();
    ExpectSameImage(frame.image, frames[i % 3]);
    EXPECT_EQ(frame.sequence, static_cast<uint64_t>(i));
    EXPECT_GT(frame.timestamp_ns, last_timestamp);
    last_timestamp = frame.timestamp_ns;
  }
  EXPECT_EQ(source->Stats().completed, 7u);
  EXPECT_EQ(source->Stats().failed, 0u);
  const SourceInfo info = source->Info();
  EXPECT_EQ(info.driver, "v4l2");
  EXPECT_EQ(info.pixel_format, "GREY");
  EXPECT_EQ(info.width, width);
  EXPECT_EQ(info.uri, "v4l2:/dev/video0");
  ASSERT_TRUE(source->Stop().ok());
  EXPECT_EQ(device.MappedBufferCount(), 0);
  source.reset();
  EXPECT_EQ(device.OpenFileCount(), 0);
}

TEST(V4l2Source, ReplaysAFolderOfImages) {
  const std::filesystem::path folder =
      std::filesystem::temp_directory_path() / ("raycal_v4l2_replay_" + std::to_string(getpid()));
  std::filesystem::create_directories(folder);
  std::vector<cv::Mat> frames;
  for (int i = 0; i < 3; ++i) {
    frames.push_back(GreyFrame(80, 60, 10 + i));
    ASSERT_TRUE(
        cv::imwrite((folder / ("000" + std::to_string(i) + ".png")).string(), frames.back()));
  }
  const std::vector<cv::Mat> loaded = LoadFakeFrames(folder.string());
  std::filesystem::remove_all(folder);
  ASSERT_EQ(loaded.size(), 3u);
  FakeV4l2Device device(Camera(V4L2_PIX_FMT_GREY, 80, 60, loaded));
  auto source = Open(device, "v4l2:/dev/video0");
  ASSERT_TRUE(source->Configure({}).ok());
  ASSERT_TRUE(source->Start().ok());
  for (int i = 0; i < 3; ++i) {
    Frame frame;
    ASSERT_TRUE(source->NextFrame(&frame, kWait).ok());
    ExpectSameImage(frame.image, frames[i]);
  }
}

TEST(V4l2Source, YuyvMonoIsTheLumaTheCameraSent) {
  FakeV4l2Device device(Camera(V4L2_PIX_FMT_YUYV, 64, 48, {ColourFrame(64, 48, 3)}));
  auto source = Open(device, "v4l2:/dev/video0");
  ASSERT_TRUE(source->Configure({}).ok());
  ASSERT_TRUE(source->Start().ok());
  Frame frame;
  ASSERT_TRUE(source->NextFrame(&frame, kWait).ok());
  ASSERT_EQ(frame.image.type(), CV_8UC1);
  const std::vector<uint8_t>& yuyv = device.LastFrameBytes();
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 64; ++x)
      ASSERT_EQ(frame.image.at<uint8_t>(y, x), yuyv[y * 128 + 2 * x]) << x << "," << y;
}

TEST(V4l2Source, YuyvBgrRecoversTheSceneColours) {
  const cv::Mat scene = ColourFrame(64, 48, 5);
  FakeV4l2Device device(Camera(V4L2_PIX_FMT_YUYV, 64, 48, {scene}));
  auto source = Open(device, "v4l2:/dev/video0?output=bgr");
  ASSERT_TRUE(source->Configure({}).ok());
  ASSERT_TRUE(source->Start().ok());
  Frame frame;
  ASSERT_TRUE(source->NextFrame(&frame, kWait).ok());
  ASSERT_EQ(frame.image.type(), CV_8UC3);
  // BT.601 limited range quantises to about 1.2 levels per step; rounding twice costs up to 3.
  EXPECT_LE(cv::norm(frame.image, scene, cv::NORM_INF), 3.0);
}

TEST(V4l2Source, Rgb24BecomesBgrExactly) {
  const cv::Mat scene = ColourFrame(32, 24, 1);
  FakeV4l2Device device(Camera(V4L2_PIX_FMT_RGB24, 32, 24, {scene}));
  auto source = Open(device, "v4l2:/dev/video0?output=bgr");
  ASSERT_TRUE(source->Configure({}).ok());
  ASSERT_TRUE(source->Start().ok());
  Frame frame;
  ASSERT_TRUE(source->NextFrame(&frame, kWait).ok());
  ExpectSameImage(frame.image, scene);
}

TEST(V4l2Source, MjpegIsDecodedAndADamagedFrameIsCounted) {
  const cv::Mat scene = GreyFrame(64, 48, 0);
  FakeV4l2Device device(Camera(V4L2_PIX_FMT_MJPEG, 64, 48, {scene}));
  auto source = Open(device, "v4l2:/dev/video0");
  ASSERT_TRUE(source->Configure({}).ok());
  EXPECT_EQ(source->Info().pixel_format, "MJPG");
  ASSERT_TRUE(source->Start().ok());
  Frame frame;
  ASSERT_TRUE(source->NextFrame(&frame, kWait).ok());
  ASSERT_EQ(frame.image.type(), CV_8UC1);
  EXPECT_LT(cv::norm(frame.image, scene, cv::NORM_L1) / scene.total(), 4.0);

  device.TruncateNextFrame();
  EXPECT_EQ(source->NextFrame(&frame, kWait).code(), StatusCode::kIncompleteFrame);
  ASSERT_TRUE(source->NextFrame(&frame, kWait).ok());  // the stream goes on
  EXPECT_EQ(source->Stats().completed, 2u);
  EXPECT_EQ(source->Stats().failed, 1u);
}

TEST(V4l2Source, LostAndDamagedFramesAreCounted) {
  FakeV4l2Device device(Camera(V4L2_PIX_FMT_GREY, 16, 16));
  auto source = Open(device, "v4l2:/dev/video0");
  ASSERT_TRUE(source->Configure({}).ok());
  ASSERT_TRUE(source->Start().ok());
  Frame frame;
  ASSERT_TRUE(source->NextFrame(&frame, kWait).ok());
  device.DropFrames(3);
  ASSERT_TRUE(source->NextFrame(&frame, kWait).ok());
  EXPECT_EQ(frame.sequence, 4u);
  device.FlagNextFrameError();
  EXPECT_EQ(source->NextFrame(&frame, kWait).code(), StatusCode::kIncompleteFrame);
  EXPECT_EQ(source->Stats().failed, 4u);
  EXPECT_EQ(source->Stats().completed, 2u);
}

TEST(V4l2Source, NoFrameWithinTheTimeoutIsATimeout) {
  FakeV4l2Device device(Camera(V4L2_PIX_FMT_GREY, 16, 16));
  auto source = Open(device, "v4l2:/dev/video0");
  ASSERT_TRUE(source->Configure({}).ok());
  ASSERT_TRUE(source->Start().ok());
  device.Stall(true);
  Frame frame;
  const Status status = source->NextFrame(&frame, milliseconds(20));
  EXPECT_EQ(status.code(), StatusCode::kTimeout);
  EXPECT_NE(status.message().find("20 ms"), std::string::npos);
  device.Stall(false);
  EXPECT_TRUE(source->NextFrame(&frame, kWait).ok());
}

class V4l2Removal : public ::testing::TestWithParam<bool> {};

TEST_P(V4l2Removal, UnpluggedMidStreamIsDeviceLostAndStartReopens) {
  FakeV4l2Device device(Camera(V4L2_PIX_FMT_GREY, 16, 16));
  auto source = Open(device, "v4l2:/dev/video0");
  ASSERT_TRUE(source->Configure({}).ok());
  ASSERT_TRUE(source->Start().ok());
  Frame frame;
  ASSERT_TRUE(source->NextFrame(&frame, kWait).ok());
  device.Unplug(0, /*poll_still_readable=*/GetParam());  // true: shows at DQBUF as ENODEV
  const Status lost = source->NextFrame(&frame, kWait);
  EXPECT_EQ(lost.code(), StatusCode::kDeviceLost) << lost.ToString();
  EXPECT_NE(lost.message().find("/dev/video0"), std::string::npos);
  EXPECT_EQ(source->NextFrame(&frame, kWait).code(), StatusCode::kDeviceLost);
  EXPECT_TRUE(source->Stop().ok());
  EXPECT_EQ(device.MappedBufferCount(), 0);
  EXPECT_EQ(source->Start().code(), StatusCode::kNotFound);  // still unplugged

  device.Replug();
  ASSERT_TRUE(source->Start().ok());
  EXPECT_TRUE(source->NextFrame(&frame, kWait).ok());
  EXPECT_EQ(frame.sequence, 0u);
}

INSTANTIATE_TEST_SUITE_P(PollErrorOrDqbufEnodev, V4l2Removal, ::testing::Bool());

TEST(V4l2Source, ASecondUserOfAStreamingCameraIsBusy) {
  FakeV4l2Device device(Camera(V4L2_PIX_FMT_GREY, 16, 16));
  auto first = Open(device, "v4l2:/dev/video0");
  ASSERT_TRUE(first->Configure({}).ok());
  ASSERT_TRUE(first->Start().ok());
  auto second = Open(device, "v4l2:/dev/video0");
  const Status status = second->Configure({});
  EXPECT_EQ(status.code(), StatusCode::kBusy) << status.ToString();
  Frame frame;
  EXPECT_TRUE(first->NextFrame(&frame, kWait).ok());
}

TEST(V4l2Source, ChoosesALosslessFormatAndRefusesWhatTheDeviceLacks) {
  FakeV4l2Camera camera;
  camera.formats = {{V4L2_PIX_FMT_MJPEG, {{640, 480}}},
                    {V4L2_PIX_FMT_YUYV, {{640, 480}, {320, 240}}},
                    {V4L2_PIX_FMT_H264, {{640, 480}}}};
  FakeV4l2Device device(camera);
  auto source = Open(device, "v4l2:/dev/video0");
  ASSERT_TRUE(source->Configure({}).ok());
  EXPECT_EQ(source->Info().pixel_format, "YUYV");

  StreamConfig config;
  config.pixel_format = "GREY";
  Status status = source->Configure(config);
  EXPECT_EQ(status.code(), StatusCode::kUnsupported);
  EXPECT_NE(status.message().find("MJPG, YUYV, H264"), std::string::npos) << status.message();

  config.pixel_format = "H264";
  EXPECT_EQ(source->Configure(config).code(), StatusCode::kUnsupported);

  config.pixel_format = "YUYV";
  config.width = 800;
  config.height = 600;
  status = source->Configure(config);
  EXPECT_EQ(status.code(), StatusCode::kUnsupported);
  EXPECT_NE(status.message().find("nearest is YUYV at 640x480"), std::string::npos)
      << status.message();

  config.width = 320;
  config.height = 240;
  ASSERT_TRUE(source->Configure(config).ok());
  EXPECT_EQ(source->Info().width, 320);
  config.software_trigger = true;
  EXPECT_EQ(source->Configure(config).code(), StatusCode::kUnsupported);
}

TEST(V4l2Source, ExposureGainAndFrameRateReachTheControls) {
  FakeV4l2Device device(Camera(V4L2_PIX_FMT_GREY, 16, 16));
  auto source = Open(device, "v4l2:/dev/video0?gain=100");
  StreamConfig config;
  config.exposure_us = 5000;
  config.frames_per_second = 15;
  ASSERT_TRUE(source->Configure(config).ok());
  EXPECT_EQ(device.ControlValue(V4L2_CID_EXPOSURE_AUTO), V4L2_EXPOSURE_MANUAL);
  EXPECT_EQ(device.ControlValue(V4L2_CID_EXPOSURE_ABSOLUTE), 50);  // 100 us units
  EXPECT_EQ(device.ControlValue(V4L2_CID_AUTOGAIN), 0);
  EXPECT_EQ(device.ControlValue(V4L2_CID_GAIN), 100);
  EXPECT_EQ(device.ConfiguredFramesPerSecond(), 15u);
  EXPECT_EQ(source->Info().exposure_us, 5000.0);

  auto automatic = Open(device, "v4l2:/dev/video0");
  config = {};
  config.exposure_us = -1;  // the fake, like UVC, has aperture priority and no full auto
  config.gain_db = -1;
  ASSERT_TRUE(automatic->Configure(config).ok());
  EXPECT_EQ(device.ControlValue(V4L2_CID_EXPOSURE_AUTO), V4L2_EXPOSURE_APERTURE_PRIORITY);
  EXPECT_EQ(device.ControlValue(V4L2_CID_AUTOGAIN), 1);

  config = {};
  config.gain_db = 6;
  Status status = automatic->Configure(config);
  EXPECT_EQ(status.code(), StatusCode::kUnsupported);
  EXPECT_NE(status.message().find("?gain=N"), std::string::npos);
  config = {};
  config.exposure_us = 2e6;  // beyond the 1 s maximum
  status = automatic->Configure(config);
  EXPECT_EQ(status.code(), StatusCode::kUnsupported);
  EXPECT_NE(status.message().find("outside the range"), std::string::npos);
}

TEST(V4l2Source, ControlsListTheDevicesRangesInMicroseconds) {
  FakeV4l2Device device(Camera(V4L2_PIX_FMT_YUYV, 32, 16));
  auto source = Open(device, "v4l2:/dev/video0");
  const SourceControls controls = source->Controls();
  ASSERT_EQ(controls.formats.size(), 1u);
  EXPECT_EQ(controls.formats[0].rfind("YUYV 32x16", 0), 0u) << controls.formats[0];
  EXPECT_TRUE(controls.frames_per_second.available);
  EXPECT_TRUE(controls.exposure_us.available);
  EXPECT_EQ(controls.exposure_us.min, 100.0);  // the fake's 1..10000 in 100 us units
  EXPECT_EQ(controls.exposure_us.max, 1e6);
  EXPECT_TRUE(controls.exposure_us.has_auto);
  EXPECT_TRUE(controls.auto_exposure_lock);
  EXPECT_FALSE(controls.gain_db.available);  // V4L2 gain has no unit
  EXPECT_TRUE(controls.gain_db.has_auto);
  EXPECT_FALSE(controls.software_trigger);
  EXPECT_TRUE(controls.trigger_lines.empty());
  StreamConfig config;
  config.trigger_line = "Line0";
  EXPECT_EQ(source->Configure(config).code(), StatusCode::kUnsupported);
}

TEST(V4l2Source, LockFixesTheExposureTheAutomaticModeReached) {
  FakeV4l2Device device(Camera(V4L2_PIX_FMT_GREY, 16, 16));
  auto source = Open(device, "v4l2:/dev/video0");
  StreamConfig config;
  config.exposure_us = -1;
  config.gain_db = -1;
  ASSERT_TRUE(source->Configure(config).ok());
  EXPECT_EQ(source->LockAutoExposure().code(), StatusCode::kWrongState);  // not streaming
  ASSERT_TRUE(source->Start().ok());
  EXPECT_EQ(source->Info().exposure_mode, kExposureAuto);
  device.ChangeControl(V4L2_CID_EXPOSURE_ABSOLUTE, 123);  // where the automatic mode got to
  ASSERT_TRUE(source->LockAutoExposure().ok());
  EXPECT_EQ(device.ControlValue(V4L2_CID_EXPOSURE_AUTO), V4L2_EXPOSURE_MANUAL);
  EXPECT_EQ(device.ControlValue(V4L2_CID_EXPOSURE_ABSOLUTE), 123);
  EXPECT_EQ(device.ControlValue(V4L2_CID_AUTOGAIN), 0);
  const SourceInfo info = source->Info();
  EXPECT_EQ(info.exposure_us, 12300.0);
  EXPECT_EQ(info.exposure_mode, kExposureLocked);
  EXPECT_TRUE(source->Stop().ok());
  // A new configuration ends the lock.
  config.exposure_us = 5000;
  config.gain_db = std::numeric_limits<double>::quiet_NaN();
  ASSERT_TRUE(source->Configure(config).ok());
  EXPECT_EQ(source->Info().exposure_mode, kExposureManual);
  EXPECT_EQ(source->Info().exposure_us, 5000.0);
}

TEST(V4l2Source, OpenFailuresNameTheProblem) {
  FakeV4l2Camera metadata = Camera(V4L2_PIX_FMT_GREY, 16, 16);
  metadata.path = "/dev/video1";
  metadata.capture_node = false;
  FakeV4l2Device device(std::vector<FakeV4l2Camera>{Camera(V4L2_PIX_FMT_GREY, 16, 16), metadata});
  Status status = OpenStatus(device, "v4l2:/dev/video7");
  EXPECT_EQ(status.code(), StatusCode::kNotFound);
  EXPECT_NE(status.message().find("raycal devices"), std::string::npos);
  EXPECT_EQ(OpenStatus(device, "v4l2:/dev/video1").code(), StatusCode::kUnsupported);
  EXPECT_EQ(OpenStatus(device, "v4l2:/dev/video0?buffers=1").code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(OpenStatus(device, "v4l2:/dev/video0?colour=red").code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(OpenStatus(device, "v4l2:/dev/video0?buffers=8&output=bgr").ok());
  EXPECT_EQ(device.OpenFileCount(), 0);  // failed opens leave nothing open
}

TEST(V4l2Source, ListsCaptureNodesWithTheirFormats) {
  FakeV4l2Camera second;
  second.path = "/dev/video2";
  second.card = "second camera";
  FakeV4l2Camera metadata;
  metadata.path = "/dev/video1";
  metadata.capture_node = false;
  FakeV4l2Device device(std::vector<FakeV4l2Camera>{FakeV4l2Camera{}, metadata, second});
  std::vector<DeviceInfo> devices;
  ASSERT_TRUE(ListV4l2Devices(device, &devices).ok());
  ASSERT_EQ(devices.size(), 2u);
  EXPECT_EQ(devices[0].uri, "v4l2:/dev/video0");
  EXPECT_EQ(devices[1].uri, "v4l2:/dev/video2");
  EXPECT_NE(devices[1].description.find("second camera"), std::string::npos);
  ASSERT_EQ(devices[0].formats.size(), 4u);
  EXPECT_EQ(devices[0].formats[0], "YUYV 640x480 320x240");
  EXPECT_EQ(device.OpenFileCount(), 0);
}

TEST(V4l2Formats, NamesAndLayouts) {
  EXPECT_EQ(V4l2FourccFromName("YUYV"), static_cast<uint32_t>(V4L2_PIX_FMT_YUYV));
  EXPECT_EQ(V4l2FourccFromName("RGB24"), static_cast<uint32_t>(V4L2_PIX_FMT_RGB24));
  EXPECT_EQ(V4l2FourccFromName("BGR24"), static_cast<uint32_t>(V4L2_PIX_FMT_BGR24));
  EXPECT_EQ(V4l2FourccFromName("MJPEG"), static_cast<uint32_t>(V4L2_PIX_FMT_MJPEG));
  EXPECT_EQ(V4l2FourccFromName("toolong"), 0u);
  EXPECT_EQ(FourccName(V4L2_PIX_FMT_YUYV), "YUYV");
  // The kernel's codes, so that the table cannot drift from what drivers send.
  const struct {
    uint32_t fourcc;
    PixelLayout layout;
  } cases[] = {{V4L2_PIX_FMT_GREY, PixelLayout::kMono8},
               {V4L2_PIX_FMT_YUYV, PixelLayout::kYuyv},
               {V4L2_PIX_FMT_RGB24, PixelLayout::kRgb8},
               {V4L2_PIX_FMT_BGR24, PixelLayout::kBgr8},
               {V4L2_PIX_FMT_NV12, PixelLayout::kNv12},
               {V4L2_PIX_FMT_MJPEG, PixelLayout::kJpeg},
               {V4L2_PIX_FMT_SRGGB8, PixelLayout::kBayerRggb8},
               {V4L2_PIX_FMT_SGRBG8, PixelLayout::kBayerGrbg8},
               {V4L2_PIX_FMT_SGBRG8, PixelLayout::kBayerGbrg8},
               {V4L2_PIX_FMT_SBGGR8, PixelLayout::kBayerBggr8}};
  for (const auto& c : cases) {
    PixelLayout layout = PixelLayout::kJpeg;
    ASSERT_TRUE(V4l2FourccLayout(c.fourcc, &layout)) << FourccName(c.fourcc);
    EXPECT_EQ(layout, c.layout) << FourccName(c.fourcc);
  }
  PixelLayout unused;
  EXPECT_FALSE(V4l2FourccLayout(V4L2_PIX_FMT_H264, &unused));
}

TEST(V4l2Source, IsRegisteredForTheV4l2Scheme) {
  std::unique_ptr<FrameSource> source;
  const Status status = OpenFrameSource("v4l2:/dev/video-raycal-absent", &source);
  EXPECT_EQ(status.code(), StatusCode::kNotFound) << status.ToString();
}

}  // namespace
}  // namespace raycal
