// Video files replayed as a source (drivers/replay/video_file.h).
#include "drivers/replay/video_file.h"

#include <gtest/gtest.h>
#include <stdlib.h>

#include <chrono>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

namespace raycal {
namespace {

constexpr std::chrono::milliseconds kWait{5000};

class VideoReplayTest : public testing::Test {
 protected:
  void SetUp() override {
    std::string pattern = testing::TempDir() + "/video_test.XXXXXX";
    ASSERT_NE(::mkdtemp(pattern.data()), nullptr);
    dir_ = pattern;
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  // Writes `count` 64x48 frames at 10 frames/s whose grey level is 20 * index (MJPEG in AVI).
  std::string WriteVideo(int count) {
    const std::string path = dir_ + "/clip.avi";
    cv::VideoWriter writer(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10.0,
                           cv::Size(64, 48));
    EXPECT_TRUE(writer.isOpened());
    for (int i = 0; i < count; ++i) writer.write(cv::Mat(48, 64, CV_8UC3, cv::Scalar::all(20 * i)));
    writer.release();
    return path;
  }

  std::string dir_;
};

TEST(VideoFileName, KnowsTheVideoExtensions) {
  EXPECT_TRUE(IsVideoFileName("a/cam_0.mp4"));
  EXPECT_TRUE(IsVideoFileName("CLIP.AVI"));
  EXPECT_FALSE(IsVideoFileName("a/set"));
  EXPECT_FALSE(IsVideoFileName("a/0000.png"));
}

TEST_F(VideoReplayTest, ServesEveryFrameInOrderWithTheRecordedTimes) {
  const std::string path = WriteVideo(5);
  std::unique_ptr<FrameSource> source;
  const Status opened = OpenFrameSource("replay:" + path, &source);
  ASSERT_TRUE(opened.ok()) << opened.ToString();
  EXPECT_EQ(source->Info().width, 64);
  EXPECT_EQ(source->Info().height, 48);
  EXPECT_EQ(source->Info().pixel_format, "BGR8");
  ASSERT_TRUE(source->Configure({}).ok());
  ASSERT_TRUE(source->Start().ok());
  for (int i = 0; i < 5; ++i) {
    Frame frame;
    const Status status = source->NextFrame(&frame, kWait);
    ASSERT_TRUE(status.ok()) << status.ToString();
    EXPECT_EQ(frame.sequence, static_cast<uint64_t>(i));
    EXPECT_EQ(frame.timestamp_ns, i * 100'000'000LL);      // 10 frames/s
    EXPECT_NEAR(cv::mean(frame.image)[0], 20.0 * i, 3.0);  // MJPEG is lossy
  }
  Frame frame;
  EXPECT_EQ(source->NextFrame(&frame, kWait).code(), StatusCode::kEndOfStream);
  EXPECT_TRUE(source->Stop().ok());
}

TEST_F(VideoReplayTest, RefusesMissingAndUndecodableFiles) {
  std::unique_ptr<FrameSource> source;
  EXPECT_EQ(OpenFrameSource("replay:" + dir_ + "/missing.mp4", &source).code(),
            StatusCode::kNotFound);
  const std::string fake = dir_ + "/fake.mp4";
  FILE* file = std::fopen(fake.c_str(), "w");
  std::fputs("not a video", file);
  std::fclose(file);
  const Status status = OpenFrameSource("replay:" + fake, &source);
  EXPECT_EQ(status.code(), StatusCode::kIoError);
  EXPECT_NE(status.message().find("cannot decode its first frame"), std::string::npos)
      << status.ToString();
}

}  // namespace
}  // namespace raycal
