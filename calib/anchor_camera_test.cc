#include "calib/anchor_camera.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "calib/ground_truth_error.h"
#include "calib/testing/synthetic_scene.h"

namespace raycal {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

// Directions at angles off the axis up to max_angle_rad, all around it.
std::vector<Eigen::Vector3d> DirectionsUpTo(double max_angle_rad) {
  std::vector<Eigen::Vector3d> directions;
  for (double theta = 0.0; theta <= max_angle_rad; theta += max_angle_rad / 10.0) {
    for (double phi = 0.0; phi < 2.0 * 3.14159; phi += 0.7) {
      directions.emplace_back(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi),
                              std::cos(theta));
    }
  }
  return directions;
}

void ExpectRoundTrip(const AnchorCamera& camera, double max_angle_rad) {
  for (const Eigen::Vector3d& d : DirectionsUpTo(max_angle_rad)) {
    Eigen::Vector2d pixel;
    ASSERT_TRUE(camera.Project(d, &pixel)) << d.transpose();
    Eigen::Vector3d back;
    ASSERT_TRUE(camera.Unproject(pixel, &back)) << pixel.transpose();
    EXPECT_LT((back - d).norm(), 1e-8) << d.transpose();
  }
}

TEST(AnchorCameraTest, UnprojectInvertsProjectBeyondNinetyDegrees) {
  AnchorCamera fisheye;
  fisheye.family = AnchorFamily::kKannalaBrandt;
  fisheye.params = {300.0, 305.0, 320.0, 240.0, 0.02, -0.004, 0.001, -0.0001, 0.0};
  ExpectRoundTrip(fisheye, 97.0 * kDeg);
  AnchorCamera mirror;
  mirror.family = AnchorFamily::kUnified;
  mirror.params = {400.0, 398.0, 321.0, 239.0, 0.8, -0.05, 0.01, 0.001, -0.002, 0.003};
  ExpectRoundTrip(mirror, 105.0 * kDeg);
  AnchorCamera pinhole = mirror;
  pinhole.params[4] = 0.0;
  ExpectRoundTrip(pinhole, 40.0 * kDeg);
  // Behind the unified model's viewpoint there is no projection.
  Eigen::Vector2d pixel;
  EXPECT_FALSE(pinhole.Project(Eigen::Vector3d(0.0, 0.0, -1.0), &pixel));
}

// 16 views of the synthetic rig at 0.3 px noise: their observations, and poses 2 degrees and a few
// centimetres off the truth to start a fit from.
void MakeAnchorScene(const std::string& camera_name, SyntheticScene* scene,
                     std::vector<PixelObservation>* observations,
                     std::vector<Eigen::Isometry3d>* start) {
  std::string error;
  SyntheticRigOptions rig;
  rig.num_images = 16;
  ASSERT_TRUE(MakeSyntheticScene(camera_name, kTestBoardSpec, rig, 0.3, 1, scene, &error)) << error;
  for (size_t g = 0; g < scene->views.size(); ++g) {
    for (const Match& m : scene->noisy[g].matches) {
      observations->push_back(
          {m.pixel, static_cast<int>(g), Eigen::Vector3d(m.x_in_board.x(), m.x_in_board.y(), 0.0)});
    }
    Eigen::Isometry3d off = scene->views[g].cam_from_board;
    off.prerotate(Eigen::AngleAxisd(2.0 * kDeg, Eigen::Vector3d(1.0, 2.0, 0.5).normalized()));
    off.translation() += Eigen::Vector3d(0.01, -0.02, 0.03);
    start->push_back(off);
  }
}

// From poses a few degrees and centimetres off, the fit puts the boards of the synthetic rig where
// they are, with a residual at the noise. (A small board's own tilt stays uncertain by tenths of a
// degree, as in any calibration; its points' positions do not.) With `bootstrap`, from no poses
// at all (BootstrapAnchorCamera).
void ExpectPosesRecovered(const std::string& camera_name, AnchorFamily expected_family,
                          double max_angle_rad, bool bootstrap = false) {
  SyntheticScene scene;
  std::vector<PixelObservation> observations;
  std::vector<Eigen::Isometry3d> start;
  ASSERT_NO_FATAL_FAILURE(MakeAnchorScene(camera_name, &scene, &observations, &start));
  std::string error;
  AnchorFit fit;
  if (bootstrap) {
    std::vector<bool> posed;
    ASSERT_TRUE(BootstrapAnchorCamera(observations, static_cast<int>(scene.views.size()),
                                      scene.camera->Width(), scene.camera->Height(), &fit, &posed,
                                      &error))
        << error;
    EXPECT_EQ(std::count(posed.begin(), posed.end(), true), static_cast<long>(posed.size()));
  } else {
    ASSERT_TRUE(FitAnchorCamera(observations, start, &fit, &error)) << error;
  }
  EXPECT_EQ(AnchorFamilyName(fit.camera.family), AnchorFamilyName(expected_family));
  EXPECT_LT(fit.rms_px, 0.3 * std::sqrt(2.0) * 1.05);
  // Each board point where the truth puts it, up to the frames' turn: the directions agree to
  // within max_angle_rad (callers: 0.8 times the angle of the 0.3 px noise at the image centre,
  // f = 140 px for the fisheye, 500 px for the pinhole), the distances to a millimetre.
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> pairs;
  double sum_distance = 0.0;
  for (const PixelObservation& o : observations) {
    const Eigen::Vector3d fitted = fit.cam_from_board[o.grid] * o.x_in_board;
    const Eigen::Vector3d truth = scene.views[o.grid].cam_from_board * o.x_in_board;
    pairs.emplace_back(fitted.normalized(), truth.normalized());
    sum_distance += std::pow(fitted.norm() - truth.norm(), 2);
  }
  const double rms_angle_rad = AlignedAngularError(pairs).rms_rad;
  const double rms_distance_m = std::sqrt(sum_distance / observations.size());
  std::cout << camera_name << ": board points " << rms_angle_rad * 1e3 << " mrad, "
            << rms_distance_m * 1e3 << " mm off\n";
  EXPECT_LT(rms_angle_rad, max_angle_rad);
  EXPECT_LT(rms_distance_m, 1e-3);
}

TEST(AnchorCameraTest, RecoversTheFisheyePoses) {
  ExpectPosesRecovered("fisheye", AnchorFamily::kKannalaBrandt, 0.8 * 0.3 / 140.0);
}

TEST(AnchorCameraTest, RecoversThePinholePoses) {
  ExpectPosesRecovered("pinhole", AnchorFamily::kUnified, 0.8 * 0.3 / 500.0);
}

// Without any pose to start from, nor any overlap used: the linear radial model poses every grid
// and the fit ends where it ends from nearly true poses.
TEST(AnchorCameraTest, BootstrapPosesThePinholeFromNothing) {
  ExpectPosesRecovered("pinhole", AnchorFamily::kUnified, 0.8 * 0.3 / 500.0, true);
}

TEST(AnchorCameraTest, BootstrapPosesTheFisheyeFromNothing) {
  ExpectPosesRecovered("fisheye", AnchorFamily::kKannalaBrandt, 0.8 * 0.3 / 140.0, true);
}

// The hyperbolic mirror: from no poses the fit ends where it ends from nearly true poses (both
// families fit it to 0.41 px at 0.3 px noise, the Kannala-Brandt one kept by its fewer parameters).
TEST(AnchorCameraTest, BootstrapPosesTheCatadioptricAsNearlyTruePosesDo) {
  SyntheticScene scene;
  std::vector<PixelObservation> observations;
  std::vector<Eigen::Isometry3d> start;
  ASSERT_NO_FATAL_FAILURE(MakeAnchorScene("hypercata", &scene, &observations, &start));
  std::string error;
  AnchorFit from_truth, from_nothing;
  ASSERT_TRUE(FitAnchorCamera(observations, start, &from_truth, &error)) << error;
  std::vector<bool> posed;
  ASSERT_TRUE(BootstrapAnchorCamera(observations, static_cast<int>(scene.views.size()),
                                    scene.camera->Width(), scene.camera->Height(), &from_nothing,
                                    &posed, &error))
      << error;
  EXPECT_EQ(std::count(posed.begin(), posed.end(), true), static_cast<long>(posed.size()));
  EXPECT_EQ(AnchorFamilyName(from_nothing.camera.family),
            AnchorFamilyName(from_truth.camera.family));
  EXPECT_NEAR(from_nothing.rms_px, from_truth.rms_px, 1e-3 * from_truth.rms_px);
  EXPECT_LT(from_nothing.rms_px, 0.3 * std::sqrt(2.0) * 1.05);
}

TEST(AnchorCameraTest, ObservationOfAMissingGridIsAnError) {
  const std::vector<PixelObservation> observations = {
      {Eigen::Vector2d(1.0, 2.0), 3, Eigen::Vector3d::Zero()}};
  AnchorFit fit;
  std::string error;
  EXPECT_FALSE(FitAnchorCamera(observations, {Eigen::Isometry3d::Identity()}, &fit, &error));
  EXPECT_NE(error.find("grid"), std::string::npos) << error;
}

}  // namespace
}  // namespace raycal
