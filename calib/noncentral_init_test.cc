#include "calib/noncentral_init.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

namespace raycal {
namespace {

// A smooth, clearly non-central camera: pixel (u, v) in [-1, 1]^2 looks along (0.6 u, 0.6 v, 1)
// from an origin that moves by up to 6 cm over the image (a rig or a strong mirror). Camera frame.
Ray CameraRay(double u, double v, double non_centrality) {
  Ray ray;
  ray.origin = non_centrality * Eigen::Vector3d(0.1 * std::sin(3 * u), 0.1 * std::cos(3 * v),
                                                0.05 * std::sin(2 * u + 3 * v));
  ray.direction = Eigen::Vector3d(0.6 * u, 0.6 * v, 1.0).normalized();
  return ray;
}

Eigen::Isometry3d BoardPose(const Eigen::Vector3d& axis_angle, const Eigen::Vector3d& t) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  if (axis_angle.norm() > 0) {
    pose.linear() =
        Eigen::AngleAxisd(axis_angle.norm(), axis_angle.normalized()).toRotationMatrix();
  }
  pose.translation() = t;
  return pose;
}

struct Scene {
  std::array<Eigen::Isometry3d, 3> cam_from_board;
  std::vector<PixelTriple> triples;
};

// The board points each pixel's ray meets on three boards (board frames), plus Gaussian noise of
// noise_m on every coordinate.
Scene MakeScene(double non_centrality, double noise_m, int pixels_per_side = 15) {
  Scene scene;
  // Board z axes point away from the camera; boards about 0.4 to 0.7 m away, tilted.
  scene.cam_from_board = {BoardPose({0.1, -0.2, 0.05}, {-0.1, -0.1, 0.45}),
                          BoardPose({-0.5, 0.3, 0.2}, {-0.15, -0.05, 0.6}),
                          BoardPose({0.35, 0.45, -0.3}, {-0.05, -0.15, 0.7})};
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, noise_m);
  for (int i = 0; i < pixels_per_side; ++i) {
    for (int j = 0; j < pixels_per_side; ++j) {
      const double u = -0.5 + i / (pixels_per_side - 1.0), v = -0.5 + j / (pixels_per_side - 1.0);
      const Ray ray = CameraRay(u, v, non_centrality);
      PixelTriple triple;
      for (int k = 0; k < 3; ++k) {
        const Eigen::Isometry3d board_from_cam = scene.cam_from_board[k].inverse();
        const Eigen::Vector3d o = board_from_cam * ray.origin;
        const Eigen::Vector3d d = board_from_cam.linear() * ray.direction;
        const Eigen::Vector3d x = o - o.z() / d.z() * d;
        triple[k] = x.head<2>() + Eigen::Vector2d(noise(rng), noise(rng));
      }
      scene.triples.push_back(triple);
    }
  }
  return scene;
}

Eigen::Isometry3d TrueRefFromBoard(const Scene& scene, int k) {
  return scene.cam_from_board[0].inverse() * scene.cam_from_board[k];
}

double RotationError(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle();
}

TEST(NonCentralInit, TrueCoupledVariablesSolveEveryPixelsConstraint) {
  const Scene scene = MakeScene(1.0, 0.0);
  const CoupledMotion v =
      CoupledMotionVariables(TrueRefFromBoard(scene, 1), TrueRefFromBoard(scene, 2));
  for (const PixelTriple& t : scene.triples) {
    EXPECT_LT((TripleConstraintRows(t) * v).norm(), 1e-12 * v.norm());
  }
  // A wrong motion does not.
  const CoupledMotion wrong =
      CoupledMotionVariables(TrueRefFromBoard(scene, 2), TrueRefFromBoard(scene, 1));
  double residual = 0.0;
  for (const PixelTriple& t : scene.triples) residual += (TripleConstraintRows(t) * wrong).norm();
  EXPECT_GT(residual, 1e-3);
}

TEST(NonCentralInit, MotionsFromScaledCoupledVariablesAreExact) {
  const Scene scene = MakeScene(1.0, 0.0);
  const Eigen::Isometry3d m1 = TrueRefFromBoard(scene, 1), m2 = TrueRefFromBoard(scene, 2);
  for (double scale : {3.7, -0.2}) {
    Eigen::Isometry3d r1, r2;
    std::string error;
    // The sign of c (the mirror) is the z sign: one of the two is the truth.
    double best = 1e9;
    for (double z_sign : {1.0, -1.0}) {
      ASSERT_TRUE(
          MotionsFromCoupled(scale * CoupledMotionVariables(m1, m2), z_sign, &r1, &r2, &error))
          << error;
      best = std::min(best, RotationError(r1, m1) + RotationError(r2, m2) +
                                (r1.translation() - m1.translation()).norm() +
                                (r2.translation() - m2.translation()).norm());
    }
    EXPECT_LT(best, 1e-9) << scale;
  }
}

TEST(NonCentralInit, RecoversTheMotionsExactly) {
  const Scene scene = MakeScene(1.0, 0.0);
  NonCentralInit init;
  std::string error;
  ASSERT_TRUE(InitializeNonCentral(scene.triples, {}, &init, &error)) << error;
  EXPECT_TRUE(init.ref_from_board[0].isApprox(Eigen::Isometry3d::Identity()));
  for (int k = 1; k < 3; ++k) {
    const Eigen::Isometry3d truth = TrueRefFromBoard(scene, k);
    EXPECT_LT(RotationError(init.ref_from_board[k], truth), 1e-9) << k;
    EXPECT_LT((init.ref_from_board[k].translation() - truth.translation()).norm(), 1e-9) << k;
  }
  // The line fit's RMS is the square root of an eigenvalue: 1e-9 m is its floor.
  EXPECT_LT(init.rms_m, 1e-8);
  EXPECT_LT(init.null_ratio, 1e-6);
}

TEST(NonCentralInit, NoiseGivesCloseMotions) {
  // 0.2 mm on the board points (about 0.1 px on a 30 mm square seen by 15 px).
  const Scene scene = MakeScene(1.0, 2e-4, 25);
  NonCentralInit init;
  std::string error;
  ASSERT_TRUE(InitializeNonCentral(scene.triples, {}, &init, &error)) << error;
  for (int k = 1; k < 3; ++k) {
    const Eigen::Isometry3d truth = TrueRefFromBoard(scene, k);
    EXPECT_LT(RotationError(init.ref_from_board[k], truth), 0.05) << k;
    EXPECT_LT((init.ref_from_board[k].translation() - truth.translation()).norm(), 0.03) << k;
  }
}

TEST(NonCentralInit, CentralCameraIsRefusedAsDegenerate) {
  const Scene scene = MakeScene(0.0, 0.0);
  NonCentralInit init;
  std::string error;
  EXPECT_FALSE(InitializeNonCentral(scene.triples, {}, &init, &error));
  EXPECT_NE(error.find("central"), std::string::npos) << error;
}

TEST(NonCentralInit, TooFewTriplesAreRefused) {
  Scene scene = MakeScene(1.0, 0.0);
  scene.triples.resize(10);
  NonCentralInit init;
  std::string error;
  EXPECT_FALSE(InitializeNonCentral(scene.triples, {}, &init, &error));
  EXPECT_NE(error.find("too few"), std::string::npos) << error;
}

TEST(NonCentralInit, FitLineAndClosestPoint) {
  const Ray a{{0, 0, 0}, Eigen::Vector3d(1, 0, 0)};
  const Ray b{{0, 1, 1}, Eigen::Vector3d(0, 1, 0)};
  const Eigen::Vector3d c = ClosestPointToLines({a, b});
  EXPECT_LT((c - Eigen::Vector3d(0, 0, 0.5)).norm(), 1e-12);
  double rms = 1.0;
  const Ray line = FitLine({{1, 2, 3}, {2, 3, 4}, {4, 5, 6}}, &rms);
  EXPECT_LT(rms, 1e-12);
  EXPECT_NEAR(std::abs(line.direction.dot(Eigen::Vector3d(1, 1, 1).normalized())), 1.0, 1e-12);
}

}  // namespace
}  // namespace raycal
