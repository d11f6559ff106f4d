// The one property suite every analytic camera runs: exact inverse round trips, the promised fields
// of view, centrality as declared.
#include "calib/synthetic/analytic_camera.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace raycal {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

std::unique_ptr<AnalyticCamera> Make(const std::string& name, int width = 0, int height = 0) {
  std::string error;
  auto camera = MakeAnalyticCamera(name, width, height, &error);
  EXPECT_NE(camera, nullptr) << error;
  return camera;
}

double AngleOffAxis(const Ray& ray) { return std::acos(std::clamp(ray.direction.z(), -1.0, 1.0)); }

class AnalyticCameraTest : public testing::TestWithParam<std::string> {};

TEST_P(AnalyticCameraTest, ProjectInvertsUnprojectOnADensePixelGrid) {
  const auto camera = Make(GetParam());
  ASSERT_NE(camera, nullptr);
  EXPECT_EQ(camera->Name(), GetParam());
  int valid = 0, total = 0;
  double worst_px = 0.0;
  // Every 3rd pixel, off the pixel centres so that sub-pixel positions are covered too, from just
  // inside the image's edge (at -0.5 exactly, rounding may put the round trip outside).
  for (double v = -0.499; v < camera->Height() - 0.5; v += 2.9) {
    for (double u = -0.499; u < camera->Width() - 0.5; u += 2.9) {
      ++total;
      const Eigen::Vector2d pixel(u, v);
      Ray ray;
      if (!camera->Unproject(pixel, &ray)) continue;
      ++valid;
      ASSERT_NEAR(ray.direction.norm(), 1.0, 1e-12);
      for (double depth : {0.5, 3.0, 40.0}) {
        Eigen::Vector2d back;
        ASSERT_TRUE(camera->Project(ray.At(depth), &back))
            << GetParam() << " pixel " << pixel.transpose() << " depth " << depth;
        worst_px = std::max(worst_px, (back - pixel).norm());
      }
    }
  }
  EXPECT_LT(worst_px, 1e-6) << GetParam();
  // Every camera sees a good part of its image; the pinhole and the rig see all of it.
  EXPECT_GT(valid, total / 2) << GetParam();
  if (GetParam() == "pinhole" || GetParam() == "rig3") {
    EXPECT_EQ(valid, total);
  }
}

TEST_P(AnalyticCameraTest, UnprojectOfProjectPassesThroughThePoint) {
  const auto camera = Make(GetParam());
  ASSERT_NE(camera, nullptr);
  std::mt19937_64 rng(7);
  std::normal_distribution<double> gauss;
  std::uniform_real_distribution<double> distance(0.2, 10.0);
  int seen = 0;
  for (int i = 0; i < 20000; ++i) {
    const Eigen::Vector3d x =
        Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)).normalized() * distance(rng);
    Eigen::Vector2d pixel;
    if (!camera->Project(x, &pixel)) continue;
    ++seen;
    EXPECT_GE(pixel.x(), -0.5);
    EXPECT_LT(pixel.y(), camera->Height() - 0.5);
    Ray ray;
    ASSERT_TRUE(camera->Unproject(pixel, &ray)) << pixel.transpose();
    EXPECT_LT(ray.DistanceTo(x), 1e-9 * x.norm()) << GetParam() << " " << x.transpose();
    EXPECT_GT(ray.direction.dot(x - ray.origin), 0.0) << "the point must lie ahead on the ray";
  }
  EXPECT_GT(seen, 1000) << GetParam();
}

TEST_P(AnalyticCameraTest, CentralityIsAsDeclared) {
  const auto camera = Make(GetParam());
  ASSERT_NE(camera, nullptr);
  double spread = 0.0;
  Eigen::Vector3d first = Eigen::Vector3d::Constant(NAN);
  for (int v = 0; v < camera->Height(); v += 7) {
    for (int u = 0; u < camera->Width(); u += 7) {
      Ray ray;
      if (!camera->Unproject(Eigen::Vector2d(u, v), &ray)) continue;
      if (camera->IsCentral()) {
        EXPECT_EQ(ray.origin.norm(), 0.0);
      } else {
        // Origins are the rays' closest points to the frame origin.
        EXPECT_NEAR(ray.origin.dot(ray.direction), 0.0, 1e-12);
      }
      if (std::isnan(first.x())) first = ray.origin;
      spread = std::max(spread, (ray.origin - first).norm());
    }
  }
  if (!camera->IsCentral()) {
    EXPECT_GT(spread, 0.005) << "metres between ray origins";
  }
}

TEST_P(AnalyticCameraTest, ImageSizeIsOverridable) {
  const auto camera = Make(GetParam(), 960, 720);
  ASSERT_NE(camera, nullptr);
  EXPECT_EQ(camera->Width(), 960);
  EXPECT_EQ(camera->Height(), 720);
  Ray ray;
  EXPECT_TRUE(
      camera->Unproject(Eigen::Vector2d(479.5 + (GetParam() == "rig3" ? 0.3 : 0), 359.5), &ray));
  EXPECT_FALSE(camera->Unproject(Eigen::Vector2d(960.0, 10.0), &ray));
  EXPECT_FALSE(camera->Unproject(Eigen::Vector2d(10.0, -0.6), &ray));
}

INSTANTIATE_TEST_SUITE_P(AllCameras, AnalyticCameraTest,
                         testing::Values("pinhole", "wavy", "window", "fisheye", "hypercata",
                                         "spherecata", "rig3"));

double FieldOfViewDeg(const AnalyticCamera& camera) {
  double max_angle = 0.0;
  for (int v = 0; v < camera.Height(); ++v) {
    for (int u = 0; u < camera.Width(); ++u) {
      Ray ray;
      if (camera.Unproject(Eigen::Vector2d(u, v), &ray)) {
        max_angle = std::max(max_angle, AngleOffAxis(ray));
      }
    }
  }
  return 2.0 * max_angle / kDeg;
}

TEST(AnalyticCamera, WideCamerasReachTheirFieldsOfViewInsideTheImage) {
  EXPECT_GE(FieldOfViewDeg(*Make("fisheye")), 190.0);
  EXPECT_GT(FieldOfViewDeg(*Make("hypercata")), 200.0);
  EXPECT_GT(FieldOfViewDeg(*Make("spherecata")), 200.0);
  // The image circle lies inside the image: the border sees nothing.
  for (const char* name : {"fisheye", "hypercata", "spherecata"}) {
    const auto camera = Make(name);
    Ray ray;
    for (int u = 0; u < camera->Width(); ++u) {
      EXPECT_FALSE(camera->Unproject(Eigen::Vector2d(u, 0), &ray)) << name << " u " << u;
      EXPECT_FALSE(camera->Unproject(Eigen::Vector2d(u, camera->Height() - 1), &ray)) << name;
    }
  }
}

TEST(AnalyticCamera, PinholeIsDistortedAndRigIsThreeCamerasFanned) {
  const auto pinhole = Make("pinhole");
  Ray ray;
  // Barrel distortion: the corner ray is wider than the undistorted pinhole's.
  ASSERT_TRUE(pinhole->Unproject(Eigen::Vector2d(0, 0), &ray));
  const auto params = pinhole->Parameters();
  const double fx = params[0].second, cx = params[2].second, cy = params[3].second;
  EXPECT_GT(std::abs(ray.direction.x() / ray.direction.z()), 1.05 * cx / fx);
  EXPECT_GT(std::abs(ray.direction.y() / ray.direction.z()), 1.05 * cy / fx);

  const auto rig = Make("rig3");
  EXPECT_EQ(rig->Width(), 3 * 640);
  Ray left, middle, right;
  ASSERT_TRUE(rig->Unproject(Eigen::Vector2d(319.5, 239.5), &left));
  ASSERT_TRUE(rig->Unproject(Eigen::Vector2d(959.5, 239.5), &middle));
  ASSERT_TRUE(rig->Unproject(Eigen::Vector2d(1599.5, 239.5), &right));
  EXPECT_LT(left.direction.x(), -0.8);
  EXPECT_NEAR(middle.direction.z(), 1.0, 1e-12);
  EXPECT_GT(right.direction.x(), 0.8);
  // The middle camera's left image edge is a plane through its centre; 1 cm outside it lies the
  // slab between the left and middle cameras, seen by neither, and 1 cm inside it is seen.
  Ray edge;
  ASSERT_TRUE(rig->Unproject(Eigen::Vector2d(639.5, 239.5), &edge));
  const Eigen::Vector3d into_middle(edge.direction.z(), 0.0, -edge.direction.x());
  Eigen::Vector2d pixel;
  EXPECT_FALSE(rig->Project(edge.At(2.0) - 0.01 * into_middle, &pixel));
  ASSERT_TRUE(rig->Project(edge.At(2.0) + 0.01 * into_middle, &pixel));
  EXPECT_GE(pixel.x(), 639.5);
  std::string error;
  EXPECT_EQ(MakeAnalyticCamera("rig3", 1000, 480, &error), nullptr);
  EXPECT_NE(error.find("divisible by 3"), std::string::npos) << error;
}

// The window keeps the pinhole's directions (the same lens behind it) and shifts each ray sideways
// by the flat plate's closed-form offset t sin(i) (1 - cos(i) / sqrt(n^2 - sin^2(i))).
TEST(AnalyticCamera, WindowShiftsThePinholesRaysByTheFlatPlateOffset) {
  const auto window = Make("window");
  const auto pinhole = Make("pinhole");
  double t = 0, n = 0, tilt_y = 0, tilt_x = 0;
  for (const auto& [name, value] : window->Parameters()) {
    if (name == "window_thickness_m") t = value;
    if (name == "window_refractive_index") n = value;
    if (name == "window_tilt_about_y_deg") tilt_y = value * kDeg;
    if (name == "window_tilt_about_x_deg") tilt_x = value * kDeg;
  }
  ASSERT_GT(t, 0.0);
  ASSERT_GT(n, 1.0);
  // z turned about y by tilt_y, then about x by tilt_x.
  const Eigen::Vector3d normal(std::sin(tilt_y), -std::sin(tilt_x) * std::cos(tilt_y),
                               std::cos(tilt_x) * std::cos(tilt_y));
  double largest_shift = 0.0;
  for (const Eigen::Vector2d& pixel : {Eigen::Vector2d(0, 0), Eigen::Vector2d(319.5, 239.5),
                                       Eigen::Vector2d(639, 100), Eigen::Vector2d(50, 470)}) {
    Ray behind, through;
    ASSERT_TRUE(window->Unproject(pixel, &behind));
    ASSERT_TRUE(pinhole->Unproject(pixel, &through));
    EXPECT_LT((behind.direction - through.direction).norm(), 1e-12);
    const double cos_i = normal.dot(behind.direction), sin_i = std::sqrt(1 - cos_i * cos_i);
    const double shift = t * sin_i * (1 - cos_i / std::sqrt(n * n - sin_i * sin_i));
    EXPECT_NEAR(behind.origin.norm(), shift, 1e-12) << pixel.transpose();
    largest_shift = std::max(largest_shift, shift);
  }
  EXPECT_GT(largest_shift, 0.002) << "metres: a few millimetres, slightly non-central";
}

TEST(AnalyticCamera, UnknownNameAndBadSizeAreErrors) {
  std::string error;
  EXPECT_EQ(MakeAnalyticCamera("kaleidoscope", 0, 0, &error), nullptr);
  EXPECT_NE(error.find("kaleidoscope"), std::string::npos);
  EXPECT_EQ(MakeAnalyticCamera("pinhole", 640, 0, &error), nullptr);
  EXPECT_NE(error.find("640x0"), std::string::npos);
}

}  // namespace
}  // namespace raycal
