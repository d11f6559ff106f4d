#include "calib/central_init.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <tuple>

#include "calib/board_interpolation.h"
#include "calib/testing/synthetic_scene.h"

namespace raycal {
namespace {

using Scene = SyntheticScene;

Scene MakeScene(const std::string& camera_name, int num_images, uint64_t seed = 1,
                double noise_px = 0.0) {
  Scene scene;
  std::string error;
  SyntheticRigOptions options;
  options.num_images = num_images;
  options.seed = seed;
  EXPECT_TRUE(
      MakeSyntheticScene(camera_name, kTestBoardSpec, options, noise_px, 17, &scene, &error))
      << error;
  return scene;
}

Eigen::Isometry3d TrueRefFromBoard(const Scene& scene, int reference, int y) {
  return scene.views[reference].cam_from_board.inverse() * scene.views[y].cam_from_board;
}

Eigen::Vector3d TrueCentreInRef(const Scene& scene, int reference) {
  return scene.views[reference].cam_from_board.inverse().translation();
}

// Exact shared points: each of the reference's pixels' true ray cut with grid y's plane, kept where
// it lands inside the rectangle of grid y's points in front of the camera.
std::vector<SharedPoint> ExactSharedPoints(const Scene& scene, int reference, int y) {
  Eigen::Vector2d lo = scene.board.PointInBoard(0), hi = lo;
  for (const Eigen::Vector2d& p : scene.board.PointsInBoard())
    lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  const Eigen::Isometry3d board_from_cam = scene.views[y].cam_from_board.inverse();
  std::vector<SharedPoint> shared;
  for (const Match& m : scene.views[reference].matches.matches) {
    Ray ray;
    if (!scene.camera->Unproject(m.pixel, &ray)) continue;
    const Ray in_board{board_from_cam * ray.origin, board_from_cam.linear() * ray.direction};
    const double depth = -in_board.origin.z() / in_board.direction.z();
    const Eigen::Vector2d x = in_board.At(depth).head<2>();
    if (depth > 0 && (x.array() >= lo.array()).all() && (x.array() <= hi.array()).all()) {
      shared.push_back({m.x_in_board, x});
    }
  }
  return shared;
}

// The tensors of Table 1 from the true geometry (lambda = 1).
MatchingTensors TrueTensors(const Eigen::Isometry3d& ref_from_board, const Eigen::Vector3d& o) {
  const Eigen::Matrix3d r = ref_from_board.linear();
  const Eigen::Vector3d t = ref_from_board.translation();
  MatchingTensors s;
  s << r(2, 0), r(2, 1), t.z() - o.z(), o.z() * r(0, 0) - o.x() * r(2, 0),
      o.z() * r(0, 1) - o.x() * r(2, 1), o.z() * t.x() - o.x() * t.z(),
      o.z() * r(1, 0) - o.y() * r(2, 0), o.z() * r(1, 1) - o.y() * r(2, 1),
      o.z() * t.y() - o.y() * t.z();
  return s;
}

// Exact shared points of every pair of grids.
SharedPointTable AllExactSharedPoints(const Scene& scene) {
  const int n = static_cast<int>(scene.views.size());
  SharedPointTable shared(n, std::vector<std::vector<SharedPoint>>(n));
  for (int k = 0; k < n; ++k)
    for (int y = 0; y < n; ++y)
      if (k != y) shared[k][y] = ExactSharedPoints(scene, k, y);
  return shared;
}

// How many grids share enough points with `reference`.
int Sharing(const SharedPointTable& shared, int reference) {
  int sharing = 0;
  for (size_t y = 0; y < shared.size(); ++y) sharing += shared[reference][y].size() >= 12;
  return sharing;
}

class CentralInitExactTest : public testing::TestWithParam<std::string> {};

// Each step of the derivation holds on exact data: the true tensors annihilate the matches, the
// estimated ones equal them up to scale, the coupled variables and the orthonormality rows hold.
TEST_P(CentralInitExactTest, EveryStepHoldsOnExactData) {
  const Scene scene = MakeScene(GetParam(), 8);
  ASSERT_GE(scene.views.size(), 3u);
  const int reference = 0;
  const Eigen::Vector3d o = TrueCentreInRef(scene, reference);
  int checked = 0;
  for (int y = 1; y < static_cast<int>(scene.views.size()); ++y) {
    const std::vector<SharedPoint> shared = ExactSharedPoints(scene, reference, y);
    if (shared.size() < 12) continue;
    ++checked;
    const Eigen::Isometry3d ref_from_board = TrueRefFromBoard(scene, reference, y);
    const MatchingTensors truth = TrueTensors(ref_from_board, o);
    for (const SharedPoint& p : shared) {
      // Relative to the size of the terms: |s| times the largest coordinate products (~1 m^2).
      const double scale =
          truth.norm() * (1.0 + p.x_in_ref_board.squaredNorm() + p.x_in_board.squaredNorm());
      EXPECT_LT(MatchingTensorResiduals(truth, p).norm(), 1e-10 * scale);
    }
    MatchingTensors estimated;
    double conditioning = 0.0;
    std::string error;
    ASSERT_TRUE(EstimateMatchingTensors(shared, &estimated, &conditioning, &error)) << error;
    EXPECT_GT(std::abs(estimated.dot(truth.normalized())), 1.0 - 1e-10);

    const Eigen::Matrix<double, 6, 1> x = CoupledVariables(truth, o.x(), o.y());
    const Eigen::Matrix3d r = ref_from_board.linear();
    const Eigen::Vector3d t = ref_from_board.translation();
    Eigen::Matrix<double, 6, 1> expected;
    expected << o.z() * (t.x() - o.x()), o.z() * (t.y() - o.y()), o.z() * r(0, 0), o.z() * r(0, 1),
        o.z() * r(1, 0), o.z() * r(1, 1);
    EXPECT_LT((x - expected).norm(), 1e-12 * (1.0 + expected.norm()));

    const Eigen::Vector4d unknowns(o.squaredNorm(), o.x(), o.y(), 1.0);
    EXPECT_LT((OrthonormalityRows(truth) * unknowns).norm(),
              1e-12 * truth.squaredNorm() * unknowns.squaredNorm());

    const Eigen::Isometry3d pose = PoseFromTensors(estimated, o, shared);
    EXPECT_LT(RotationErrorRad(pose, ref_from_board), 1e-8);
    EXPECT_LT((pose.translation() - ref_from_board.translation()).norm(), 1e-8);
  }
  EXPECT_GE(checked, 2);
}

// Solves from exact shared points with `reference` and expects the centre and every used pose to
// equal the truth to 1e-8.
CentralInit ExpectExactSolve(const Scene& scene, const SharedPointTable& shared, int reference) {
  CentralInit init;
  std::string error;
  EXPECT_TRUE(SolveCentralFromSharedPoints(reference, shared, CentralInitOptions(), &init, &error))
      << error;
  if (init.ref_from_board.size() != scene.views.size()) return init;
  EXPECT_LT((init.centre_in_ref - TrueCentreInRef(scene, reference)).norm(), 1e-8);
  EXPECT_LT(init.polished_rms_m, 1e-9);
  int used = 0;
  for (int y = 0; y < static_cast<int>(scene.views.size()); ++y) {
    if (!init.ref_from_board[y]) {
      EXPECT_FALSE(init.unused_reason[y].empty());
      continue;
    }
    ++used;
    const Eigen::Isometry3d truth = TrueRefFromBoard(scene, reference, y);
    EXPECT_LT(RotationErrorRad(*init.ref_from_board[y], truth), 1e-8) << "grid " << y;
    EXPECT_LT((init.ref_from_board[y]->translation() - truth.translation()).norm(), 1e-8)
        << "grid " << y;
  }
  EXPECT_EQ(used, Sharing(shared, reference) + 1);
  return init;
}

// The whole solve recovers the centre and every pose to 1e-8 on exact matches, from any reference.
TEST_P(CentralInitExactTest, RecoversCentreAndPoses) {
  const Scene scene = MakeScene(GetParam(), 12);
  const SharedPointTable shared = AllExactSharedPoints(scene);
  int solved = 0;
  for (int reference = 0; reference < static_cast<int>(scene.views.size()); ++reference) {
    if (Sharing(shared, reference) < 2) continue;
    ExpectExactSolve(scene, shared, reference);
    ++solved;
  }
  EXPECT_GE(solved, 1);
}

INSTANTIATE_TEST_SUITE_P(Cameras, CentralInitExactTest,
                         testing::Values("pinhole", "fisheye", "hypercata"));

// The fisheye sees boards beyond 90 degrees off its axis: grids on both sides of the plane through
// the centre perpendicular to the axis. Each grid's sign (which side of the centre) comes from the
// half-line rule, and some exact solve includes grids on both sides of that plane.
TEST(CentralInit, SignRuleHoldsForGridsOnBothSidesOfTheCentre) {
  const Scene scene = MakeScene("fisheye", 20);
  const SharedPointTable shared = AllExactSharedPoints(scene);
  int mixed_solves = 0;
  for (int reference = 0; reference < static_cast<int>(scene.views.size()); ++reference) {
    if (Sharing(shared, reference) < 2) continue;
    const CentralInit init = ExpectExactSolve(scene, shared, reference);
    int front = 0, behind = 0;  // points of the used grids
    for (int y = 0; y < static_cast<int>(init.ref_from_board.size()); ++y) {
      if (!init.ref_from_board[y]) continue;
      for (const Match& m : scene.views[y].matches.matches) {
        const Eigen::Vector3d x_in_cam = scene.views[y].cam_from_board *
                                         Eigen::Vector3d(m.x_in_board.x(), m.x_in_board.y(), 0.0);
        (x_in_cam.z() < 0.0 ? behind : front) += 1;
      }
    }
    mixed_solves += front > 0 && behind > 0;
  }
  EXPECT_GE(mixed_solves, 1) << "no solve has grids on both sides of the centre's plane";
}

// From the detections, through the board interpolation: the reference is the grid with the largest
// overlap, and noise of 0.1..0.5 px gives small, bounded errors.
class CentralInitNoiseTest : public testing::TestWithParam<std::tuple<std::string, double>> {};

TEST_P(CentralInitNoiseTest, ErrorsStayBounded) {
  const auto [camera_name, sigma_px] = GetParam();
  const Scene scene = MakeScene(camera_name, 5, 1, sigma_px);
  const std::vector<ImageMatches>& grids = scene.noisy;
  CentralInit init;
  std::string error;
  ASSERT_TRUE(InitializeCentral(scene.board, grids, CentralInitOptions(), &init, &error)) << error;
  const int reference = init.reference;
  const double distance = scene.views[reference].cam_from_board.translation().norm();
  const double centre_error = (init.centre_in_ref - TrueCentreInRef(scene, reference)).norm();
  // Bounds about twice the errors measured with bench_calib_init (five boards in a small region of
  // the image make a weak geometry; bundle adjustment follows the initialisation).
  EXPECT_LT(centre_error, (0.005 + 0.2 * sigma_px) * distance) << camera_name << " " << sigma_px;
  int used = 0;
  for (int y = 0; y < static_cast<int>(grids.size()); ++y) {
    if (!init.ref_from_board[y]) continue;
    ++used;
    const Eigen::Isometry3d truth = TrueRefFromBoard(scene, reference, y);
    EXPECT_LT(RotationErrorRad(*init.ref_from_board[y], truth), 0.01 + 0.2 * sigma_px)
        << "grid " << y;
  }
  EXPECT_GE(used, 3);
  EXPECT_LE(init.polished_rms_m, init.linear_rms_m);
}

INSTANTIATE_TEST_SUITE_P(CamerasAndNoise, CentralInitNoiseTest,
                         testing::Combine(testing::Values("pinhole", "fisheye", "hypercata"),
                                          testing::Values(0.1, 0.5)));

// The board of opencv_charuco_tutorial: 4x6 inner corners.
constexpr char kCharucoSpec[] = "charuco:5x7:0.04:0.02:DICT_6X6_250";
constexpr double kDegree = 3.14159265358979323846 / 180.0;

// The failure of opencv_charuco_tutorial (a board on a table, the camera moved around it: planes
// within 4 degrees of one another, 0.2 px): a flat valley of centres fits the matches, so the
// solve fails and says why and what to do, with 3 and with 4 images.
TEST(CentralInit, NearlyParallelBoardsFailWithTheCauseAndTheAdvice) {
  for (int num_images : {3, 4}) {
    for (uint64_t seed = 1; seed <= 4; ++seed) {
      SyntheticScene scene;
      std::string error;
      ASSERT_TRUE(MakeNearlyParallelScene("pinhole", kCharucoSpec, num_images, 4.0 * kDegree, 0.2,
                                          seed, &scene, &error))
          << error;
      CentralInit init;
      EXPECT_FALSE(InitializeCentral(scene.board, scene.noisy, CentralInitOptions(), &init, &error))
          << num_images << " images, seed " << seed;
      EXPECT_NE(error.find("too nearly parallel"), std::string::npos) << error;
      EXPECT_NE(error.find("tilt the board by 20 to 40 degrees"), std::string::npos) << error;
    }
  }
}

// The same board and noise with planes up to 40 degrees apart: the centre is determined, its
// uncertainty well below the threshold and consistent with its error.
TEST(CentralInit, TiltedNoisyBoardsDetermineTheCentre) {
  const CentralInitOptions options;
  for (uint64_t seed = 1; seed <= 4; ++seed) {
    SyntheticScene scene;
    std::string error;
    ASSERT_TRUE(MakeNearlyParallelScene("pinhole", kCharucoSpec, 4, 40.0 * kDegree, 0.2, seed,
                                        &scene, &error))
        << error;
    CentralInit init;
    ASSERT_TRUE(InitializeCentral(scene.board, scene.noisy, options, &init, &error))
        << "seed " << seed << ": " << error;
    EXPECT_LT(init.centre_uncertainty_m,
              0.5 * options.max_centre_uncertainty * init.centre_distance_m)
        << "seed " << seed;
    const double centre_error =
        (init.centre_in_ref - TrueCentreInRef(scene, init.reference)).norm();
    EXPECT_LT(centre_error, 4.0 * init.centre_uncertainty_m) << "seed " << seed;
    EXPECT_GE(init.largest_tilt_rad, options.min_tilt_rad);
  }
}

// With few grids the linear centre can come out not real (|O|^2 < O1^2 + O2^2) on well-posed but
// noisy sets; the restarts of the polish recover it. Two sets found so with bench-like probes.
TEST(CentralInit, RestartsWhenTheLinearCentreIsNotReal) {
  for (const auto& [camera_name, noise_px, seed] :
       {std::tuple<std::string, double, uint64_t>{"fisheye", 1.0, 11}, {"hypercata", 0.5, 5}}) {
    const Scene scene = MakeScene(camera_name, 5, seed, noise_px);
    CentralInitOptions linear_only;
    linear_only.polish = false;
    CentralInit init;
    std::string error;
    ASSERT_FALSE(InitializeCentral(scene.board, scene.noisy, linear_only, &init, &error))
        << camera_name;
    ASSERT_NE(error.find("no real optical centre"), std::string::npos) << error;
    ASSERT_TRUE(InitializeCentral(scene.board, scene.noisy, CentralInitOptions(), &init, &error))
        << error;
    const double distance = TrueCentreInRef(scene, init.reference).norm();
    EXPECT_LT((init.centre_in_ref - TrueCentreInRef(scene, init.reference)).norm(), 0.1 * distance)
        << camera_name;
  }
}

TEST(CentralInit, ChoosesTheMostOverlappingReference) {
  const Scene scene = MakeScene("pinhole", 8);
  // Grid 0 of the plan overlaps several others; move later, less central grids to the front.
  std::vector<ImageMatches> grids;
  for (const SyntheticView& view : scene.views) grids.push_back(view.matches);
  std::rotate(grids.begin(), grids.begin() + 3, grids.end());
  const int n = static_cast<int>(grids.size());
  CentralInit init;
  std::string error;
  ASSERT_TRUE(InitializeCentral(scene.board, grids, CentralInitOptions(), &init, &error)) << error;
  // Overlaps counted here from the interpolators: no grid shares 12 points with more grids.
  const CentralInitOptions options;
  std::vector<BoardInterpolator> interpolators;
  for (const ImageMatches& grid : grids) interpolators.emplace_back(scene.board, grid);
  std::vector<int> sharing(n, 0);
  for (int k = 0; k < n; ++k) {
    for (int y = 0; y < n; ++y) {
      int count = 0;
      Eigen::Vector2d x;
      for (const Match& m : grids[k].matches)
        count += y != k && interpolators[y].Interpolate(m.pixel, &x);
      sharing[k] += count >= options.min_shared_points;
    }
  }
  EXPECT_EQ(sharing[init.reference], *std::max_element(sharing.begin(), sharing.end()));
  EXPECT_NE(init.reference, 0);
  int used = 0;
  for (int y = 0; y < n; ++y) {
    if (init.ref_from_board[y]) {
      ++used;
    } else {
      EXPECT_NE(init.unused_reason[y].find("shares"), std::string::npos) << init.unused_reason[y];
    }
  }
  EXPECT_EQ(used, sharing[init.reference] + 1);
}

TEST(CentralInit, ExplainsFailures) {
  const Scene scene = MakeScene("pinhole", 6);
  std::vector<ImageMatches> grids;
  for (const SyntheticView& view : scene.views) grids.push_back(view.matches);
  CentralInit init;
  std::string error;

  EXPECT_FALSE(
      InitializeCentral(scene.board, {grids[0], grids[1]}, CentralInitOptions(), &init, &error));
  EXPECT_NE(error.find("at least 3"), std::string::npos) << error;

  // Three grids far apart in the image: no overlap.
  std::vector<ImageMatches> apart = {grids[0], grids[0], grids[0]};
  for (int k = 1; k < 3; ++k)
    for (Match& m : apart[k].matches) m.pixel += Eigen::Vector2d(2000.0 * k, 0.0);
  EXPECT_FALSE(InitializeCentral(scene.board, apart, CentralInitOptions(), &init, &error));
  EXPECT_NE(error.find("only 0 grid(s)"), std::string::npos) << error;

  // All grids parallel to the reference: same rotation, other positions.
  std::vector<ImageMatches> parallel;
  for (const Eigen::Vector3d& shift :
       {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.02, 0.01, 0.1),
        Eigen::Vector3d(-0.01, 0.02, 0.2), Eigen::Vector3d(0.01, -0.02, -0.05)}) {
    Eigen::Isometry3d cam_from_board = scene.views[0].cam_from_board;
    cam_from_board.translation() += shift;
    ImageMatches grid;
    for (int id = 0; id < scene.board.NumPoints(); ++id) {
      Match m;
      m.point_id = id;
      m.x_in_board = scene.board.PointInBoard(id);
      if (scene.camera->Project(
              cam_from_board * Eigen::Vector3d(m.x_in_board.x(), m.x_in_board.y(), 0), &m.pixel))
        grid.matches.push_back(m);
    }
    parallel.push_back(grid);
  }
  EXPECT_FALSE(InitializeCentral(scene.board, parallel, CentralInitOptions(), &init, &error));
  EXPECT_NE(error.find("parallel"), std::string::npos) << error;

  CentralInitOptions bad;
  bad.min_shared_points = 3;
  EXPECT_FALSE(InitializeCentral(scene.board, grids, bad, &init, &error));
  EXPECT_NE(error.find("min_shared_points"), std::string::npos) << error;
}

}  // namespace
}  // namespace raycal
