#include "calib/generic_camera.h"

#include <cmath>
#include <random>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

namespace raycal {
namespace {

// A pinhole direction field: the truth the interpolant must reproduce.
Eigen::Vector3d PinholeDirection(const Eigen::Vector2d& pixel) {
  return Eigen::Vector3d((pixel.x() - 320.0) / 400.0, (pixel.y() - 240.0) / 400.0, 1.0).normalized();
}

double Angle(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

// A 640x480 camera whose interpolant is fitted to the pinhole field; `masked_out` cells on the
// left third are left uncalibrated.
GenericCamera FittedPinhole(bool mask_left_third) {
  GenericCamera camera;
  camera.width = 640;
  camera.height = 480;
  camera.directions = PixelSpline::Layout(640, 480, 40.0);
  std::vector<DirectionObservation> obs;
  for (double v = 0; v < 480; v += 7) {
    for (double u = 0; u < 640; u += 7) obs.push_back({{u, v}, PinholeDirection({u, v})});
  }
  std::string error;
  EXPECT_TRUE(FitDirectionSpline(obs, 1e-6, &camera.directions, &error)) << error;
  camera.mask.cell_px = 10;
  camera.mask.cols = 64;
  camera.mask.rows = 48;
  camera.mask.cells.assign(64 * 48, 1);
  if (mask_left_third) {
    for (int r = 0; r < 48; ++r) {
      for (int c = 0; c < 21; ++c) camera.mask.cells[r * 64 + c] = 0;
    }
  }
  for (int r = 0; r < 48; ++r) {
    for (int c = 0; c < 64; ++c) {
      if (!camera.mask.cells[r * 64 + c]) continue;
      RaySample s;
      s.pixel = {c * 10 + 4.5, r * 10 + 4.5};
      s.ray.direction = PinholeDirection(s.pixel);
      s.num_points = 1;
      camera.samples.push_back(s);
    }
  }
  return camera;
}

TEST(PixelSplineTest, ReproducesAffineFunctionsAndItsDerivatives) {
  PixelSpline spline = PixelSpline::Layout(100, 70, 12.0);
  EXPECT_EQ(spline.cols, 9 + 3);
  EXPECT_EQ(spline.rows, 6 + 3);
  // Control points at their Greville abscissae reproduce an affine function exactly.
  auto affine = [](double u, double v) { return Eigen::Vector3d(0.3 * u - 2.0, -0.1 * v + 0.05 * u, 7.0); };
  for (int r = 0; r < spline.rows; ++r) {
    for (int c = 0; c < spline.cols; ++c) {
      spline.control[spline.Index(c, r)] = affine(-0.5 + (c - 1) * 12.0, -0.5 + (r - 1) * 12.0);
    }
  }
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-0.5, 99.5), v(-0.5, 69.5);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector2d p(u(rng), v(rng));
    Eigen::Vector3d du, dv;
    const Eigen::Vector3d s = spline.Evaluate(p, &du, &dv);
    EXPECT_LT((s - affine(p.x(), p.y())).norm(), 1e-12);
    EXPECT_LT((du - Eigen::Vector3d(0.3, 0.05, 0.0)).norm(), 1e-12);
    EXPECT_LT((dv - Eigen::Vector3d(0.0, -0.1, 0.0)).norm(), 1e-12);
    const PixelSpline::Support support = spline.SupportAt(p);
    double sum = 0.0;
    for (double w : support.weight) sum += w;
    EXPECT_NEAR(sum, 1.0, 1e-12);
  }
}

TEST(PixelSplineTest, FitFollowsASmoothDirectionField) {
  const GenericCamera camera = FittedPinhole(false);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0.0, 639.0), v(0.0, 479.0);
  double worst = 0.0;
  for (int i = 0; i < 500; ++i) {
    const Eigen::Vector2d p(u(rng), v(rng));
    Ray ray;
    ASSERT_TRUE(camera.Unproject(p, &ray));
    worst = std::max(worst, Angle(ray.direction, PinholeDirection(p)));
    EXPECT_LT(ray.origin.norm(), 1e-15);
  }
  EXPECT_LT(worst, 2e-5);  // radians; the field is not a polynomial, so not exact
}

TEST(GenericCameraTest, ProjectInvertsUnproject) {
  const GenericCamera camera = FittedPinhole(false);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 639.0), v(0.0, 479.0), depth(0.1, 20.0);
  for (int i = 0; i < 300; ++i) {
    const Eigen::Vector2d p(u(rng), v(rng));
    Ray ray;
    ASSERT_TRUE(camera.Unproject(p, &ray));
    Eigen::Vector2d q;
    ASSERT_TRUE(camera.Project(ray.At(depth(rng)), &q)) << p.transpose();
    EXPECT_LT((q - p).norm(), 1e-6) << p.transpose();
  }
}

TEST(GenericCameraTest, OutsideTheCalibratedFieldOfViewIsRefused) {
  const GenericCamera camera = FittedPinhole(true);
  Ray ray;
  EXPECT_FALSE(camera.Unproject({50.0, 200.0}, &ray));    // masked-out cell
  EXPECT_FALSE(camera.Unproject({700.0, 200.0}, &ray));   // outside the image
  EXPECT_TRUE(camera.Unproject({500.0, 200.0}, &ray));
  Eigen::Vector2d q;
  EXPECT_FALSE(camera.Project(Eigen::Vector3d(0.0, 0.0, -1.0), &q));  // behind the camera
  EXPECT_FALSE(camera.Project(Eigen::Vector3d(-5.0, 0.0, 1.0), &q));  // far left: beyond the image
  // A point seen by a masked-out pixel of the image.
  EXPECT_FALSE(camera.Project(PinholeDirection({50.0, 200.0}), &q));
  EXPECT_TRUE(camera.Project(PinholeDirection({500.0, 200.0}), &q));
  EXPECT_LT((q - Eigen::Vector2d(500.0, 200.0)).norm(), 1e-3);
}

TEST(GenericCameraTest, IsValidChecksTheParts) {
  GenericCamera camera = FittedPinhole(false);
  std::string error;
  EXPECT_TRUE(camera.IsValid(&error)) << error;
  camera.mask.cells.pop_back();
  EXPECT_FALSE(camera.IsValid(&error));
  EXPECT_NE(error.find("mask"), std::string::npos);
  camera = FittedPinhole(false);
  camera.width = 1000;
  EXPECT_FALSE(camera.IsValid(&error));
}

}  // namespace
}  // namespace raycal
