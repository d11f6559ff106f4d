#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "calib/board.h"
#include "calib/synthetic/analytic_camera.h"
#include "calib/synthetic/synthetic_rig.h"
#include "tools/opencv_baseline.h"

namespace raycal {
int RunEvaluate(int argc, char** argv);
namespace {

int RunCommand(std::vector<std::string> args) {
  std::vector<char*> argv;
  for (std::string& arg : args) argv.push_back(arg.data());
  return RunEvaluate(static_cast<int>(argv.size()), argv.data());
}

std::vector<ImageMatches> PinholeViews(int num_images) {
  std::string error;
  auto camera = MakeAnalyticCamera("pinhole", 0, 0, &error);
  Board board;
  EXPECT_TRUE(ParseBoardSpec("checkerboard:9x6:0.03", &board, &error)) << error;
  SyntheticRigOptions options;
  options.num_images = num_images;
  std::vector<SyntheticView> views;
  EXPECT_TRUE(MakeSyntheticViews(*camera, board, options, &views, &error)) << error;
  std::vector<ImageMatches> images;
  for (const SyntheticView& view : views) images.push_back(view.matches);
  return images;
}

// The baseline's fits and held-out refits are exact on noise-free data of their own family.
TEST(OpenCvBaseline, RationalFitOfExactPinholeDataReprojectsExactly) {
  std::vector<ImageMatches> images = PinholeViews(8);
  std::string error;
  auto truth = MakeAnalyticCamera("pinhole", 0, 0, &error);
  OpenCvCamera camera;
  const std::vector<ImageMatches> train(images.begin(), images.end() - 1);
  ASSERT_TRUE(FitOpenCvCamera(OpenCvModel::kRational, train, truth->Width(), truth->Height(), {},
                              &camera, &error))
      << error;
  EXPECT_LT(camera.train_rms_px, 1e-3);
  std::vector<double> errors_px;
  ASSERT_TRUE(EvaluateOpenCvHeldOut(camera, images.back(), &errors_px, &error)) << error;
  ASSERT_EQ(errors_px.size(), images.back().matches.size());
  for (double e : errors_px) EXPECT_LT(e, 1e-3);
}

TEST(OpenCvBaseline, FitNeedsThreeImages) {
  std::vector<ImageMatches> images = PinholeViews(4);
  images.resize(2);
  OpenCvCamera camera;
  std::string error;
  EXPECT_FALSE(FitOpenCvCamera(OpenCvModel::kPinhole, images, 640, 480, {}, &camera, &error));
  EXPECT_NE(error.find("at least 3 images"), std::string::npos) << error;
}

// Unproject inverts OpenCV's projections (cv::fisheye::projectPoints itself takes theta =
// atan(r) and so stops at 90 degrees), and inverts the Kannala-Brandt polynomial beyond 90 degrees
// (where cv::fisheye::undistortPoints cannot answer).
TEST(OpenCvBaseline, UnprojectInvertsProjectBeyondNinetyDegrees) {
  OpenCvCamera fisheye;
  fisheye.model = OpenCvModel::kFisheye;
  fisheye.camera_matrix = (cv::Mat_<double>(3, 3) << 150, 0, 320, 0, 151, 240, 0, 0, 1);
  fisheye.distortion = (cv::Mat_<double>(1, 4) << 0.02, -0.01, 0.002, -0.0003);
  OpenCvCamera omnidir;
  omnidir.model = OpenCvModel::kOmnidir;
  omnidir.camera_matrix = (cv::Mat_<double>(3, 3) << 300, 0, 320, 0, 301, 240, 0, 0, 1);
  omnidir.distortion = (cv::Mat_<double>(1, 4) << -0.05, 0.01, 0.001, -0.001);
  omnidir.xi = 1.2;
  for (const OpenCvCamera* camera : {&fisheye, &omnidir}) {
    for (double theta_deg : {5.0, 45.0, 80.0, 89.0}) {
      const double theta = theta_deg * std::numbers::pi / 180.0, phi = 0.7;
      const Eigen::Vector3d ray(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi),
                                std::cos(theta));
      const Eigen::Vector2d pixel = camera->Project({ray}).front();
      Eigen::Vector3d direction;
      ASSERT_TRUE(camera->Unproject(pixel, &direction))
          << OpenCvModelName(camera->model) << " at " << theta_deg << " deg";
      EXPECT_LT((direction - ray).norm(), 1e-7)
          << OpenCvModelName(camera->model) << " at " << theta_deg << " deg";
    }
  }
  const double theta = 95.0 * std::numbers::pi / 180.0, t2 = theta * theta;
  const double theta_d = theta * (1 + t2 * (0.02 + t2 * (-0.01 + t2 * (0.002 + t2 * -0.0003))));
  Eigen::Vector3d direction;
  ASSERT_TRUE(fisheye.Unproject(Eigen::Vector2d(320 + 150 * theta_d, 240), &direction));
  EXPECT_NEAR(std::acos(direction.z()), theta, 1e-9);
  EXPECT_NEAR(direction.y(), 0.0, 1e-12);
}

// The whole synthetic evaluation on the pinhole: both methods give finite angular errors, near
// what they give today (seed 1: raycal 0.084 deg and 0.76 px, OpenCV's rational model 0.102 deg;
// the bounds are twice that, headroom for numeric changes, not for a regression of 2x).
TEST(EvaluateCommand, SyntheticPinholeGivesFiniteErrorsForBothMethods) {
  testing::internal::CaptureStdout();
  const int code = RunCommand({"evaluate", "synthetic", "--camera", "pinhole", "--images", "10",
                               "--noise", "0.3", "--step", "8"});
  const std::string out = testing::internal::GetCapturedStdout();
  ASSERT_EQ(code, 0) << out;
  const size_t row = out.find("\npinhole ");
  ASSERT_NE(row, std::string::npos) << out;
  std::istringstream line(out.substr(row + 1));
  std::string camera, model, fraction;
  double raycal_deg = NAN, raycal_px = NAN, opencv_deg = NAN, opencv_px = NAN;
  line >> camera >> model >> fraction >> raycal_deg >> raycal_px >> opencv_deg >> opencv_px;
  EXPECT_EQ(model, "rational");
  EXPECT_TRUE(std::isfinite(raycal_deg) && std::isfinite(opencv_deg)) << out;
  EXPECT_GT(raycal_deg, 0.0);
  EXPECT_LT(raycal_deg, 0.17) << out;
  EXPECT_LT(opencv_deg, 0.2) << out;
  EXPECT_LT(raycal_px, 1.5) << out;
}

TEST(EvaluateCommand, RealRejectsAMissingFolderWithAMessage) {
  testing::internal::CaptureStderr();
  const int code = RunCommand(
      {"evaluate", "real", "/nonexistent/raycal_set", "--board", "checkerboard:9x6:0.025"});
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_EQ(code, 1);
  EXPECT_NE(err.find("/nonexistent/raycal_set"), std::string::npos) << err;
}

}  // namespace
}  // namespace raycal
