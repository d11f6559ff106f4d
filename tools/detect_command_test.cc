#include <gtest/gtest.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <vector>

#include "acquire/corners_vnl.h"
#include "acquire/render/renderer.h"
#include "calib/atomic_file.h"
#include "calib/synthetic/analytic_camera.h"

namespace raycal {
int RunDetect(int argc, char** argv);
namespace {

namespace fs = std::filesystem;

int RunCommand(std::vector<std::string> args) {
  std::vector<char*> argv;
  for (std::string& arg : args) argv.push_back(arg.data());
  return RunDetect(static_cast<int>(argv.size()), argv.data());
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// Runs detect with stderr captured into *err.
int RunCapturingStderr(std::vector<std::string> args, std::string* err) {
  ::testing::internal::CaptureStderr();
  const int code = RunCommand(std::move(args));
  *err = ::testing::internal::GetCapturedStderr();
  return code;
}

TEST(DetectCommand, WritesCornersAndRefusesACorruptImage) {
  const fs::path dir = fs::path(testing::TempDir()) / "raycal_detect_command";
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::string error;
  Board board;
  ASSERT_TRUE(ParseBoardSpec("checkerboard:9x6:0.04", &board, &error));
  auto camera = MakeAnalyticCamera("pinhole", 0, 0, &error);
  Eigen::Isometry3d cam_from_board = Eigen::Isometry3d::Identity();
  cam_from_board.translation() = Eigen::Vector3d(-0.16, -0.1, 0.7);
  RenderOptions options;
  options.supersample = 2;
  const auto renderer = BoardRenderer::Create(*camera, board, options, &error);
  ASSERT_TRUE(renderer) << error;
  ASSERT_TRUE(cv::imwrite((dir / "0000.png").string(), renderer->Render(cam_from_board, 0)));
  ASSERT_TRUE(
      cv::imwrite((dir / "0001.png").string(), cv::Mat(480, 640, CV_8UC1, cv::Scalar(128))));
  std::ofstream((dir / "0002.png").string()) << "not a png";
  const std::string corners = (dir / "corners.vnl").string();

  // The corrupt image is refused, named, and nothing is written (docs/calibration.md: an input is
  // whole or refused, the same rule as `raycal calibrate`).
  std::string err;
  EXPECT_EQ(
      RunCapturingStderr({"detect", dir.string(), "--board", board.ToSpec(), "-o", corners}, &err),
      1);
  EXPECT_NE(err.find((dir / "0002.png").string()), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(corners));
  fs::remove(dir / "0002.png");

  EXPECT_EQ(RunCommand({"detect", dir.string(), "--board", board.ToSpec(), "-o", corners}), 0);
  std::vector<ImageDetection> images;
  ASSERT_TRUE(ReadCornersVnl(corners, board, 640, 480, &images, &error)) << error;
  ASSERT_EQ(images.size(), 2u);
  EXPECT_EQ(images[0].filename, "0000.png");
  EXPECT_EQ(images[0].detection.points.size(), 54u);
  EXPECT_EQ(images[1].filename, "0001.png");
  EXPECT_FALSE(images[1].detection.found());

  // "-o -": the same text on standard output.
  ::testing::internal::CaptureStdout();
  EXPECT_EQ(RunCommand({"detect", dir.string(), "--board", board.ToSpec(), "-o", "-"}), 0);
  EXPECT_EQ(::testing::internal::GetCapturedStdout(), ReadText(corners));

  // A correction rejecting the detection by hand.
  const std::string corrections = (dir / "corrections.json").string();
  ASSERT_TRUE(WriteFileAtomically(
      corrections, R"({"version": 1, "images": {"0000.png": {"reject": true}}})", &error));
  EXPECT_EQ(RunCommand({"detect", dir.string(), "--board", board.ToSpec(), "-o", corners,
                        "--corrections", corrections}),
            0);
  ASSERT_TRUE(ReadCornersVnl(corners, board, 640, 480, &images, &error)) << error;
  EXPECT_FALSE(images[0].detection.found());

  // Usage errors: no board for a plain folder, a bad board.
  EXPECT_NE(RunCommand({"detect", dir.string(), "-o", corners}), 0);
  EXPECT_NE(RunCommand({"detect", dir.string(), "--board", "checkerboard:1x", "-o", corners}), 0);
  fs::remove_all(dir);
}

TEST(DetectCommand, OutputNeverReplacesAnInputOrASpecialFile) {
  const fs::path dir = fs::path(testing::TempDir()) / "raycal_detect_outputs";
  fs::remove_all(dir);
  fs::create_directories(dir);
  ASSERT_TRUE(
      cv::imwrite((dir / "0000.png").string(), cv::Mat(480, 640, CV_8UC1, cv::Scalar(128))));
  const std::string frame = ReadText((dir / "0000.png").string());
  const std::string corrections = (dir / "corrections.json").string();
  std::ofstream(corrections) << R"({"version": 1, "images": {}})";
  const std::string spec = "checkerboard:9x6:0.04";
  std::string err;
  // The frame, the corrections file, a link to the frame.
  EXPECT_EQ(RunCapturingStderr(
                {"detect", dir.string(), "--board", spec, "-o", (dir / "0000.png").string()}, &err),
            1);
  EXPECT_NE(err.find("is an input"), std::string::npos) << err;
  EXPECT_EQ(RunCapturingStderr({"detect", dir.string(), "--board", spec, "--corrections",
                                corrections, "-o", corrections},
                               &err),
            1);
  EXPECT_NE(err.find("is an input"), std::string::npos) << err;
  fs::create_symlink(dir / "0000.png", dir / "link.vnl");
  EXPECT_EQ(RunCapturingStderr(
                {"detect", dir.string(), "--board", spec, "-o", (dir / "link.vnl").string()}, &err),
            1);
  EXPECT_NE(err.find("is an input"), std::string::npos) << err;
  // A FIFO (a write would block or feed a reader), a folder, a folder that does not exist: refused
  // before any detection (no "points" line on stderr).
  const std::string fifo = (dir / "fifo").string();
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  for (const std::string& output : {fifo, dir.string(), (dir / "missing/corners.vnl").string()}) {
    EXPECT_EQ(RunCapturingStderr({"detect", dir.string(), "--board", spec, "-o", output}, &err), 1)
        << output;
    EXPECT_NE(err.find("raycal detect: error: -o '" + output + "'"), std::string::npos) << err;
    EXPECT_EQ(err.find("points"), std::string::npos) << err;
  }
  EXPECT_EQ(ReadText((dir / "0000.png").string()), frame);
  EXPECT_TRUE(fs::is_fifo(fifo));
  EXPECT_TRUE(fs::is_symlink(dir / "link.vnl"));
  fs::remove_all(dir);
}

TEST(DetectCommand, RefusesMixedImageSizesNamingTheFile) {
  const fs::path dir = fs::path(testing::TempDir()) / "raycal_detect_sizes";
  fs::remove_all(dir);
  fs::create_directories(dir);
  ASSERT_TRUE(
      cv::imwrite((dir / "0000.png").string(), cv::Mat(480, 640, CV_8UC1, cv::Scalar(128))));
  ASSERT_TRUE(
      cv::imwrite((dir / "0001.png").string(), cv::Mat(240, 320, CV_8UC1, cv::Scalar(128))));
  std::string err;
  EXPECT_EQ(RunCapturingStderr({"detect", dir.string(), "--board", "checkerboard:9x6:0.04", "-o",
                                (dir / "corners.vnl").string()},
                               &err),
            1);
  EXPECT_NE(err.find((dir / "0001.png").string() + "' is 320x240"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(dir / "corners.vnl"));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace raycal
