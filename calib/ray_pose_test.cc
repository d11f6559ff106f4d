#include "calib/ray_pose.h"

#include <gtest/gtest.h>

#include <random>

#include "calib/testing/synthetic_scene.h"

namespace raycal {
namespace {

Eigen::Vector3d OnBoard(const Eigen::Vector2d& x) { return Eigen::Vector3d(x.x(), x.y(), 0.0); }

// The rays that see a synthetic view's points (camera frame = ref frame) and the points.
struct ViewRays {
  std::vector<Ray> rays;
  std::vector<Eigen::Vector3d> x_in_board;
  Eigen::Isometry3d ref_from_board;
};

std::vector<ViewRays> RaysOfViews(const std::string& camera_name, int num_images) {
  std::string error;
  SyntheticRigOptions options;
  options.num_images = num_images;
  SyntheticScene scene;
  EXPECT_TRUE(MakeSyntheticScene(camera_name, kTestBoardSpec, options, 0.0, 0, &scene, &error))
      << error;
  std::vector<ViewRays> out;
  for (const SyntheticView& view : scene.views) {
    ViewRays v;
    v.ref_from_board = view.cam_from_board;
    for (const Match& m : view.matches.matches) {
      Ray ray;
      if (!scene.camera->Unproject(m.pixel, &ray)) continue;
      v.rays.push_back(ray);
      v.x_in_board.push_back(OnBoard(m.x_in_board));
    }
    out.push_back(v);
  }
  return out;
}

class ThreeRayPoseTest : public testing::TestWithParam<std::string> {};

// Every returned pose puts the three points on their rays' lines, and the true pose is among them.
TEST_P(ThreeRayPoseTest, TruePoseIsAmongTheSolutions) {
  const std::vector<ViewRays> views = RaysOfViews(GetParam(), 8);
  ASSERT_FALSE(views.empty());
  std::mt19937 rng(3);
  int trials = 0;
  for (const ViewRays& view : views) {
    std::uniform_int_distribution<int> pick(0, static_cast<int>(view.rays.size()) - 1);
    for (int t = 0; t < 10; ++t) {
      const int i = pick(rng), j = pick(rng), k = pick(rng);
      const Eigen::Vector3d e1 = view.x_in_board[j] - view.x_in_board[i];
      const Eigen::Vector3d e2 = view.x_in_board[k] - view.x_in_board[i];
      if (e1.cross(e2).norm() < 0.02 * 0.02) continue;  // skip (nearly) collinear triples
      ++trials;
      std::vector<Eigen::Isometry3d> solutions;
      const int count = SolveThreeRayPose(
          {view.rays[i], view.rays[j], view.rays[k]},
          {view.x_in_board[i], view.x_in_board[j], view.x_in_board[k]}, &solutions);
      ASSERT_EQ(count, static_cast<int>(solutions.size()));
      ASSERT_GE(count, 1);
      ASSERT_LE(count, 8);
      double best = 1e9;
      for (const Eigen::Isometry3d& pose : solutions) {
        for (int idx : {i, j, k})
          EXPECT_LT(view.rays[idx].DistanceTo(pose * view.x_in_board[idx]), 1e-9);
        best = std::min(best, RotationErrorRad(pose, view.ref_from_board) +
                                  (pose.translation() - view.ref_from_board.translation()).norm());
      }
      EXPECT_LT(best, 1e-9) << GetParam() << " trial " << trials << " with " << count
                            << " solutions";
    }
  }
  EXPECT_GE(trials, 40);
}

INSTANTIATE_TEST_SUITE_P(Cameras, ThreeRayPoseTest,
                         testing::Values("pinhole", "fisheye", "hypercata", "spherecata", "rig3"));

// For central rays the solutions come in pairs reflected through the centre (depths l and -l).
TEST(ThreeRayPose, CentralSolutionsComeInReflectedPairs) {
  const Eigen::Vector3d centre(0.1, -0.2, 0.3);
  const Eigen::Isometry3d ref_from_board =
      Eigen::Translation3d(0.05, 0.02, 0.8) *
      Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 0.5).normalized());
  const std::array<Eigen::Vector3d, 3> x = {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.2, 0, 0),
                                            Eigen::Vector3d(0.05, 0.15, 0)};
  std::array<Ray, 3> rays;
  for (int i = 0; i < 3; ++i) rays[i] = {centre, (ref_from_board * x[i] - centre).normalized()};
  std::vector<Eigen::Isometry3d> solutions;
  const int count = SolveThreeRayPose(rays, x, &solutions);
  ASSERT_GE(count, 2);
  ASSERT_EQ(count % 2, 0);
  for (const Eigen::Isometry3d& pose : solutions) {
    // The reflection through the centre of this solution's points is another solution.
    bool partner = false;
    for (const Eigen::Isometry3d& other : solutions) {
      bool all = true;
      for (int i = 0; i < 3; ++i) {
        all = all && ((other * x[i] - centre) + (pose * x[i] - centre)).norm() < 1e-9;
      }
      partner = partner || all;
    }
    EXPECT_TRUE(partner);
  }
}

TEST(ThreeRayPose, CollinearPointsHaveNoSolution) {
  const std::array<Ray, 3> rays = {Ray{}, Ray{}, Ray{}};
  const std::array<Eigen::Vector3d, 3> x = {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.1, 0, 0),
                                            Eigen::Vector3d(0.2, 0, 0)};
  std::vector<Eigen::Isometry3d> solutions(3);
  EXPECT_EQ(SolveThreeRayPose(rays, x, &solutions), 0);
  EXPECT_TRUE(solutions.empty());
}

class RayPoseRansacTest : public testing::TestWithParam<std::string> {};

// 30% of the rays replaced by random ones: the pose is still exact and the outliers are named.
TEST_P(RayPoseRansacTest, RecoversThePoseWithThirtyPercentOutliers) {
  std::vector<ViewRays> views = RaysOfViews(GetParam(), 4);
  ASSERT_FALSE(views.empty());
  std::mt19937 rng(5);
  std::normal_distribution<double> normal;
  for (ViewRays& view : views) {
    const int n = static_cast<int>(view.rays.size());
    std::vector<int> expected_inliers;
    for (int i = 0; i < n; ++i) {
      if (i % 10 < 3) {
        view.rays[i].direction =
            Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
      } else {
        expected_inliers.push_back(i);
      }
    }
    Eigen::Isometry3d pose;
    std::vector<int> inliers;
    std::string error;
    ASSERT_TRUE(
        EstimatePoseFromRays(view.rays, view.x_in_board, RayPoseOptions(), &pose, &inliers, &error))
        << error;
    EXPECT_LT(RotationErrorRad(pose, view.ref_from_board), 1e-9);
    EXPECT_LT((pose.translation() - view.ref_from_board.translation()).norm(), 1e-9);
    EXPECT_EQ(inliers, expected_inliers);
  }
}

// Rays perturbed by 0.5 mrad: the pose error stays small.
TEST_P(RayPoseRansacTest, NoisyRaysGiveABoundedError) {
  std::vector<ViewRays> views = RaysOfViews(GetParam(), 4);
  std::mt19937 rng(7);
  std::normal_distribution<double> normal(0.0, 0.5e-3);
  for (ViewRays& view : views) {
    for (Ray& ray : view.rays) {
      ray.direction =
          (ray.direction + Eigen::Vector3d(normal(rng), normal(rng), normal(rng))).normalized();
    }
    Eigen::Isometry3d pose;
    std::vector<int> inliers;
    std::string error;
    ASSERT_TRUE(
        EstimatePoseFromRays(view.rays, view.x_in_board, RayPoseOptions(), &pose, &inliers, &error))
        << error;
    const double depth = view.ref_from_board.translation().norm();
    EXPECT_LT(RotationErrorRad(pose, view.ref_from_board),
              0.02);  // oblique boards: ~10x the ray noise
    EXPECT_LT((pose.translation() - view.ref_from_board.translation()).norm(), 0.01 * depth);
    EXPECT_GT(inliers.size(), 0.9 * view.rays.size());
  }
}

INSTANTIATE_TEST_SUITE_P(Cameras, RayPoseRansacTest, testing::Values("pinhole", "fisheye", "rig3"));

TEST(RayPoseRansac, ReportsBadInput) {
  const std::vector<ViewRays> views = RaysOfViews("pinhole", 1);
  ASSERT_FALSE(views.empty());
  const ViewRays& view = views[0];
  Eigen::Isometry3d pose;
  std::vector<int> inliers;
  std::string error;

  EXPECT_FALSE(EstimatePoseFromRays({view.rays.begin(), view.rays.begin() + 3},
                                    {view.x_in_board.begin(), view.x_in_board.begin() + 3},
                                    RayPoseOptions(), &pose, &inliers, &error));
  EXPECT_NE(error.find("too few"), std::string::npos) << error;

  EXPECT_FALSE(EstimatePoseFromRays(view.rays, {view.x_in_board.begin(), view.x_in_board.end() - 1},
                                    RayPoseOptions(), &pose, &inliers, &error));
  EXPECT_NE(error.find("pair up"), std::string::npos) << error;

  // The first row of the board only: collinear.
  int cols = 0;
  while (view.x_in_board[cols].y() == view.x_in_board[0].y()) ++cols;
  EXPECT_FALSE(EstimatePoseFromRays({view.rays.begin(), view.rays.begin() + cols},
                                    {view.x_in_board.begin(), view.x_in_board.begin() + cols},
                                    RayPoseOptions(), &pose, &inliers, &error));
  EXPECT_NE(error.find("collinear"), std::string::npos) << error;

  // Every ray random: no pose explains them.
  std::vector<Ray> random_rays = view.rays;
  std::mt19937 rng(11);
  std::normal_distribution<double> normal;
  for (Ray& ray : random_rays)
    ray.direction = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
  EXPECT_FALSE(EstimatePoseFromRays(random_rays, view.x_in_board, RayPoseOptions(), &pose, &inliers,
                                    &error));
  EXPECT_NE(error.find("no consensus"), std::string::npos) << error;

  RayPoseOptions bad;
  bad.confidence = 1.5;
  EXPECT_FALSE(EstimatePoseFromRays(view.rays, view.x_in_board, bad, &pose, &inliers, &error));
  EXPECT_NE(error.find("confidence"), std::string::npos) << error;
}

}  // namespace
}  // namespace raycal
