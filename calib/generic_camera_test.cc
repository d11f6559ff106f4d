#include "calib/generic_camera.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <iostream>
#include <memory>
#include <random>

namespace raycal {
namespace {

// A pinhole direction field: the truth the interpolant must reproduce.
Eigen::Vector3d PinholeDirection(const Eigen::Vector2d& pixel) {
  return Eigen::Vector3d((pixel.x() - 320.0) / 400.0, (pixel.y() - 240.0) / 400.0, 1.0)
      .normalized();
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
  EXPECT_TRUE(FitDirectionSpline(obs, 1e-6, 0.0, &camera.directions, &error)) << error;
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
  auto affine = [](double u, double v) {
    return Eigen::Vector3d(0.3 * u - 2.0, -0.1 * v + 0.05 * u, 7.0);
  };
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

// The fit scales s onto the lifting s_z + xi |s| = 1. With xi = 0 a pinhole's field is affine,
// so even the stiffest spline (zero curvature) reproduces it, where a unit-length s would be bent
// by the penalty.
TEST(PixelSplineTest, StiffFitStaysExactOnAPinholeField) {
  std::vector<DirectionObservation> obs;
  for (double v = 0; v < 480; v += 11) {
    for (double u = 0; u < 640; u += 11) obs.push_back({{u, v}, PinholeDirection({u, v})});
  }
  EXPECT_TRUE(LiftingAdmissible(obs, 0.0));
  for (double penalty : {1e-6, 1.0, 1e4}) {
    PixelSpline spline = PixelSpline::Layout(640, 480, 80.0);
    std::string error;
    ASSERT_TRUE(FitDirectionSpline(obs, penalty, 0.0, &spline, &error)) << error;
    double worst = 0.0, worst_lift = 0.0;
    for (const DirectionObservation& o : obs) {
      const Eigen::Vector3d s = spline.Evaluate(o.pixel);
      worst = std::max(worst, Angle(s, o.direction));
      worst_lift = std::max(worst_lift, std::abs(s.z() - 1.0));
    }
    EXPECT_LT(worst, 1e-7) << "penalty " << penalty;  // radians
    EXPECT_LT(worst_lift, 1e-7) << "penalty " << penalty;
  }
}

// An equidistant fisheye's field is curved on the plane; the lifting xi = 2 straightens it (the
// cubic term of sin(theta) / (cos(theta) + xi) in theta vanishes), and then a stiff spline follows
// it far better.
TEST(PixelSplineTest, LiftingStraightensAFisheyeField) {
  auto equidistant = [](const Eigen::Vector2d& p) {
    const Eigen::Vector2d x = (p - Eigen::Vector2d(319.5, 239.5)) / 420.0;  // theta, radians
    const double theta = std::max(x.norm(), 1e-12);
    return Eigen::Vector3d(std::sin(theta) * x.x() / theta, std::sin(theta) * x.y() / theta,
                           std::cos(theta));
  };
  std::vector<DirectionObservation> obs;
  for (double v = 0; v < 480; v += 11) {
    for (double u = 0; u < 640; u += 11) obs.push_back({{u, v}, equidistant({u, v})});
  }
  // 420 px per radian: the corners at 400 px are 55 degrees off axis.
  const double xi = 2.0;
  EXPECT_TRUE(LiftingAdmissible(obs, 0.0));
  std::vector<DirectionObservation> beyond_90 = obs;
  beyond_90.push_back({{0.0, 0.0}, Eigen::Vector3d(1.0, 0.0, -0.3)});
  EXPECT_FALSE(LiftingAdmissible(beyond_90, 0.0));
  EXPECT_TRUE(LiftingAdmissible(beyond_90, 2.0));
  auto worst_angle = [&](double lifting_xi) {
    PixelSpline spline = PixelSpline::Layout(640, 480, 80.0);
    std::string error;
    EXPECT_TRUE(FitDirectionSpline(obs, 1e2, lifting_xi, &spline, &error)) << error;
    double worst = 0.0;
    for (const DirectionObservation& o : obs) {
      worst = std::max(worst, Angle(spline.Evaluate(o.pixel), o.direction));
    }
    return worst;
  };
  EXPECT_LT(3.0 * worst_angle(xi), worst_angle(0.0));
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

// A central camera projects a direction: the point's scale does not matter, from 1e-160 to 1e160
// (whose squared norms underflow to 0 and overflow to infinity).
TEST(GenericCameraTest, ProjectionIsScaleInvariant) {
  const GenericCamera camera = FittedPinhole(false);
  for (const Eigen::Vector3d& direction :
       {Eigen::Vector3d(0.0, 0.0, 1.0), Eigen::Vector3d(0.1, -0.05, 1.0),
        Eigen::Vector3d(-0.3, 0.2, 0.9)}) {
    Eigen::Vector2d at_unit;
    ASSERT_TRUE(camera.Project(direction, &at_unit)) << direction.transpose();
    for (double scale : {1e-160, 1e-20, 1e20, 1e160}) {
      Eigen::Vector2d q;
      ASSERT_TRUE(camera.Project(scale * direction, &q)) << direction.transpose() << " x " << scale;
      EXPECT_LT((q - at_unit).norm(), 1e-9) << direction.transpose() << " x " << scale;
    }
  }
  Eigen::Vector2d q;
  EXPECT_FALSE(camera.Project(Eigen::Vector3d::Zero(), &q));
}

TEST(GenericCameraTest, OutsideTheCalibratedFieldOfViewIsRefused) {
  const GenericCamera camera = FittedPinhole(true);
  Ray ray;
  EXPECT_FALSE(camera.Unproject({50.0, 200.0}, &ray));   // masked-out cell
  EXPECT_FALSE(camera.Unproject({700.0, 200.0}, &ray));  // outside the image
  EXPECT_TRUE(camera.Unproject({500.0, 200.0}, &ray));
  Eigen::Vector2d q;
  EXPECT_FALSE(camera.Project(Eigen::Vector3d(0.0, 0.0, -1.0), &q));  // behind the camera
  EXPECT_FALSE(camera.Project(Eigen::Vector3d(-5.0, 0.0, 1.0), &q));  // far left: beyond the image
  // A point seen by a masked-out pixel of the image.
  EXPECT_FALSE(camera.Project(PinholeDirection({50.0, 200.0}), &q));
  EXPECT_TRUE(camera.Project(PinholeDirection({500.0, 200.0}), &q));
  EXPECT_LT((q - Eigen::Vector2d(500.0, 200.0)).norm(), 1e-3);
}

// The pinhole of PinholeDirection as a unified camera with xi = 0 and no distortion, with its
// focal length scaled by `focal_scale` (1: exact).
AnchorCamera PinholeBase(double focal_scale) {
  AnchorCamera camera;
  camera.family = AnchorFamily::kUnified;
  camera.params = {400.0 * focal_scale, 400.0 * focal_scale, 320.0, 240.0, 0.0, 0.0, 0.0, 0.0, 0.0};
  return camera;
}

// FittedPinhole's observations on its right two thirds only, fitted as a correction to `base`.
GenericCamera PinholeOnABase(const AnchorCamera& base) {
  GenericCamera camera = FittedPinhole(true);
  auto direction_base = std::make_shared<DirectionBase>();
  direction_base->camera = base;
  camera.directions = PixelSpline::Layout(640, 480, 80.0);
  camera.directions.base = direction_base;
  std::vector<DirectionObservation> obs;
  for (double v = 0; v < 480; v += 7) {
    for (double u = 220; u < 640; u += 7) {
      obs.push_back({{u, v}, PinholeDirection({u, v}), direction_base->Value({u, v})});
    }
  }
  std::string error;
  EXPECT_TRUE(FitDirectionSpline(obs, 1.0, 0.0, &camera.directions, &error)) << error;
  return camera;
}

// With the true camera as its base, the fit's correction vanishes, and the extended reach
// answers beyond the calibrated region with the base's rays; the calibrated reach does not.
TEST(GenericCameraTest, TheBaseAnswersBeyondTheCalibratedRegion) {
  const GenericCamera camera = PinholeOnABase(PinholeBase(1.0));
  double largest = 0.0;
  for (const Eigen::Vector3d& c : camera.directions.control) largest = std::max(largest, c.norm());
  EXPECT_LT(largest, 1e-9) << "the correction to an exact base";
  for (const Eigen::Vector2d& pixel :
       {Eigen::Vector2d(50.0, 200.0), Eigen::Vector2d(5.0, 470.0), Eigen::Vector2d(500.0, 100.0)}) {
    Ray ray;
    EXPECT_TRUE(camera.Unproject(pixel, &ray, Reach::kExtended)) << pixel.transpose();
    EXPECT_LT(Angle(ray.direction, PinholeDirection(pixel)), 1e-9) << pixel.transpose();
    EXPECT_EQ(camera.Unproject(pixel, &ray), camera.mask.Contains(pixel));
    GenericCamera::ProjectOptions extended;
    extended.reach = Reach::kExtended;
    Eigen::Vector2d q;
    ASSERT_TRUE(camera.Project(PinholeDirection(pixel), extended, &q)) << pixel.transpose();
    EXPECT_LT((q - pixel).norm(), 1e-4);
    EXPECT_EQ(camera.Project(PinholeDirection(pixel), &q), camera.mask.Contains(pixel));
  }
  Ray ray;
  EXPECT_FALSE(camera.Unproject({700.0, 200.0}, &ray, Reach::kExtended));  // outside the image
  // Without a base a model is not extended.
  const GenericCamera plain = FittedPinhole(true);
  EXPECT_FALSE(plain.Extends());
  EXPECT_FALSE(plain.Unproject({50.0, 200.0}, &ray, Reach::kExtended));
}

// A base 5% off in focal length: the correction takes up the difference where there is data,
// and beyond it the field carries on smoothly instead of jumping to the base.
TEST(GenericCameraTest, TheCorrectionFollowsTheDataAndCarriesOnBeyondIt) {
  const GenericCamera camera = PinholeOnABase(PinholeBase(1.05));
  for (double u : {250.0, 400.0, 600.0}) {
    Ray ray;
    ASSERT_TRUE(camera.Unproject({u, 240.0}, &ray));
    EXPECT_LT(Angle(ray.direction, PinholeDirection({u, 240.0})), 2e-5) << u;  // 0.008 px
  }
  // 100 px beyond the data (one and a quarter knot spacings): within 0.1 px of the truth, where
  // the base alone is 5 px off (measured 0.0002 px: a focal length's correction is affine on the
  // lifting's plane, and the curvature penalty carries an affine correction on unchanged).
  Ray ray;
  ASSERT_TRUE(camera.Unproject({120.0, 240.0}, &ray, Reach::kExtended));
  const double off_px = Angle(ray.direction, PinholeDirection({120.0, 240.0})) * 400.0;
  std::cout << "100 px beyond the data: " << off_px << " px\n";
  EXPECT_LT(off_px, 0.1);
}

// Turning the field turns its base with it.
TEST(GenericCameraTest, RotateTurnsTheBaseToo) {
  GenericCamera camera = PinholeOnABase(PinholeBase(1.05));
  Ray before, after;
  ASSERT_TRUE(camera.Unproject({100.0, 50.0}, &before, Reach::kExtended));
  const Eigen::Matrix3d turn =
      Eigen::AngleAxisd(0.3, Eigen::Vector3d(1.0, 2.0, 3.0).normalized()).toRotationMatrix();
  camera.directions.Rotate(turn);
  ASSERT_TRUE(camera.Unproject({100.0, 50.0}, &after, Reach::kExtended));
  EXPECT_LT((after.direction - turn * before.direction).norm(), 1e-12);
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
