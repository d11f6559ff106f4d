// The capture window under Xvfb: it opens, shows the overlay (checked on a screenshot of the
// screen for the overlay's colours), and answers the keys: A (automatic acceptance on), U (undo),
// SPACE (accept) and Q (finish). Skips when Xvfb, xdotool or ImageMagick's import is missing.
// Nothing waits a fixed time: every step polls, up to a deadline, for what it waits for (a window,
// a screenshot showing the overlay, a frame count in session.json, the status band's "auto OFF").
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <thread>
#include <utility>

#include "acquire/capture_session.h"
#include "acquire/captured_set.h"
#include "tests/capture_test_scene.h"

namespace raycal {
namespace {

using testing::DefaultScene;
using testing::PinholeScene;
using testing::TemporaryPath;

bool HaveProgram(const std::string& name) {
  return std::system(("command -v " + name + " > /dev/null 2>&1").c_str()) == 0;
}

pid_t Spawn(const std::vector<std::string>& args, const std::string& display) {
  const pid_t pid = fork();
  if (pid != 0) return pid;
  if (!display.empty()) setenv("DISPLAY", display.c_str(), 1);
  std::vector<char*> argv;
  for (const std::string& arg : args) argv.push_back(const_cast<char*>(arg.c_str()));
  argv.push_back(nullptr);
  execvp(argv[0], argv.data());
  _exit(127);
}

// Polls `done` every 100 ms until it holds or `seconds` have passed (however long each poll takes).
bool WaitFor(const std::function<bool()>& done, int seconds) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(seconds);
  while (std::chrono::steady_clock::now() < deadline) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return done();
}

int CountPixels(const cv::Mat& bgr, const std::function<bool(const cv::Vec3b&)>& test) {
  int count = 0;
  for (int v = 0; v < bgr.rows; ++v)
    for (int u = 0; u < bgr.cols; ++u) count += test(bgr.at<cv::Vec3b>(v, u)) ? 1 : 0;
  return count;
}

// How far `text` is from anything on the screenshot (0: drawn there exactly): the text as the
// status band draws it (acquire/capture_view.cc: FONT_HERSHEY_SIMPLEX at scale 0.45 for frames up
// to 765 px wide, thickness 1, light grey on dark grey), matched against the whole screenshot.
double TextDistance(const cv::Mat& shot, const std::string& text) {
  int baseline = 0;
  const cv::Size size = cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, 0.45, 1, &baseline);
  cv::Mat drawn(size.height + baseline + 4, size.width + 4, CV_8UC3, cv::Scalar(30, 30, 30));
  cv::putText(drawn, text, cv::Point(2, size.height + 2), cv::FONT_HERSHEY_SIMPLEX, 0.45,
              cv::Scalar(235, 235, 235), 1, cv::LINE_AA);
  cv::Mat score;
  cv::matchTemplate(shot, drawn, score, cv::TM_SQDIFF_NORMED);
  double best = 0.0;
  cv::minMaxLoc(score, &best);
  return best;
}

// Whether the status band says automatic acceptance is off: its "auto OFF" matches the screenshot
// better than "auto ON" does (the band's text is placed at fractions of a pixel, so neither matches
// exactly).
bool ShowsAutoOff(const cv::Mat& shot) {
  return !shot.empty() && TextDistance(shot, "auto OFF") < TextDistance(shot, "auto ON");
}

class CaptureGuiTest : public ::testing::Test {
 protected:
  void SetUp() override {
    for (const char* program : {"Xvfb", "xdotool", "import"})
      if (!HaveProgram(program))
        GTEST_SKIP() << program << " is not installed (packages xvfb, xdotool, imagemagick)";
    const char* binary_dir = std::getenv("RAYCAL_BINARY_DIR");
    if (binary_dir == nullptr) GTEST_SKIP() << "RAYCAL_BINARY_DIR is not set (run through ctest)";
    raycal_ = std::string(binary_dir) + "/bin/raycal";
    // A free display number: no socket and no lock file.
    for (int n = 91; n < 140 && display_.empty(); ++n)
      if (!std::filesystem::exists("/tmp/.X11-unix/X" + std::to_string(n)) &&
          !std::filesystem::exists("/tmp/.X" + std::to_string(n) + "-lock"))
        display_ = ":" + std::to_string(n);
    ASSERT_FALSE(display_.empty());
    xvfb_ = Spawn({"Xvfb", display_, "-screen", "0", "1024x768x24", "-nolisten", "tcp"}, "");
    const std::string socket = "/tmp/.X11-unix/X" + display_.substr(1);
    ASSERT_TRUE(WaitFor([&] { return std::filesystem::exists(socket); }, 20))
        << "Xvfb did not start";
  }
  void TearDown() override {
    if (capture_ > 0) {
      kill(capture_, SIGTERM);
      waitpid(capture_, nullptr, 0);
    }
    if (xvfb_ > 0) {
      kill(xvfb_, SIGTERM);
      waitpid(xvfb_, nullptr, 0);
    }
    if (!input_.empty()) std::filesystem::remove_all(input_);
    if (!output_.empty()) std::filesystem::remove_all(output_);
  }
  int X(const std::string& command) {
    return std::system(("DISPLAY=" + display_ + " " + command + " > /dev/null 2>&1").c_str());
  }
  cv::Mat Screenshot() {
    const std::string path = output_ + "_screen.png";
    if (X("import -window root " + path) != 0) return cv::Mat();
    cv::Mat shot = cv::imread(path, cv::IMREAD_COLOR);
    std::filesystem::remove(path);
    return shot;
  }
  size_t Accepted() {
    CapturedSet set;
    std::string error;
    return ReadCapturedSet(output_, &set, &error) ? set.frames.size() : 0;
  }

  std::string raycal_, display_, input_, output_;
  pid_t xvfb_ = -1, capture_ = -1;
};

TEST_F(CaptureGuiTest, WindowShowsTheOverlayAndAnswersKeys) {
  const PinholeScene scene = DefaultScene();
  input_ = TemporaryPath("gui_input");
  output_ = TemporaryPath("gui_output");
  {
    std::string error;
    auto writer = CapturedSetWriter::Create(input_, SourceInfo(), scene.board.ToSpec(), &error);
    ASSERT_NE(writer, nullptr) << error;
    // Three poses each with 40% of its area outside the other two: whichever of them SPACE takes
    // first, automatic acceptance finds both others new (side by side on one row, the middle
    // board would lie inside the union of the outer two and be refused when taken last).
    for (const auto& [x, y] : {std::pair{-0.1, 0.0}, std::pair{0.0, 0.06}, std::pair{0.1, 0.0}})
      ASSERT_TRUE(
          writer->AddFrame(scene.Render(scene.Pose(x, y, 0.6, 20.0)), FrameRecord(), &error))
          << error;
  }
  capture_ = Spawn({raycal_, "capture", "--source", "replay:" + input_ + "?fps=4&loop=1", "-o",
                    output_, "--manual"},
                   display_);
  ASSERT_TRUE(WaitFor([&] { return X("xdotool search --name 'raycal capture'") == 0; }, 60))
      << "the capture window did not open";
  // The window can be found by name before it is mapped, when focusing it still fails: retried.
  ASSERT_TRUE(WaitFor(
      [&] { return X("xdotool search --name 'raycal capture' windowfocus --sync") == 0; }, 60))
      << "the capture window could not be focused";

  // Manual mode: nothing accepted yet; the overlay shows detected points, the hint and the band
  // once the first frames are drawn.
  auto is = [](cv::Vec3b want) {
    return [want](const cv::Vec3b& p) {
      return std::abs(p[0] - want[0]) < 30 && std::abs(p[1] - want[1]) < 30 &&
             std::abs(p[2] - want[2]) < 30;
    };
  };
  const auto shows_overlay = [&](const cv::Mat& shot) {
    return CountPixels(shot, is({255, 0, 255})) > 100 && CountPixels(shot, is({0, 255, 0})) > 100 &&
           CountPixels(shot, is({30, 30, 30})) > 5000;
  };
  cv::Mat shot;
  WaitFor([&] { return shows_overlay(shot = Screenshot()); }, 60);
  ASSERT_FALSE(shot.empty()) << "import could not take a screenshot";
  EXPECT_GT(CountPixels(shot, is({255, 0, 255})), 100) << "no hint circle (magenta)";
  EXPECT_GT(CountPixels(shot, is({0, 255, 0})), 100) << "no joinable board points (green)";
  EXPECT_GT(CountPixels(shot, is({30, 30, 30})), 5000) << "no status band";
  EXPECT_TRUE(ShowsAutoOff(shot)) << "the status band does not say \"auto OFF\" (--manual)";
  EXPECT_EQ(Accepted(), 0u);
  // The guidance panel's diversity bars (teal while partly full) are empty before any board.
  const cv::Vec3b bar_fill(200, 160, 0);
  EXPECT_EQ(CountPixels(shot, is(bar_fill)), 0) << "diversity bars filled without a board";

  // SPACE accepts the frame in view.
  ASSERT_EQ(X("xdotool key space"), 0);
  ASSERT_TRUE(WaitFor([&] { return Accepted() == 1; }, 30)) << "SPACE did not accept";
  // Covered once: red tint (CoverageColour(1) blended half over the frame), once drawn.
  const auto red_pixels = [&] {
    return CountPixels(shot,
                       [](const cv::Vec3b& p) { return p[2] > p[1] + 50 && p[2] > p[0] + 50; });
  };
  WaitFor([&] { return !(shot = Screenshot()).empty() && red_pixels() > 5000; }, 30);
  ASSERT_FALSE(shot.empty());
  EXPECT_GT(red_pixels(), 5000) << "no coverage overlay (red)";

  // A: automatic acceptance takes the other two poses of the loop; U takes one back.
  ASSERT_EQ(X("xdotool key a"), 0);
  ASSERT_TRUE(WaitFor([&] { return Accepted() == 3; }, 30))
      << "A did not turn automatic acceptance on";
  // Three boards over the image: the x bar fills partly (a spread of 0.27 of the width of the 0.7
  // wanted), as do the y, size and tilt bars a little; not enough yet.
  WaitFor([&] { return CountPixels(shot = Screenshot(), is(bar_fill)) > 100; }, 30);
  ASSERT_FALSE(shot.empty());
  EXPECT_GT(CountPixels(shot, is(bar_fill)), 100) << "no diversity bars beside the picture";
  if (const char* keep = std::getenv("RAYCAL_KEEP_SCREENSHOT")) cv::imwrite(keep, shot);
  EXPECT_FALSE(ShowsAutoOff(shot)) << "the status band does not say \"auto ON\"";
  // Off again before U, or the loop's next frame of the undone pose would be accepted again.
  ASSERT_EQ(X("xdotool key a"), 0);
  ASSERT_TRUE(WaitFor([&] { return ShowsAutoOff(shot = Screenshot()); }, 30))
      << "A did not turn automatic acceptance off";
  ASSERT_EQ(X("xdotool key u"), 0);
  ASSERT_TRUE(WaitFor([&] { return Accepted() == 2; }, 30)) << "U did not undo";

  // Q finishes: the session ends and hands off.
  ASSERT_EQ(X("xdotool key q"), 0);
  int status = 0;
  ASSERT_TRUE(WaitFor([&] { return waitpid(capture_, &status, WNOHANG) == capture_; }, 120))
      << "Q did not finish the session";
  capture_ = -1;
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_TRUE(std::filesystem::exists(output_ + "/capture/capture.json"));
  EXPECT_EQ(Accepted(), 2u);
}

}  // namespace
}  // namespace raycal
