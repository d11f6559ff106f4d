// The libcamera backend's capture logic against the replaying fake adapter.
#include "drivers/libcamera/libcamera_source.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "drivers/libcamera/fake_camera_adapter.h"
#include "drivers/pixel_conversion.h"

namespace raycal {
namespace {

using std::chrono::milliseconds;

constexpr milliseconds kWait{5000};
constexpr uint32_t kR8 = MakeFourcc('R', '8', ' ', ' ');
constexpr uint32_t kBgr888 = MakeFourcc('B', 'G', '2', '4');
constexpr uint32_t kNv12 = MakeFourcc('N', 'V', '1', '2');
constexpr uint32_t kH264 = MakeFourcc('H', '2', '6', '4');

cv::Mat Scene(int seed) {
  cv::Mat image(24, 32, CV_8UC3);
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols; ++x)
      image.at<cv::Vec3b>(y, x) =
          cv::Vec3b(uint8_t(x * 5 + seed), uint8_t(y * 9), uint8_t(x * y + 3 * seed));
  return image;
}

cv::Mat Grey(const cv::Mat& bgr) {
  cv::Mat grey;
  cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
  return grey;
}

FakeLibcamera Camera(std::vector<uint32_t> fourccs) {
  FakeLibcamera camera;
  camera.drm_fourccs = std::move(fourccs);
  camera.frames = {Scene(0), Scene(1), Scene(2)};
  return camera;
}

std::unique_ptr<FrameSource> Open(const std::shared_ptr<FakeCameraSystem>& system,
                                  const std::string& uri_text) {
  SourceUri uri;
  EXPECT_TRUE(SourceUri::Parse(uri_text, &uri).ok());
  std::unique_ptr<FrameSource> source;
  const Status status = OpenLibcameraSource(uri, system, &source);
  EXPECT_TRUE(status.ok()) << status.ToString();
  return source;
}

double MaxDifference(const cv::Mat& a, const cv::Mat& b) { return cv::norm(a, b, cv::NORM_INF); }

TEST(LibcameraSource, R8FramesArriveExactlyAndBuffersAreRequeued) {
  auto system = std::make_shared<FakeCameraSystem>(std::vector{Camera({kR8})});
  auto source = Open(system, "libcamera:/base/fake/camera@0");
  ASSERT_TRUE(source->Configure({}).ok());
  EXPECT_EQ(source->Info().pixel_format, "R8");
  ASSERT_TRUE(source->Start().ok());
  // More frames than the camera has buffers: only works if they come back. One at a time, so the
  // consumer's queue of 4 never overflows.
  for (int i = 0; i < 7; ++i) {
    system->Deliver(1);
    Frame frame;
    const Status status = source->NextFrame(&frame, kWait);
    ASSERT_TRUE(status.ok()) << status.ToString();
    EXPECT_EQ(MaxDifference(frame.image, Grey(Scene(i % 3))), 0.0);
    EXPECT_EQ(frame.sequence, static_cast<uint64_t>(i));
  }
  system->WaitUntilIdle();
  EXPECT_EQ(system->QueuedBuffers(), 4u);
  EXPECT_EQ(source->Stats().completed, 7u);
  ASSERT_TRUE(source->Stop().ok());
}

TEST(LibcameraSource, Bgr888BecomesBgrAndNv12MonoIsItsLuma) {
  auto system = std::make_shared<FakeCameraSystem>(std::vector{Camera({kBgr888, kNv12})});
  {
    auto source = Open(system, "libcamera:/base/fake/camera@0?output=bgr");
    ASSERT_TRUE(source->Configure({}).ok());
    ASSERT_TRUE(source->Start().ok());
    system->Deliver(1);
    Frame frame;
    ASSERT_TRUE(source->NextFrame(&frame, kWait).ok());
    ASSERT_EQ(frame.image.type(), CV_8UC3);
    EXPECT_EQ(MaxDifference(frame.image, Scene(0)), 0.0);
  }
  auto source = Open(system, "libcamera:/base/fake/camera@0");
  StreamConfig config;
  config.pixel_format = "NV12";
  ASSERT_TRUE(source->Configure(config).ok());
  ASSERT_TRUE(source->Start().ok());
  system->Deliver(1);
  Frame frame;
  ASSERT_TRUE(source->NextFrame(&frame, kWait).ok());
  EXPECT_EQ(MaxDifference(frame.image, Grey(Scene(1))), 0.0);  // two planes joined, luma taken
}

TEST(LibcameraSource, FallsBackToAConvertedFormatAndRefusesOthers) {
  auto system = std::make_shared<FakeCameraSystem>(std::vector{Camera({kH264, kNv12})});
  auto source = Open(system, "libcamera:/base/fake/camera@0");
  ASSERT_TRUE(source->Configure({}).ok());  // the camera's choice, H264, is not converted
  EXPECT_EQ(source->Info().pixel_format, "NV12");
  StreamConfig config;
  config.pixel_format = "R8";
  EXPECT_EQ(source->Configure(config).code(), StatusCode::kUnsupported);
  config.pixel_format = "H264";
  const Status status = source->Configure(config);
  EXPECT_EQ(status.code(), StatusCode::kUnsupported);
  EXPECT_NE(status.message().find("R8, YUYV"), std::string::npos) << status.message();
  config.pixel_format = "";
  config.width = 640;
  config.height = 480;
  EXPECT_EQ(source->Configure(config).code(), StatusCode::kUnsupported);
}

TEST(LibcameraSource, ControlsListTheStreamFormatsRaycalConverts) {
  FakeLibcamera camera = Camera({kR8, kH264, kNv12});
  camera.sizes = {cv::Size(32, 24), cv::Size(16, 12)};
  auto system = std::make_shared<FakeCameraSystem>(std::vector{camera});
  auto source = Open(system, "libcamera:/base/fake/camera@0");
  EXPECT_EQ(source->Controls().formats,
            (std::vector<std::string>{"R8 32x24 16x12", "NV12 32x24 16x12"}));
  const std::vector<std::string> lines = source->Controls().Lines();
  EXPECT_NE(std::find(lines.begin(), lines.end(), "format R8 32x24 16x12"), lines.end());
}

TEST(LibcameraSource, AFormatOrSizeTheStreamDoesNotOfferIsRefusedNamingThoseItDoes) {
  FakeLibcamera camera = Camera({kR8, kNv12});
  camera.sizes = {cv::Size(32, 24), cv::Size(16, 12)};
  auto system = std::make_shared<FakeCameraSystem>(std::vector{camera});
  auto source = Open(system, "libcamera:/base/fake/camera@0?role=raw");
  StreamConfig config;
  config.width = 640;
  config.height = 480;
  Status status = source->Configure(config);
  EXPECT_EQ(status.code(), StatusCode::kUnsupported);
  EXPECT_EQ(status.message(),
            "libcamera:/base/fake/camera@0 cannot deliver 640x480 in its raw stream; it offers "
            "R8 32x24 16x12; NV12 32x24 16x12");
  config = {};
  config.pixel_format = "BGR888";  // converted by raycal, not offered by the camera
  status = source->Configure(config);
  EXPECT_EQ(status.code(), StatusCode::kUnsupported);
  EXPECT_NE(status.message().find("cannot deliver BGR888 in its raw stream; it offers R8"),
            std::string::npos)
      << status.message();
  config.pixel_format = "NV12";
  config.width = 20;
  config.height = 15;
  status = source->Configure(config);
  EXPECT_NE(status.message().find("cannot deliver NV12 at 20x15"), std::string::npos)
      << status.message();

  // An offered size other than the camera's choice is delivered at that size.
  config.width = 16;
  config.height = 12;
  ASSERT_TRUE(source->Configure(config).ok());
  EXPECT_EQ(source->Info().width, 16);
  EXPECT_EQ(source->Info().height, 12);
  ASSERT_TRUE(source->Start().ok());
  system->Deliver(1);
  Frame frame;
  ASSERT_TRUE(source->NextFrame(&frame, kWait).ok());
  EXPECT_EQ(frame.image.size(), cv::Size(16, 12));
  ASSERT_TRUE(source->Stop().ok());
}

TEST(LibcameraSource, ASizeRangeTakesAnySizeWithinIt) {
  FakeLibcamera camera = Camera({kR8});
  camera.size_range_min = cv::Size(8, 6);
  camera.size_range_max = cv::Size(32, 24);
  auto system = std::make_shared<FakeCameraSystem>(std::vector{camera});
  auto source = Open(system, "libcamera:/base/fake/camera@0");
  EXPECT_EQ(source->Controls().formats, (std::vector<std::string>{"R8 8x6-32x24"}));
  StreamConfig config;
  config.width = 20;
  config.height = 10;
  ASSERT_TRUE(source->Configure(config).ok());
  EXPECT_EQ(source->Info().width, 20);
  config.width = 40;
  const Status status = source->Configure(config);
  EXPECT_EQ(status.code(), StatusCode::kUnsupported);
  EXPECT_NE(status.message().find("cannot deliver 40x10 in its viewfinder stream; it offers R8 "
                                  "8x6-32x24"),
            std::string::npos)
      << status.message();
}

TEST(LibcameraSource, ControlsMapToLibcameraUnits) {
  auto system = std::make_shared<FakeCameraSystem>(std::vector{Camera({kR8})});
  auto source = Open(system, "libcamera:/base/fake/camera@0");
  StreamConfig config;
  config.exposure_us = 8000;
  config.gain_db = 6.0;
  config.frames_per_second = 25;
  ASSERT_TRUE(source->Configure(config).ok());
  ASSERT_TRUE(source->Start().ok());
  const CameraControls controls = system->StartControls();
  EXPECT_EQ(controls.auto_exposure, std::optional<bool>(false));
  EXPECT_EQ(controls.exposure_us, std::optional<int32_t>(8000));
  ASSERT_TRUE(controls.analogue_gain);
  EXPECT_NEAR(*controls.analogue_gain, 1.9953, 1e-3);  // 10^(6/20)
  EXPECT_EQ(controls.frame_duration_us, std::optional<int64_t>(40000));
  EXPECT_NEAR(source->Info().gain_db, 6.0, 1e-5);
  ASSERT_TRUE(source->Stop().ok());

  config = {};
  config.exposure_us = -1;
  config.gain_db = 3;
  EXPECT_EQ(source->Configure(config).code(), StatusCode::kUnsupported);  // AeEnable is shared
  config.gain_db = -1;
  ASSERT_TRUE(source->Configure(config).ok());
  ASSERT_TRUE(source->Start().ok());
  EXPECT_EQ(system->StartControls().auto_exposure, std::optional<bool>(true));
  EXPECT_FALSE(system->StartControls().exposure_us);
}

double Decibels(double gain) { return 20.0 * std::log10(gain); }

// Delivers one frame and takes it, so that Info() reads that frame's metadata.
void TakeOne(FakeCameraSystem& system, FrameSource& source) {
  system.Deliver(1);
  Frame frame;
  const Status status = source.NextFrame(&frame, kWait);
  ASSERT_TRUE(status.ok()) << status.ToString();
}

TEST(LibcameraSource, ControlsReportTheCamerasRanges) {
  FakeLibcamera camera = Camera({kR8});
  camera.exposure_range_us = {50.0, 30000.0};
  camera.gain_range = {1.0, 8.0};
  camera.frame_duration_range_us = {20000.0, 500000.0};
  auto system = std::make_shared<FakeCameraSystem>(std::vector{camera});
  auto source = Open(system, "libcamera:/base/fake/camera@0");
  const SourceControls controls = source->Controls();
  EXPECT_TRUE(controls.exposure_us.available);
  EXPECT_DOUBLE_EQ(controls.exposure_us.min, 50.0);
  EXPECT_DOUBLE_EQ(controls.exposure_us.max, 30000.0);
  EXPECT_TRUE(controls.gain_db.available);
  EXPECT_NEAR(controls.gain_db.min, 0.0, 1e-9);
  EXPECT_NEAR(controls.gain_db.max, Decibels(8.0), 1e-9);  // 18.06 dB
  EXPECT_TRUE(controls.frames_per_second.available);
  EXPECT_DOUBLE_EQ(controls.frames_per_second.min, 2.0);  // the longest frame, 0.5 s
  EXPECT_DOUBLE_EQ(controls.frames_per_second.max, 50.0);
  EXPECT_TRUE(controls.exposure_us.has_auto);
  EXPECT_TRUE(controls.gain_db.has_auto);
  EXPECT_TRUE(controls.auto_exposure_lock);
}

TEST(LibcameraSource, InfoReportsWhatTheMetadataSays) {
  auto system = std::make_shared<FakeCameraSystem>(std::vector{Camera({kR8})});
  auto source = Open(system, "libcamera:/base/fake/camera@0");
  StreamConfig config;
  config.exposure_us = 8000;  // the gain is left to the camera, which reports it
  ASSERT_TRUE(source->Configure(config).ok());
  ASSERT_TRUE(source->Start().ok());
  EXPECT_TRUE(std::isnan(source->Info().gain_db));  // nothing asked, nothing reported yet
  TakeOne(*system, *source);
  const SourceInfo info = source->Info();
  const FakeLibcamera camera = Camera({kR8});
  EXPECT_DOUBLE_EQ(info.exposure_us, 8000.0);
  EXPECT_NEAR(info.gain_db, Decibels(camera.auto_gain), 1e-5);
  EXPECT_NEAR(info.frames_per_second, 1e6 / static_cast<double>(camera.frame_duration_us), 1e-9);
  EXPECT_EQ(info.exposure_mode, kExposureManual);
}

TEST(LibcameraSource, LockFreezesTheExposureTheCameraReached) {
  auto system = std::make_shared<FakeCameraSystem>(std::vector{Camera({kR8})});
  const FakeLibcamera camera = Camera({kR8});
  auto source = Open(system, "libcamera:/base/fake/camera@0");
  StreamConfig config;
  config.exposure_us = -1;
  config.gain_db = -1;
  ASSERT_TRUE(source->Configure(config).ok());
  ASSERT_TRUE(source->Start().ok());
  EXPECT_EQ(source->LockAutoExposure().code(), StatusCode::kWrongState);  // no frame yet
  for (int i = 0; i < 3; ++i) TakeOne(*system, *source);
  // Frame 2 of an automatic exposure still converging.
  const int32_t reached_us = camera.auto_exposure_us + 2 * camera.auto_exposure_step_us;
  const float reached_gain = camera.auto_gain + 2 * camera.auto_gain_step;
  EXPECT_DOUBLE_EQ(source->Info().exposure_us, reached_us);
  EXPECT_EQ(source->Info().exposure_mode, kExposureAuto);

  ASSERT_TRUE(source->LockAutoExposure().ok());
  const CameraControls lock = system->RequestControls();
  EXPECT_EQ(lock.auto_exposure, std::optional<bool>(false));
  EXPECT_EQ(lock.exposure_us, std::optional<int32_t>(reached_us));
  EXPECT_EQ(lock.analogue_gain, std::optional<float>(reached_gain));
  EXPECT_EQ(source->Info().exposure_mode, kExposureLocked);

  // The requests queued before the lock still run automatically; every later one is locked.
  std::vector<double> exposures_us;
  for (size_t i = 0; i < camera.buffer_count + 3; ++i) {
    TakeOne(*system, *source);
    exposures_us.push_back(source->Info().exposure_us);
  }
  EXPECT_GT(exposures_us[camera.buffer_count - 1], reached_us);  // drifted on
  for (size_t i = camera.buffer_count; i < exposures_us.size(); ++i)
    EXPECT_DOUBLE_EQ(exposures_us[i], reached_us) << "frame " << i << " after the lock";
  EXPECT_NEAR(source->Info().gain_db, Decibels(reached_gain), 1e-5);

  // A restart keeps the lock; a new Configure ends it.
  ASSERT_TRUE(source->Stop().ok());
  ASSERT_TRUE(source->Start().ok());
  EXPECT_EQ(system->StartControls().auto_exposure, std::optional<bool>(false));
  EXPECT_EQ(system->StartControls().exposure_us, std::optional<int32_t>(reached_us));
  EXPECT_EQ(source->Info().exposure_mode, kExposureLocked);
  ASSERT_TRUE(source->Stop().ok());
  ASSERT_TRUE(source->Configure(config).ok());
  EXPECT_EQ(source->Info().exposure_mode, kExposureAuto);
}

TEST(LibcameraSource, WithoutExposureControlsNothingIsOfferedAndTheLockIsUnsupported) {
  FakeLibcamera camera = Camera({kR8});
  camera.has_exposure_controls = false;
  auto system = std::make_shared<FakeCameraSystem>(std::vector{camera});
  auto source = Open(system, "libcamera:/base/fake/camera@0");
  const SourceControls controls = source->Controls();
  EXPECT_FALSE(controls.exposure_us.available);
  EXPECT_FALSE(controls.gain_db.available);
  EXPECT_FALSE(controls.exposure_us.has_auto);
  EXPECT_FALSE(controls.auto_exposure_lock);
  EXPECT_TRUE(controls.frames_per_second.available);
  ASSERT_TRUE(source->Configure({}).ok());
  ASSERT_TRUE(source->Start().ok());
  TakeOne(*system, *source);
  EXPECT_EQ(source->LockAutoExposure().code(), StatusCode::kUnsupported);
  EXPECT_TRUE(std::isnan(source->Info().exposure_us));
  EXPECT_TRUE(std::isnan(source->Info().gain_db));
  EXPECT_EQ(source->Info().exposure_mode, "");
}

TEST(LibcameraSource, FailedSkippedAndOverflowingFramesAreCounted) {
  auto system = std::make_shared<FakeCameraSystem>(std::vector{Camera({kR8})});
  auto source = Open(system, "libcamera:/base/fake/camera@0?queue=2");
  ASSERT_TRUE(source->Configure({}).ok());
  ASSERT_TRUE(source->Start().ok());
  system->FailNextFrame();
  system->Deliver(1);
  Frame frame;
  EXPECT_EQ(source->NextFrame(&frame, kWait).code(), StatusCode::kIncompleteFrame);
  system->SkipSequence(2);
  system->Deliver(1);
  ASSERT_TRUE(source->NextFrame(&frame, kWait).ok());
  EXPECT_EQ(frame.sequence, 3u);
  EXPECT_EQ(source->Stats().failed, 3u);

  system->Deliver(5);  // the consumer is away: the queue of 2 keeps the newest
  system->WaitUntilIdle();
  ASSERT_TRUE(source->NextFrame(&frame, kWait).ok());
  EXPECT_EQ(frame.sequence, 7u);
  ASSERT_TRUE(source->NextFrame(&frame, kWait).ok());
  EXPECT_EQ(frame.sequence, 8u);
  EXPECT_EQ(source->Stats().failed, 6u);
  EXPECT_EQ(source->Stats().completed, 6u);
}

TEST(LibcameraSource, TimeoutThenDisconnectThenReacquire) {
  auto system = std::make_shared<FakeCameraSystem>(std::vector{Camera({kR8})});
  auto source = Open(system, "libcamera:/base/fake/camera@0");
  ASSERT_TRUE(source->Configure({}).ok());
  ASSERT_TRUE(source->Start().ok());
  Frame frame;
  EXPECT_EQ(source->NextFrame(&frame, milliseconds(20)).code(), StatusCode::kTimeout);

  system->Deliver(2);
  system->WaitUntilIdle();
  system->Disconnect();
  system->WaitUntilIdle();
  // Frames that arrived before the loss are still delivered, then the loss.
  EXPECT_TRUE(source->NextFrame(&frame, kWait).ok());
  EXPECT_TRUE(source->NextFrame(&frame, kWait).ok());
  const Status lost = source->NextFrame(&frame, kWait);
  EXPECT_EQ(lost.code(), StatusCode::kDeviceLost) << lost.ToString();
  EXPECT_TRUE(source->Stop().ok());
  EXPECT_EQ(source->Start().code(), StatusCode::kNotFound);

  system->Reconnect();
  ASSERT_TRUE(source->Start().ok());
  system->Deliver(1);
  ASSERT_TRUE(source->NextFrame(&frame, kWait).ok());
  EXPECT_EQ(frame.sequence, 0u);
}

TEST(LibcameraSource, BusyAndUnknownCameras) {
  auto system = std::make_shared<FakeCameraSystem>(std::vector{Camera({kR8})});
  auto source = Open(system, "libcamera:/base/fake/camera@0");
  ASSERT_TRUE(source->Configure({}).ok());
  ASSERT_TRUE(source->Start().ok());

  SourceUri uri;
  ASSERT_TRUE(SourceUri::Parse("libcamera:/base/fake/camera@0", &uri).ok());
  std::unique_ptr<FrameSource> second;
  EXPECT_EQ(OpenLibcameraSource(uri, system, &second).code(), StatusCode::kBusy);
  ASSERT_TRUE(SourceUri::Parse("libcamera:/nowhere", &uri).ok());
  const Status missing = OpenLibcameraSource(uri, system, &second);
  EXPECT_EQ(missing.code(), StatusCode::kNotFound);
  EXPECT_NE(missing.message().find("raycal devices"), std::string::npos);
  ASSERT_TRUE(SourceUri::Parse("libcamera:/base/fake/camera@0?role=still", &uri).ok());
  EXPECT_EQ(OpenLibcameraSource(uri, system, &second).code(), StatusCode::kInvalidArgument);

  source.reset();  // releases the camera
  EXPECT_FALSE(system->Acquired());
}

TEST(LibcameraSource, ListsCamerasAsUris) {
  FakeLibcamera other = Camera({kNv12, kH264});
  other.id = "/base/fake/camera@1";
  other.model = "";
  FakeCameraSystem system(std::vector{Camera({kR8}), other});
  std::vector<DeviceInfo> devices;
  ASSERT_TRUE(ListLibcameraDevices(system, &devices).ok());
  ASSERT_EQ(devices.size(), 2u);
  EXPECT_EQ(devices[0].uri, "libcamera:/base/fake/camera@0");
  EXPECT_EQ(devices[0].description, "fakecam");
  EXPECT_EQ(devices[1].description, "libcamera camera");
  EXPECT_EQ(devices[1].formats,
            (std::vector<std::string>{"NV12 32x24", "H264 32x24 (not supported by raycal)"}));
}

TEST(LibcameraFormats, NamesRoundTrip) {
  EXPECT_EQ(LibcameraFormatName(kBgr888), "BGR888");
  EXPECT_EQ(LibcameraFormatFromName("BGR888"), kBgr888);
  EXPECT_EQ(LibcameraFormatFromName("SBGGR8"), MakeFourcc('B', 'A', '8', '1'));
  EXPECT_EQ(LibcameraFormatFromName("SBGGR10"), 0u);
  EXPECT_EQ(LibcameraFormatName(kH264), "H264");
}

TEST(LibcameraSource, IsRegisteredForTheLibcameraScheme) {
  std::unique_ptr<FrameSource> source;
  const Status status = OpenFrameSource("libcamera:/raycal/absent", &source);
  EXPECT_EQ(status.code(), StatusCode::kNotFound) << status.ToString();
}

}  // namespace
}  // namespace raycal
