// Runs against the real kernel when a V4L2 capture device exists; skips otherwise.
#include <gtest/gtest.h>

#include "drivers/v4l2/v4l2_source.h"

namespace raycal {
namespace {

TEST(V4l2Hardware, CapturesFromTheFirstCamera) {
  std::vector<DeviceInfo> devices;
  const Status listed = ListV4l2Devices(&devices);
  if (devices.empty()) {
    GTEST_SKIP() << "no V4L2 capture device on this machine ("
                 << (listed.ok() ? "no /dev/video* capture node" : listed.ToString()) << ")";
  }
  SourceUri uri;
  ASSERT_TRUE(SourceUri::Parse(devices[0].uri, &uri).ok());
  std::unique_ptr<FrameSource> source;
  const Status opened = OpenV4l2Source(uri, &source);
  ASSERT_TRUE(opened.ok()) << opened.ToString();
  const Status configured = source->Configure({});
  ASSERT_TRUE(configured.ok()) << configured.ToString();
  ASSERT_TRUE(source->Start().ok());
  Frame frame;
  Status status;
  for (int attempt = 0; attempt < 5; ++attempt) {  // the first frames of a UVC camera may be bad
    status = source->NextFrame(&frame, std::chrono::milliseconds(3000));
    if (status.ok()) break;
  }
  ASSERT_TRUE(status.ok()) << status.ToString();
  EXPECT_EQ(frame.image.cols, source->Info().width);
  EXPECT_EQ(frame.image.rows, source->Info().height);
  EXPECT_EQ(frame.image.type(), CV_8UC1);
  EXPECT_TRUE(source->Stop().ok());
}

}  // namespace
}  // namespace raycal
