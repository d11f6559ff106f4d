#include "calib/bundle_adjustment.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

namespace raycal {
namespace {

Eigen::Isometry3d Pose(double rx, double ry, const Eigen::Vector3d& t) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = (Eigen::AngleAxisd(rx, Eigen::Vector3d::UnitX()) *
                   Eigen::AngleAxisd(ry, Eigen::Vector3d::UnitY()))
                      .toRotationMatrix();
  pose.translation() = t;
  return pose;
}

// Three boards seen by shared rays through the centre (0, 0, 0): each ray passes through a
// point of every board (the rays are defined by board 0's points).
CentralRayProblem ExactProblem(std::vector<Eigen::Isometry3d>* truth) {
  *truth = {Pose(0.0, 0.0, {-0.1, -0.1, 0.5}), Pose(0.3, -0.2, {-0.12, -0.08, 0.6}),
            Pose(-0.25, 0.3, {-0.1, -0.12, 0.7})};
  CentralRayProblem p;
  p.ref_from_board = *truth;
  p.grid_constant = {true, false, false};
  for (int i = 0; i < 5; ++i) {
    for (int j = 0; j < 5; ++j) {
      const Eigen::Vector3d d =
          ((*truth)[0] * Eigen::Vector3d(0.04 * i + 0.02, 0.04 * j + 0.02, 0.0)).normalized();
      const int ray = static_cast<int>(p.directions_in_ref.size());
      p.directions_in_ref.push_back(d);
      for (int g = 0; g < 3; ++g) {
        // Cut the ray with board g's plane: the board point it sees.
        const Eigen::Isometry3d board_from_ref = (*truth)[g].inverse();
        const Eigen::Vector3d o = board_from_ref.translation();
        const Eigen::Vector3d dir = board_from_ref.linear() * d;
        p.observations.push_back({ray, g, o + (-o.z() / dir.z()) * dir});
      }
    }
  }
  p.ray_constant.assign(p.directions_in_ref.size(), false);
  return p;
}

TEST(CentralRayAdjustmentTest, RecoversPerturbedPosesAndRays) {
  std::vector<Eigen::Isometry3d> truth;
  CentralRayProblem p = ExactProblem(&truth);
  std::mt19937 rng(2);
  std::normal_distribution<double> noise(0.0, 0.01);
  for (int g = 1; g < 3; ++g) {
    p.ref_from_board[g] =
        p.ref_from_board[g] * Pose(noise(rng), noise(rng), {noise(rng), noise(rng), noise(rng)});
  }
  for (Eigen::Vector3d& d : p.directions_in_ref)
    d = (d + Eigen::Vector3d(noise(rng), noise(rng), 0)).normalized();
  p.centre_constant = true;
  BundleAdjustmentOptions options;
  options.max_iterations = 200;
  BundleAdjustmentSummary summary;
  std::string error;
  ASSERT_TRUE(AdjustCentralRays(options, &p, &summary, &error)) << error;
  EXPECT_GT(summary.initial_rms, 1e-4);
  EXPECT_LT(summary.final_rms, 1e-9) << summary.BriefReport();
  for (int g = 1; g < 3; ++g) {
    EXPECT_LT((p.ref_from_board[g].translation() - truth[g].translation()).norm(), 1e-6);
  }
}

TEST(CentralRayAdjustmentTest, ReportsOutliersAndRefusesUnfixedFrames) {
  std::vector<Eigen::Isometry3d> truth;
  CentralRayProblem p = ExactProblem(&truth);
  p.observations[7].x_in_board += Eigen::Vector3d(0.02, 0.0, 0.0);
  BundleAdjustmentOptions options;
  BundleAdjustmentSummary summary;
  std::string error;
  ASSERT_TRUE(AdjustCentralRays(options, &p, &summary, &error)) << error;
  ASSERT_FALSE(summary.outliers.empty());
  EXPECT_NE(std::find(summary.outliers.begin(), summary.outliers.end(), 7), summary.outliers.end());
  p.grid_constant = {false, false, false};
  EXPECT_FALSE(AdjustCentralRays(options, &p, &summary, &error));
  p.grid_constant = {true, false, false};
  p.residual = CentralResidual::kAngle;  // with a free centre: degenerate, refused
  EXPECT_FALSE(AdjustCentralRays(options, &p, &summary, &error));
  EXPECT_NE(error.find("centre"), std::string::npos);
}

TEST(SplineAdjustmentTest, RefitsAPoseWithTheInterpolantFixed) {
  // Interpolant of a pinhole (f = 100 px, 200x150), fitted exactly enough on a dense grid.
  auto direction = [](const Eigen::Vector2d& p) {
    return Eigen::Vector3d((p.x() - 99.5) / 100.0, (p.y() - 74.5) / 100.0, 1.0).normalized();
  };
  DirectionSplineProblem problem;
  problem.directions = PixelSpline::Layout(200, 150, 10.0);
  std::vector<DirectionObservation> obs;
  for (double v = 0; v < 150; v += 2) {
    for (double u = 0; u < 200; u += 2) obs.push_back({{u, v}, direction({u, v})});
  }
  std::string error;
  ASSERT_TRUE(FitDirectionSpline(obs, 0.0, 0.0, &problem.directions, &error)) << error;
  const Eigen::Isometry3d truth = Pose(0.2, -0.1, {-0.1, -0.08, 0.5});
  for (int i = 0; i < 6; ++i) {
    for (int j = 0; j < 5; ++j) {
      const Eigen::Vector3d x_in_board(0.04 * i, 0.04 * j, 0.0);
      const Eigen::Vector3d x = truth * x_in_board;
      const Eigen::Vector2d pixel(100.0 * x.x() / x.z() + 99.5, 100.0 * x.y() / x.z() + 74.5);
      problem.observations.push_back({pixel, 0, x_in_board});
    }
  }
  problem.cam_from_board = {truth * Pose(0.02, 0.01, {0.01, -0.01, 0.02})};
  problem.grid_constant = {false};
  problem.spline_constant = true;
  BundleAdjustmentSummary summary;
  ASSERT_TRUE(AdjustDirectionSpline(BundleAdjustmentOptions{}, &problem, &summary, &error))
      << error;
  EXPECT_GT(summary.initial_rms, 1.0);  // pixels
  EXPECT_LT(summary.final_rms, 0.01);
  EXPECT_LT((problem.cam_from_board[0].translation() - truth.translation()).norm(), 1e-3);
}

}  // namespace
}  // namespace raycal
