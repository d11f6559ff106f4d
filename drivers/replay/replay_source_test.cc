#include "drivers/replay/replay_source.h"

#include <gtest/gtest.h>
#include <stdlib.h>
#include <sys/stat.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

namespace raycal {
namespace {

using std::chrono::milliseconds;

constexpr milliseconds kWait{5000};

class ReplayTest : public testing::Test {
 protected:
  void SetUp() override {
    std::string pattern = testing::TempDir() + "/replay_test.XXXXXX";
    ASSERT_NE(::mkdtemp(pattern.data()), nullptr);
    dir_ = pattern;
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  // Writes `count` random grey frames 0000.png... and returns them.
  std::vector<cv::Mat> WriteGreyFrames(int count, int width = 32, int height = 24) {
    std::vector<cv::Mat> frames;
    for (int i = 0; i < count; ++i) {
      cv::Mat frame(height, width, CV_8UC1);
      cv::randu(frame, 0, 256);
      char name[32];
      std::snprintf(name, sizeof name, "/%04d.png", i);
      EXPECT_TRUE(cv::imwrite(dir_ + name, frame));
      frames.push_back(frame);
    }
    return frames;
  }

  // Opens and starts the replay of the test folder with `query` ("?fps=50").
  std::unique_ptr<FrameSource> Play(const std::string& query = "") {
    std::unique_ptr<FrameSource> source;
    const Status opened = OpenFrameSource("replay:" + dir_ + query, &source);
    EXPECT_TRUE(opened.ok()) << opened.ToString();
    if (!opened.ok()) return nullptr;
    EXPECT_TRUE(source->Configure({}).ok());
    EXPECT_TRUE(source->Start().ok());
    return source;
  }

  std::string dir_;
};

bool SameBytes(const cv::Mat& a, const cv::Mat& b) {
  return a.type() == b.type() && a.size() == b.size() && cv::norm(a, b, cv::NORM_INF) == 0.0;
}

TEST_F(ReplayTest, ServesEightSixteenBitAndColourFramesPixelExactly) {
  cv::Mat grey8(24, 32, CV_8UC1), grey16(24, 32, CV_16UC1), bgr(24, 32, CV_8UC3);
  cv::Mat bgra(24, 32, CV_8UC4);
  cv::randu(grey8, 0, 256);
  cv::randu(grey16, 0, 65536);
  cv::randu(bgr, 0, 256);
  cv::randu(bgra, 0, 256);
  // Each type in its own folder, as a recording has one pixel format.
  const std::vector<std::pair<std::string, cv::Mat>> cases = {
      {"a.png", grey8}, {"b.png", grey16}, {"c.png", bgr}, {"d.pgm", grey8}, {"e.pgm", grey16}};
  const std::string root = dir_;
  for (const auto& [name, written] : cases) {
    dir_ = root + "/" + name + ".d";
    std::filesystem::create_directories(dir_);
    ASSERT_TRUE(cv::imwrite(dir_ + "/" + name, written));
    std::unique_ptr<FrameSource> source = Play();
    ASSERT_NE(source, nullptr);
    Frame frame;
    ASSERT_TRUE(source->NextFrame(&frame, kWait).ok()) << name;
    EXPECT_TRUE(SameBytes(frame.image, written)) << name;
    EXPECT_EQ(source->NextFrame(&frame, kWait).code(), StatusCode::kEndOfStream);
  }
  // JPEG is lossy on writing; replay must still give exactly what the file decodes to.
  dir_ = root + "/jpeg";
  std::filesystem::create_directories(dir_);
  ASSERT_TRUE(cv::imwrite(dir_ + "/f.jpg", bgr));
  {
    std::unique_ptr<FrameSource> source = Play();
    Frame frame;
    ASSERT_TRUE(source->NextFrame(&frame, kWait).ok());
    EXPECT_TRUE(SameBytes(frame.image, cv::imread(dir_ + "/f.jpg", cv::IMREAD_UNCHANGED)));
  }
  dir_ = root + "/bgra";
  std::filesystem::create_directories(dir_);
  ASSERT_TRUE(cv::imwrite(dir_ + "/f.png", bgra));
  std::unique_ptr<FrameSource> source = Play();
  Frame frame;
  ASSERT_TRUE(source->NextFrame(&frame, kWait).ok());
  cv::Mat without_alpha(24, 32, CV_8UC3);
  const int bgr_from_bgra[] = {0, 0, 1, 1, 2, 2};
  cv::mixChannels(&bgra, 1, &without_alpha, 1, bgr_from_bgra, 3);
  EXPECT_TRUE(SameBytes(frame.image, without_alpha));
  EXPECT_EQ(source->Info().pixel_format, "BGR8");
  dir_ = root;
}

TEST_F(ReplayTest, ServesFilesInNameOrderWithSequenceAndUnpacedTimestamps) {
  const std::vector<cv::Mat> written = WriteGreyFrames(4);
  std::filesystem::create_directories(dir_ + "/gt");
  cv::Mat other(5, 5, CV_8UC1, cv::Scalar(7));
  ASSERT_TRUE(cv::imwrite(dir_ + "/gt/0000.png", other));  // ground truth is not a frame
  std::ofstream(dir_ + "/session.json") << "{}";
  std::unique_ptr<FrameSource> source = Play();
  const SourceInfo info = source->Info();
  EXPECT_EQ(info.driver, "replay");
  EXPECT_EQ(info.device_id, dir_);
  EXPECT_EQ(info.width, 32);
  EXPECT_EQ(info.height, 24);
  EXPECT_EQ(info.pixel_format, "Mono8");
  for (int i = 0; i < 4; ++i) {
    Frame frame;
    ASSERT_TRUE(source->NextFrame(&frame, kWait).ok());
    EXPECT_TRUE(SameBytes(frame.image, written[i])) << i;
    EXPECT_EQ(frame.sequence, static_cast<uint64_t>(i));
    EXPECT_EQ(frame.timestamp_ns, std::llround(i * 1e9 / 30.0));
  }
  Frame frame;
  EXPECT_EQ(source->NextFrame(&frame, kWait).code(), StatusCode::kEndOfStream);
  EXPECT_EQ(source->NextFrame(&frame, kWait).code(), StatusCode::kEndOfStream);
  EXPECT_EQ(source->Stats().completed, 4u);
  // Start after Stop plays from the first frame again.
  ASSERT_TRUE(source->Stop().ok());
  ASSERT_TRUE(source->Start().ok());
  ASSERT_TRUE(source->NextFrame(&frame, kWait).ok());
  EXPECT_EQ(frame.sequence, 0u);
  EXPECT_TRUE(SameBytes(frame.image, written[0]));
}

TEST_F(ReplayTest, PacesFramesAtTheGivenRate) {
  WriteGreyFrames(10);
  std::unique_ptr<FrameSource> source = Play("?fps=50");
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < 10; ++i) {
    Frame frame;
    ASSERT_TRUE(source->NextFrame(&frame, kWait).ok());
    EXPECT_EQ(frame.timestamp_ns, i * 20'000'000LL);
  }
  // Frame 9 is due 9 / 50 s after Start; only a lower bound, a busy machine may be slower.
  EXPECT_GE(std::chrono::steady_clock::now() - start, milliseconds(180));
}

TEST_F(ReplayTest, TimesOutWhenTheNextFrameIsNotDueYet) {
  WriteGreyFrames(2);
  // The second frame is due 1000 s after Start: whatever the machine's load, a 10 ms wait for it
  // must time out, and take its 10 ms.
  std::unique_ptr<FrameSource> source = Play("?fps=0.001");
  Frame frame;
  ASSERT_TRUE(source->NextFrame(&frame, kWait).ok());
  const auto before = std::chrono::steady_clock::now();
  const Status status = source->NextFrame(&frame, milliseconds(10));
  EXPECT_EQ(status.code(), StatusCode::kTimeout) << status.ToString();
  EXPECT_GE(std::chrono::steady_clock::now() - before, milliseconds(10));
  EXPECT_EQ(source->Stats().completed, 1u);
}

TEST_F(ReplayTest, ATimeoutLosesNoFrame) {
  WriteGreyFrames(2);
  // Frame 1 is due 50 ms after Start; short waits time out until it is, then it comes, as frame
  // 1: the timeouts used up no sequence number. The deadline only bounds a broken replay.
  std::unique_ptr<FrameSource> source = Play("?fps=20");
  Frame frame;
  ASSERT_TRUE(source->NextFrame(&frame, kWait).ok());
  const auto give_up = std::chrono::steady_clock::now() + kWait;
  Status status;
  do {
    status = source->NextFrame(&frame, milliseconds(1));
  } while (status.code() == StatusCode::kTimeout && std::chrono::steady_clock::now() < give_up);
  ASSERT_TRUE(status.ok()) << status.ToString();
  EXPECT_EQ(frame.sequence, 1u);
  EXPECT_EQ(source->Stats().failed, 0u);
}

TEST_F(ReplayTest, LoopsForeverWithRisingSequenceNumbers) {
  const std::vector<cv::Mat> written = WriteGreyFrames(3);
  std::unique_ptr<FrameSource> source = Play("?loop=1");
  for (int i = 0; i < 7; ++i) {
    Frame frame;
    ASSERT_TRUE(source->NextFrame(&frame, kWait).ok()) << i;
    EXPECT_TRUE(SameBytes(frame.image, written[i % 3])) << i;
    EXPECT_EQ(frame.sequence, static_cast<uint64_t>(i));
  }
}

TEST_F(ReplayTest, ACorruptOrMismatchedFrameIsAnErrorNamingItAndTheStreamGoesOn) {
  const std::vector<cv::Mat> written = WriteGreyFrames(4);
  std::ofstream(dir_ + "/0001.png", std::ios::binary) << "broken";
  cv::Mat small(10, 10, CV_8UC1, cv::Scalar(3));
  ASSERT_TRUE(cv::imwrite(dir_ + "/0002.png", small));
  std::unique_ptr<FrameSource> source = Play();
  Frame frame;
  ASSERT_TRUE(source->NextFrame(&frame, kWait).ok());
  Status status = source->NextFrame(&frame, kWait);
  EXPECT_EQ(status.code(), StatusCode::kIoError);
  EXPECT_NE(status.message().find("0001.png"), std::string::npos) << status.message();
  status = source->NextFrame(&frame, kWait);
  EXPECT_EQ(status.code(), StatusCode::kIoError);
  EXPECT_NE(status.message().find("0002.png"), std::string::npos) << status.message();
  EXPECT_NE(status.message().find("10x10"), std::string::npos) << status.message();
  ASSERT_TRUE(source->NextFrame(&frame, kWait).ok());
  EXPECT_TRUE(SameBytes(frame.image, written[3]));
  EXPECT_EQ(frame.sequence, 3u) << "lost frames leave a gap in the sequence";
  EXPECT_EQ(source->Stats().failed, 2u);
  EXPECT_EQ(source->Stats().completed, 2u);
}

TEST_F(ReplayTest, RefusesAnotherSizeOrFormatNamingTheRecordings) {
  WriteGreyFrames(1, 64, 48);
  std::unique_ptr<FrameSource> source;
  ASSERT_TRUE(OpenFrameSource("replay:" + dir_, &source).ok());
  StreamConfig config;
  config.width = 640;
  config.height = 480;
  Status status = source->Configure(config);
  EXPECT_EQ(status.code(), StatusCode::kUnsupported);
  EXPECT_NE(status.message().find("64x48"), std::string::npos) << status.message();
  config.width = 64;
  config.height = 48;
  EXPECT_TRUE(source->Configure(config).ok());
  config.pixel_format = "BGR8";
  EXPECT_EQ(source->Configure(config).code(), StatusCode::kUnsupported);
  config.pixel_format = "Mono8";
  config.exposure_us = 1000.0;
  EXPECT_EQ(source->Configure(config).code(), StatusCode::kUnsupported);
  StreamConfig triggered;
  triggered.software_trigger = true;
  EXPECT_EQ(source->Configure(triggered).code(), StatusCode::kUnsupported);
  EXPECT_EQ(source->Trigger().code(), StatusCode::kUnsupported);
}

TEST_F(ReplayTest, BadUrisAreClearErrors) {
  WriteGreyFrames(1);
  const std::string file = dir_ + "/0000.png";
  std::filesystem::create_directories(dir_ + "/empty");
  const struct {
    std::string uri;
    StatusCode code;
    std::string named;  // what the message must mention
  } cases[] = {
      {"replay:" + dir_ + "/absent", StatusCode::kNotFound, "absent"},
      {"replay:" + file, StatusCode::kNotFound, "0000.png"},
      {"replay:" + dir_ + "/empty", StatusCode::kNotFound, "empty"},
      {"replay:" + dir_ + "?fps=fast", StatusCode::kInvalidArgument, "fps=fast"},
      {"replay:" + dir_ + "?fps=-5", StatusCode::kInvalidArgument, "fps=-5"},
      {"replay:" + dir_ + "?fps=30x", StatusCode::kInvalidArgument, "fps=30x"},
      {"replay:" + dir_ + "?loop=yes", StatusCode::kInvalidArgument, "loop=yes"},
      {"replay:" + dir_ + "?speed=2", StatusCode::kInvalidArgument, "speed"},
      {"replay:" + dir_ + "?fps", StatusCode::kInvalidArgument, "fps"},
      {"replay:", StatusCode::kInvalidArgument, "replay:"},
      {dir_, StatusCode::kInvalidArgument, dir_},
  };
  for (const auto& c : cases) {
    std::unique_ptr<FrameSource> source;
    const Status status = OpenFrameSource(c.uri, &source);
    EXPECT_EQ(status.code(), c.code) << c.uri << ": " << status.ToString();
    EXPECT_NE(status.message().find(c.named), std::string::npos) << status.message();
    EXPECT_EQ(source, nullptr);
  }
}

TEST_F(ReplayTest, AFifoNamedLikeAFrameIsRefusedNamingIt) {
  WriteGreyFrames(2);
  ASSERT_EQ(::mkfifo((dir_ + "/0001b.png").c_str(), 0600), 0);
  std::unique_ptr<FrameSource> source;
  const Status status = OpenFrameSource("replay:" + dir_, &source);
  EXPECT_EQ(status.code(), StatusCode::kIoError);
  EXPECT_NE(status.message().find("0001b.png"), std::string::npos) << status.message();
  EXPECT_NE(status.message().find("FIFO"), std::string::npos) << status.message();
  EXPECT_EQ(source, nullptr);
}

TEST_F(ReplayTest, AFolderWithoutAnyReadableImageDoesNotOpen) {
  std::ofstream(dir_ + "/0000.png", std::ios::binary) << "broken";
  std::unique_ptr<FrameSource> source;
  const Status status = OpenFrameSource("replay:" + dir_, &source);
  EXPECT_EQ(status.code(), StatusCode::kIoError);
  EXPECT_NE(status.message().find("0000.png"), std::string::npos) << status.message();
}

}  // namespace
}  // namespace raycal
