#include <filesystem>
#include <fstream>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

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

TEST(DetectCommand, WritesCornersAndSkipsACorruptImage) {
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
  ASSERT_TRUE(cv::imwrite((dir / "0001.png").string(), cv::Mat(480, 640, CV_8UC1, cv::Scalar(128))));
  std::ofstream((dir / "0002.png").string()) << "not a png";
  const std::string corners = (dir / "corners.vnl").string();

  EXPECT_EQ(RunCommand({"detect", dir.string(), "--board", board.ToSpec(), "-o", corners}), 0);
  std::vector<ImageDetection> images;
  ASSERT_TRUE(ReadCornersVnl(corners, board, 640, 480, &images, &error)) << error;
  ASSERT_EQ(images.size(), 2u);  // the corrupt image is skipped
  EXPECT_EQ(images[0].filename, "0000.png");
  EXPECT_EQ(images[0].detection.points.size(), 54u);
  EXPECT_EQ(images[1].filename, "0001.png");
  EXPECT_FALSE(images[1].detection.found());

  // A correction rejecting the detection by hand.
  const std::string corrections = (dir / "corrections.json").string();
  ASSERT_TRUE(WriteFileAtomically(corrections, R"({"version": 1, "images": {"0000.png": {"reject": true}}})", &error));
  EXPECT_EQ(RunCommand({"detect", dir.string(), "--board", board.ToSpec(), "-o", corners, "--corrections", corrections}), 0);
  ASSERT_TRUE(ReadCornersVnl(corners, board, 640, 480, &images, &error)) << error;
  EXPECT_FALSE(images[0].detection.found());

  // Usage errors: no board for a plain folder, a bad board.
  EXPECT_NE(RunCommand({"detect", dir.string(), "-o", corners}), 0);
  EXPECT_NE(RunCommand({"detect", dir.string(), "--board", "checkerboard:1x", "-o", corners}), 0);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace raycal
