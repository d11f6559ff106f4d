// The real libcamera 0.0.3 camera manager. This machine has no camera: the manager must start and
// report none, and capture is skipped; on a machine with a camera the test captures one frame.
#include <gtest/gtest.h>

#include <filesystem>

#include "drivers/libcamera/camera_adapter.h"
#include "drivers/libcamera/libcamera_source.h"

namespace raycal {
namespace {

bool HasMediaOrVideoNodes() {
  std::error_code error;
  for (const auto& entry : std::filesystem::directory_iterator("/dev", error)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("media", 0) == 0 || name.rfind("video", 0) == 0) return true;
  }
  return false;
}

TEST(LibcameraManager, StartsAndCapturesWhenACameraExists) {
  std::shared_ptr<CameraSystem> system;
  const Status started = GetLibcameraSystem(&system);
  ASSERT_TRUE(started.ok()) << started.ToString();
  std::shared_ptr<CameraSystem> again;
  ASSERT_TRUE(GetLibcameraSystem(&again).ok());
  EXPECT_EQ(system, again);  // one manager per process

  std::vector<DeviceInfo> devices;
  ASSERT_TRUE(ListLibcameraDevices(*system, &devices).ok());
  if (!HasMediaOrVideoNodes()) {
    // libcamera finds cameras through media controller and V4L2 nodes: with none, none.
    ASSERT_TRUE(devices.empty()) << "libcamera reports " << devices[0].uri
                                 << " without device nodes";
  }
  if (devices.empty()) {
    // Also the unknown-camera path through the real manager.
    SourceUri uri;
    ASSERT_TRUE(SourceUri::Parse("libcamera:/no/such/camera", &uri).ok());
    std::unique_ptr<FrameSource> source;
    EXPECT_EQ(OpenLibcameraSource(uri, system, &source).code(), StatusCode::kNotFound);
    GTEST_SKIP() << "libcamera started and reports no camera; capture not tested here";
  }
  SourceUri uri;
  ASSERT_TRUE(SourceUri::Parse(devices[0].uri, &uri).ok());
  std::unique_ptr<FrameSource> source;
  const Status opened = OpenLibcameraSource(uri, system, &source);
  ASSERT_TRUE(opened.ok()) << opened.ToString();
  const Status configured = source->Configure({});
  ASSERT_TRUE(configured.ok()) << configured.ToString();
  ASSERT_TRUE(source->Start().ok());
  Frame frame;
  const Status status = source->NextFrame(&frame, std::chrono::milliseconds(5000));
  ASSERT_TRUE(status.ok()) << status.ToString();
  EXPECT_EQ(frame.image.cols, source->Info().width);
  EXPECT_TRUE(source->Stop().ok());
}

}  // namespace
}  // namespace raycal
