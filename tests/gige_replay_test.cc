// `raycal serve-gige` as the peer of the aravis: backend: a recorded set on disk, served by the
// real program in its own process, received through the real GigE Vision protocol on 127.0.0.1
// inside this test's private network namespace, compared byte for byte with the PNGs.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <thread>

#include "acquire/captured_set.h"
#include "drivers/aravis/private_network.h"
#include "drivers/frame_source.h"
#include "tests/capture_test_scene.h"

namespace raycal {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

// A raycal process (serve-gige, or capture as its client), ended by its PID when the test is done
// with it. Its standard error comes through a pipe, so that tests wait for what it says (the
// "serving" line) instead of sleeping.
class RaycalProcess {
 public:
  explicit RaycalProcess(const std::vector<std::string>& raycal_args) {
    const std::string raycal = std::string(std::getenv("RAYCAL_BINARY_DIR")) + "/bin/raycal";
    std::vector<std::string> args = {raycal};
    args.insert(args.end(), raycal_args.begin(), raycal_args.end());
    int pipe_fds[2];
    if (pipe2(pipe_fds, O_CLOEXEC) != 0) return;
    pid_ = fork();
    if (pid_ == 0) {
      dup2(pipe_fds[1], STDERR_FILENO);
      std::vector<char*> argv;
      for (std::string& arg : args) argv.push_back(arg.data());
      argv.push_back(nullptr);
      execv(raycal.c_str(), argv.data());
      _exit(127);
    }
    close(pipe_fds[1]);
    stderr_fd_ = pipe_fds[0];
  }
  ~RaycalProcess() {
    Kill(SIGKILL);
    if (stderr_fd_ >= 0) close(stderr_fd_);
  }

  // Reads its standard error until `text` appears (true), it closes, or `timeout` passes.
  bool WaitForText(const std::string& text, std::chrono::seconds timeout) {
    const auto deadline = Clock::now() + timeout;
    while (stderr_.find(text) == std::string::npos && stderr_fd_ >= 0) {
      const auto left = std::chrono::duration_cast<milliseconds>(deadline - Clock::now());
      if (left.count() <= 0) return false;
      pollfd poll_fd{stderr_fd_, POLLIN, 0};
      if (poll(&poll_fd, 1, static_cast<int>(left.count())) <= 0) continue;
      char buffer[4096];
      const ssize_t got = read(stderr_fd_, buffer, sizeof buffer);
      if (got <= 0) {
        close(stderr_fd_);
        stderr_fd_ = -1;
      } else {
        stderr_.append(buffer, static_cast<size_t>(got));
      }
    }
    return stderr_.find(text) != std::string::npos;
  }

  // Waits at most `timeout` for the process to end on its own (reading all it says); its wait
  // status, or -1 if it is still running then (it is killed).
  int WaitForExit(std::chrono::seconds timeout) {
    WaitForText(std::string(1, '\0'), timeout);  // text never written: reads until it closes
    const auto deadline = Clock::now() + timeout;
    while (pid_ > 0) {
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        return status;
      }
      if (Clock::now() > deadline) break;
      std::this_thread::sleep_for(milliseconds(20));
    }
    Kill(SIGKILL);
    return -1;
  }

  // Sends `signal` and reaps the process; returns its wait status.
  int Kill(int signal) {
    if (pid_ <= 0) return 0;
    kill(pid_, signal);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
    return status;
  }

  const std::string& stderr_text() const { return stderr_; }

 private:
  pid_t pid_ = -1;
  int stderr_fd_ = -1;
  std::string stderr_;
};

// serve-gige on `set_dir` at 127.0.0.1 with `extra` options.
class ServerProcess : public RaycalProcess {
 public:
  ServerProcess(const std::string& set_dir, const std::vector<std::string>& extra)
      : RaycalProcess(Args(set_dir, extra)) {}

 private:
  static std::vector<std::string> Args(const std::string& set_dir,
                                       const std::vector<std::string>& extra) {
    std::vector<std::string> args = {"serve-gige", set_dir, "--address", "127.0.0.1"};
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  }
};

class GigeReplayTest : public ::testing::Test {
 protected:
  void SetUp() override {
    static std::string error;
    static const bool in_private_network = EnterPrivateNetwork(&error);
    if (!in_private_network) GTEST_SKIP() << "GigE Vision tests need a private network: " << error;
    set_dir_ = fs::temp_directory_path() /
               ("raycal_gige_" + std::to_string(getpid()) + "_" +
                ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(set_dir_);
  }
  void TearDown() override {
    server_.reset();
    if (!set_dir_.empty()) fs::remove_all(set_dir_);
  }

  // Writes `count` random frames as NNNN.png and reads them back as the reference.
  void WriteSet(int count, int width, int height, int type) {
    cv::RNG rng(7);
    for (int i = 0; i < count; ++i) {
      cv::Mat frame(height, width, type);
      rng.fill(frame, cv::RNG::UNIFORM, 0, type == CV_16UC1 ? 65536 : 256);
      char name[16];
      std::snprintf(name, sizeof name, "%04d.png", i);
      ASSERT_TRUE(cv::imwrite((set_dir_ / name).string(), frame));
      pngs_.push_back(cv::imread((set_dir_ / name).string(), cv::IMREAD_UNCHANGED));
    }
  }

  // Opens aravis:127.0.0.1 once `server` says it serves. The retries only absorb a control
  // packet lost to a loaded machine; the deadline ends a server that never comes up.
  std::unique_ptr<FrameSource> OpenWhenServed(ServerProcess& server) {
    if (!server.WaitForText("serving", std::chrono::seconds(30))) {
      ADD_FAILURE() << "serve-gige did not say it serves: " << server.stderr_text();
      return nullptr;
    }
    std::unique_ptr<FrameSource> source;
    Status status;
    const auto give_up = Clock::now() + std::chrono::seconds(20);
    do {
      status = OpenFrameSource("aravis:127.0.0.1", &source);
      if (status.ok()) return source;
    } while (Clock::now() < give_up);
    ADD_FAILURE() << "serve-gige serves but does not answer: " << status.ToString();
    return nullptr;
  }

  // Starts serve-gige on the set and returns a started source receiving from it.
  std::unique_ptr<FrameSource> ServeAndStart(const std::vector<std::string>& server_options) {
    server_ = std::make_unique<ServerProcess>(set_dir_.string(), server_options);
    std::unique_ptr<FrameSource> source = OpenWhenServed(*server_);
    if (source == nullptr) return nullptr;
    Status status = source->Configure({});
    if (status.ok()) status = source->Start();
    EXPECT_TRUE(status.ok()) << status.ToString();
    return status.ok() ? std::move(source) : nullptr;
  }

  int PngIndex(const cv::Mat& image) const {
    for (size_t i = 0; i < pngs_.size(); ++i) {
      if (pngs_[i].size() == image.size() && pngs_[i].type() == image.type() &&
          cv::norm(pngs_[i], image, cv::NORM_INF) == 0)
        return static_cast<int>(i);
    }
    return -1;
  }

  // Receives two rounds of the set: every frame equal to its PNG, in the set's order.
  void ExpectWholeSetTwice(FrameSource* source) {
    int previous = -1;
    std::vector<int> seen(pngs_.size(), 0);
    for (size_t i = 0; i < 2 * pngs_.size(); ++i) {
      Frame frame;
      const Status status = source->NextFrame(&frame, milliseconds(5000));
      ASSERT_TRUE(status.ok()) << status.ToString();
      const int index = PngIndex(frame.image);
      ASSERT_GE(index, 0) << "received frame " << i << " equals no PNG of the set";
      if (previous >= 0) {
        EXPECT_EQ(index, (previous + 1) % static_cast<int>(pngs_.size()));
      }
      previous = index;
      ++seen[index];
    }
    for (int count : seen) EXPECT_EQ(count, 2);
  }

  fs::path set_dir_;
  std::vector<cv::Mat> pngs_;
  std::unique_ptr<ServerProcess> server_;
};

TEST_F(GigeReplayTest, RecordedMono8SetArrivesPixelExact) {
  WriteSet(5, 640, 480, CV_8UC1);
  auto source = ServeAndStart({"--fps", "50", "--loop"});
  ASSERT_NE(source, nullptr);
  ExpectWholeSetTwice(source.get());
  EXPECT_EQ(source->Stats().failed, 0u);
  ASSERT_TRUE(source->Stop().ok());
  source.reset();
  // serve-gige ends cleanly on SIGTERM.
  const int status = server_->Kill(SIGTERM);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "wait status " << status;
}

TEST_F(GigeReplayTest, RecordedMono16SetLargerThanTheSimulatorsSensorArrivesPixelExact) {
  WriteSet(2, 2592, 1944, CV_16UC1);
  auto source = ServeAndStart({"--fps", "10", "--loop"});
  ASSERT_NE(source, nullptr);
  EXPECT_EQ(source->Info().pixel_format, "Mono16");
  EXPECT_EQ(source->Info().width, 2592);
  ExpectWholeSetTwice(source.get());
}

TEST_F(GigeReplayTest, WithoutLoopEachFrameIsServedOnceThenNoMore) {
  WriteSet(3, 320, 240, CV_8UC1);
  auto source = ServeAndStart({"--fps", "50"});
  ASSERT_NE(source, nullptr);
  for (int i = 0; i < 3; ++i) {
    Frame frame;
    const Status status = source->NextFrame(&frame, milliseconds(5000));
    ASSERT_TRUE(status.ok()) << status.ToString();
    EXPECT_EQ(PngIndex(frame.image), i);
  }
  // At 50 frames/s a fourth frame would come within 20 ms; none comes in a second.
  Frame frame;
  EXPECT_EQ(source->NextFrame(&frame, milliseconds(1000)).code(), StatusCode::kTimeout);
}

TEST_F(GigeReplayTest, KilledServerIsDeviceLostWithinTheHeartbeatBound) {
  WriteSet(3, 320, 240, CV_8UC1);
  auto source = ServeAndStart({"--fps", "50"});
  ASSERT_NE(source, nullptr);
  Frame kept;
  ASSERT_TRUE(source->NextFrame(&kept, milliseconds(5000)).ok());
  const int kept_index = PngIndex(kept.image);
  ASSERT_GE(kept_index, 0);

  server_->Kill(SIGKILL);
  const auto killed_at = Clock::now();
  // Frames still in flight, then timeouts, until the loss shows; the deadline only ends a
  // source that never notices (a failure, below), far beyond the bound asserted.
  const auto give_up = killed_at + std::chrono::seconds(30);
  Status status;
  do {
    Frame frame;
    status = source->NextFrame(&frame, milliseconds(250));
  } while ((status.ok() || status.code() == StatusCode::kTimeout ||
            status.code() == StatusCode::kIncompleteFrame) &&
           Clock::now() < give_up);
  EXPECT_EQ(status.code(), StatusCode::kDeviceLost) << status.ToString();
  // The camera's heartbeat timeout is 3 s; 3 x that is the protocol bound asserted here.
  EXPECT_LT(Clock::now() - killed_at, std::chrono::seconds(9));
  EXPECT_EQ(PngIndex(kept.image), kept_index) << "a frame delivered before the loss changed";
  EXPECT_TRUE(source->Stop().ok());
}

TEST_F(GigeReplayTest, ASerialNumberBeyondTheSixteenByteFieldIsRefused) {
  WriteSet(1, 64, 48, CV_8UC1);
  // 16 characters leave no room for the field's terminating NUL.
  ServerProcess too_long(set_dir_.string(), {"--serial", "0123456789ABCDEF"});
  const int status = too_long.WaitForExit(std::chrono::seconds(30));
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) != 0) << "wait status " << status;
  const std::string& said = too_long.stderr_text();
  EXPECT_NE(said.find("error: serial number '0123456789ABCDEF' has 16 characters"),
            std::string::npos)
      << said;
  EXPECT_EQ(said.find("serving"), std::string::npos) << said;
  EXPECT_EQ(said.find("CRITICAL"), std::string::npos) << said;
  EXPECT_EQ(std::count(said.begin(), said.end(), '\n'), 1) << "one line: " << said;

  // 15 characters fit, and the camera reports them.
  auto source = ServeAndStart({"--serial", "0123456789ABCDE"});
  ASSERT_NE(source, nullptr);
  EXPECT_NE(source->Info().device_id.find("-0123456789ABCDE"), std::string::npos)
      << source->Info().device_id;
}

TEST_F(GigeReplayTest, AFifoAmongTheFramesIsRefusedNamingIt) {
  WriteSet(1, 64, 48, CV_8UC1);
  const std::string fifo = (set_dir_ / "0001.png").string();
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  ServerProcess server(set_dir_.string(), {});
  const int status = server.WaitForExit(std::chrono::seconds(30));
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) != 0) << "wait status " << status;
  const std::string& said = server.stderr_text();
  EXPECT_NE(said.find("error: cannot replay: image '" + fifo + "' is a FIFO"), std::string::npos)
      << said;
  EXPECT_EQ(std::count(said.begin(), said.end(), '\n'), 1) << "one line: " << said;
}

TEST_F(GigeReplayTest, ASecondServerOnABusyPortIsRefusedAndTheFirstServesOn) {
  WriteSet(2, 64, 48, CV_8UC1);
  auto source = ServeAndStart({"--fps", "50", "--loop"});
  ASSERT_NE(source, nullptr);
  ServerProcess second(set_dir_.string(), {});
  const int status = second.WaitForExit(std::chrono::seconds(30));
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) != 0) << "wait status " << status;
  const std::string& said = second.stderr_text();
  EXPECT_NE(said.find("error: UDP port 3956 on '127.0.0.1' is in use"), std::string::npos) << said;
  EXPECT_EQ(said.find("serving"), std::string::npos) << said;
  Frame frame;
  const Status next = source->NextFrame(&frame, milliseconds(5000));
  EXPECT_TRUE(next.ok()) << next.ToString();
  EXPECT_GE(PngIndex(frame.image), 0);
}

// The brief's scripted session: `raycal capture` of a GigE camera with a fixed exposure and gain
// records them as the camera reports them after applying them (the simulator keeps exposure in
// whole microseconds and its gain as a raw integer, which SFNC cameras give in dB).
TEST_F(GigeReplayTest, CaptureRecordsTheExposureAndGainTheCameraApplied) {
  // A board held still at nine poses, three frames each, looped by the server.
  const testing::PinholeScene scene = testing::DefaultScene();
  int index = 0;
  for (size_t i = 0; i < 9; ++i) {
    const auto& p = testing::VariedPoses()[i];
    const cv::Mat frame = scene.Render(scene.Pose(p[0], p[1], p[2], p[3], p[4]));
    for (int k = 0; k < 3; ++k) {
      char name[16];
      std::snprintf(name, sizeof name, "%04d.png", index++);
      ASSERT_TRUE(cv::imwrite((set_dir_ / name).string(), frame));
    }
  }
  server_ = std::make_unique<ServerProcess>(set_dir_.string(),
                                            std::vector<std::string>{"--fps", "30", "--loop"});
  ASSERT_TRUE(server_->WaitForText("serving", std::chrono::seconds(30))) << server_->stderr_text();
  const std::string output = set_dir_.string() + "_capture";
  RaycalProcess capture({"capture", "--source", "aravis:127.0.0.1", "--board", scene.board.ToSpec(),
                         "-o", output, "--headless", "--exposure-us", "5000", "--gain-db", "3",
                         "--max-frames", "90"});
  const int status = capture.WaitForExit(std::chrono::seconds(120));
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0)
      << "wait status " << status << ": " << capture.stderr_text();
  CapturedSet set;
  std::string error;
  ASSERT_TRUE(ReadCapturedSet(output, &set, &error)) << error;
  fs::remove_all(output);
  EXPECT_EQ(set.source.driver, "aravis");
  EXPECT_EQ(set.source.exposure_us, 5000.0);
  EXPECT_EQ(set.source.gain_db, 3.0);
  EXPECT_EQ(set.source.exposure_mode, kExposureManual);
  EXPECT_NEAR(set.source.frames_per_second, 30.0, 0.01);
  EXPECT_EQ(set.source.trigger, "");
  EXPECT_EQ(set.width, 640);
  // Every pose is held long enough to be accepted, but a loaded machine drops frames (which breaks
  // stillness), so only some of the nine are sure to be; the calibration (exit 0) needs three.
  EXPECT_GE(set.frames.size(), 3u) << capture.stderr_text();
  for (const FrameRecord& frame : set.frames) EXPECT_TRUE(frame.detection.has_value());
  EXPECT_NE(capture.stderr_text().find("ended after --max-frames 90"), std::string::npos)
      << capture.stderr_text();
}

// --trigger software: the session asks for each frame; the set records the trigger.
TEST_F(GigeReplayTest, CaptureWithTheSoftwareTriggerGetsAFramePerRequest) {
  WriteSet(3, 320, 240, CV_8UC1);
  server_ = std::make_unique<ServerProcess>(set_dir_.string(),
                                            std::vector<std::string>{"--fps", "5", "--loop"});
  ASSERT_TRUE(server_->WaitForText("serving", std::chrono::seconds(30))) << server_->stderr_text();
  const std::string output = set_dir_.string() + "_triggered";
  RaycalProcess capture({"capture", "--source", "aravis:127.0.0.1", "--board",
                         "checkerboard:9x6:0.03", "-o", output, "--headless", "--trigger",
                         "software", "--max-frames", "8"});
  const int status = capture.WaitForExit(std::chrono::seconds(60));
  // Random frames show no board: nothing to calibrate (exit 1), but the session ran to its end.
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 1)
      << "wait status " << status << ": " << capture.stderr_text();
  EXPECT_NE(capture.stderr_text().find("ended after --max-frames 8"), std::string::npos)
      << capture.stderr_text();
  CapturedSet set;
  std::string error;
  ASSERT_TRUE(ReadCapturedSet(output, &set, &error)) << error;
  fs::remove_all(output);
  EXPECT_EQ(set.source.trigger, "software");
  EXPECT_TRUE(set.frames.empty());
}

}  // namespace
}  // namespace raycal
