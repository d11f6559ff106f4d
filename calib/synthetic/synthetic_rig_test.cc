#include "calib/synthetic/synthetic_rig.h"

#include <gtest/gtest.h>

#include <cmath>

namespace raycal {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

Board Checkerboard() {
  Board board;
  std::string error;
  EXPECT_TRUE(ParseBoardSpec("checkerboard:9x6:0.03", &board, &error)) << error;
  return board;
}

std::vector<SyntheticView> Plan(const AnalyticCamera& camera, const Board& board,
                                const SyntheticRigOptions& options) {
  std::vector<SyntheticView> views;
  std::string error;
  EXPECT_TRUE(MakeSyntheticViews(camera, board, options, &views, &error)) << error;
  return views;
}

// Which pixels (every `step`-th) see the rectangle spanned by the board's points, computed here
// from the camera's rays independently of the planner.
std::vector<bool> CoveredPixels(const AnalyticCamera& camera, const Board& board,
                                const Eigen::Isometry3d& cam_from_board, int step) {
  Eigen::Vector2d lo = board.PointInBoard(0), hi = lo;
  for (const Eigen::Vector2d& p : board.PointsInBoard()) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  std::vector<bool> covered;
  const Eigen::Isometry3d board_from_cam = cam_from_board.inverse();
  for (int v = 0; v < camera.Height(); v += step) {
    for (int u = 0; u < camera.Width(); u += step) {
      Ray ray;
      bool hit = false;
      if (camera.Unproject(Eigen::Vector2d(u, v), &ray)) {
        const Ray in_board{board_from_cam * ray.origin, board_from_cam.linear() * ray.direction};
        const double depth = -in_board.origin.z() / in_board.direction.z();
        const Eigen::Vector2d x = in_board.At(depth).head<2>();
        hit = depth > 0 && (x.array() >= lo.array()).all() && (x.array() <= hi.array()).all();
      }
      covered.push_back(hit);
    }
  }
  return covered;
}

class SyntheticRigTest : public testing::TestWithParam<std::string> {};

TEST_P(SyntheticRigTest, ChainsOverlapOneByOneButNeverAllAndMatchTheProjection) {
  std::string error;
  const auto camera = MakeAnalyticCamera(GetParam(), 0, 0, &error);
  ASSERT_NE(camera, nullptr) << error;
  const Board board = Checkerboard();
  SyntheticRigOptions options;
  options.num_images = 16;
  const std::vector<SyntheticView> views = Plan(*camera, board, options);
  ASSERT_EQ(views.size(), 16u);

  std::vector<std::vector<bool>> covered;
  std::vector<bool> everywhere;
  double max_angle = 0.0;
  for (size_t k = 0; k < views.size(); ++k) {
    const SyntheticView& view = views[k];
    EXPECT_GE(view.matches.matches.size(), 0.9 * board.NumPoints());
    for (const Match& match : view.matches.matches) {
      EXPECT_TRUE(match.x_in_board.isApprox(board.PointInBoard(match.point_id)));
      const Eigen::Vector3d x_in_cam = BoardPointInCam(view.cam_from_board, match.x_in_board);
      Ray ray;
      ASSERT_TRUE(camera->Unproject(match.pixel, &ray));
      EXPECT_LT(ray.DistanceTo(x_in_cam), 1e-9);
      max_angle = std::max(max_angle, std::acos(ray.direction.z()));
    }
    covered.push_back(CoveredPixels(*camera, board, view.cam_from_board, 4));
    if (k == 0) everywhere = covered[0];
    for (size_t i = 0; i < everywhere.size(); ++i) everywhere[i] = everywhere[i] && covered[k][i];
    if (k == 0) continue;
    bool overlaps_earlier = false;
    for (size_t j = 0; j < k && !overlaps_earlier; ++j)
      for (size_t i = 0; i < covered[k].size() && !overlaps_earlier; ++i)
        overlaps_earlier = covered[k][i] && covered[j][i];
    EXPECT_TRUE(overlaps_earlier) << "view " << k;
  }
  EXPECT_EQ(std::count(everywhere.begin(), everywhere.end(), true), 0)
      << "no pixel may be covered by every view";
  if (GetParam() == "fisheye" || GetParam() == "hypercata" || GetParam() == "spherecata") {
    EXPECT_GT(max_angle, 90.0 * kDeg) << "wide cameras need boards beyond 90 degrees off axis";
  }
}

INSTANTIATE_TEST_SUITE_P(AllCameras, SyntheticRigTest,
                         testing::Values("pinhole", "wavy", "window", "fisheye", "hypercata",
                                         "spherecata", "rig3"));

// The sparse plan keeps the share of pixels seen by three boards or more under its budget (within
// the sampling difference between the planner's cells and this test's 4-pixel lattice), while the
// denser chains of the same views exceed it; every view still overlaps an earlier one.
TEST(SyntheticRig, SparseChainsKeepFewPixelsInThreeBoards) {
  std::string error;
  const Board board = Checkerboard();
  // The fisheye's image takes more boards before three overlap.
  for (const auto& [name, num_images] : {std::pair{"pinhole", 12}, std::pair{"fisheye", 24}}) {
    const auto camera = MakeAnalyticCamera(name, 0, 0, &error);
    ASSERT_NE(camera, nullptr) << error;
    auto triple_fraction = [&](const std::vector<SyntheticView>& views) {
      std::vector<int> count;
      for (size_t k = 0; k < views.size(); ++k) {
        const std::vector<bool> covered = CoveredPixels(*camera, board, views[k].cam_from_board, 4);
        count.resize(covered.size(), 0);
        for (size_t i = 0; i < covered.size(); ++i) count[i] += covered[i];
        if (k == 0) continue;
        bool overlaps_earlier = false;
        for (size_t j = 0; j < k && !overlaps_earlier; ++j) {
          const std::vector<bool> earlier =
              CoveredPixels(*camera, board, views[j].cam_from_board, 4);
          for (size_t i = 0; i < covered.size() && !overlaps_earlier; ++i)
            overlaps_earlier = covered[i] && earlier[i];
        }
        EXPECT_TRUE(overlaps_earlier) << name << " view " << k;
      }
      int seen = 0, triples = 0;
      size_t i = 0;
      for (int v = 0; v < camera->Height(); v += 4) {
        for (int u = 0; u < camera->Width(); u += 4, ++i) {
          Ray ray;
          if (!camera->Unproject(Eigen::Vector2d(u, v), &ray)) continue;
          ++seen;
          triples += count[i] >= 3;
        }
      }
      return static_cast<double>(triples) / seen;
    };
    SyntheticRigOptions options;
    options.num_images = num_images;
    options.plan = PosePlan::kSparseChains;
    options.max_triple_fraction = 0.1;
    const std::vector<SyntheticView> sparse = Plan(*camera, board, options);
    ASSERT_EQ(sparse.size(), static_cast<size_t>(num_images));
    const double sparse_fraction = triple_fraction(sparse);
    EXPECT_LE(sparse_fraction, 0.1 + 0.02) << name;
    EXPECT_GT(sparse_fraction, 0.0) << name << ": the first three views share a region";
    options.plan = PosePlan::kOverlappingChains;
    EXPECT_GT(triple_fraction(Plan(*camera, board, options)), sparse_fraction + 0.02) << name;
  }
}

TEST(SyntheticRig, SparseChainsThatCannotFitAreAnError) {
  std::string error;
  const auto camera = MakeAnalyticCamera("pinhole", 0, 0, &error);
  std::vector<SyntheticView> views;
  SyntheticRigOptions options;
  options.num_images = 40;
  options.plan = PosePlan::kSparseChains;
  options.max_triple_fraction = 0.05;
  EXPECT_FALSE(MakeSyntheticViews(*camera, Checkerboard(), options, &views, &error));
  EXPECT_NE(error.find("at most 5% of the pixels seen by three boards"), std::string::npos)
      << error;
  options.max_triple_fraction = 1.5;
  EXPECT_FALSE(MakeSyntheticViews(*camera, Checkerboard(), options, &views, &error));
  EXPECT_NE(error.find("must be in [0, 1]"), std::string::npos) << error;
}

TEST(SyntheticRig, PlansAreDeterministicPerSeed) {
  std::string error;
  const auto camera = MakeAnalyticCamera("fisheye", 0, 0, &error);
  SyntheticRigOptions options;
  options.num_images = 6;
  const auto a = Plan(*camera, Checkerboard(), options);
  const auto b = Plan(*camera, Checkerboard(), options);
  options.seed = 2;
  const auto c = Plan(*camera, Checkerboard(), options);
  ASSERT_EQ(a.size(), 6u);
  ASSERT_EQ(c.size(), 6u);
  for (size_t k = 0; k < a.size(); ++k) {
    EXPECT_TRUE(a[k].cam_from_board.isApprox(b[k].cam_from_board, 0.0));
  }
  EXPECT_FALSE(a[5].cam_from_board.isApprox(c[5].cam_from_board, 1e-6));
  EXPECT_EQ(a[3].matches.name, "0003.png");
}

TEST(SyntheticRig, TiltsReachSixtyDegrees) {
  std::string error;
  const auto camera = MakeAnalyticCamera("pinhole", 0, 0, &error);
  SyntheticRigOptions options;
  options.num_images = 30;
  double max_tilt = 0.0;
  for (const SyntheticView& view : Plan(*camera, Checkerboard(), options)) {
    const Eigen::Vector3d centre = view.cam_from_board.translation().normalized();
    const double tilt = std::acos(view.cam_from_board.linear().col(2).dot(centre));
    EXPECT_LT(tilt, 65.0 * kDeg);
    max_tilt = std::max(max_tilt, tilt);
  }
  EXPECT_GT(max_tilt, 35.0 * kDeg);
}

TEST(SyntheticRig, TurntableTurnsAboutOneAxisByEvenSteps) {
  std::string error;
  const auto camera = MakeAnalyticCamera("spherecata", 0, 0, &error);
  SyntheticRigOptions options;
  options.num_images = 9;
  options.plan = PosePlan::kTurntable;
  const auto views = Plan(*camera, Checkerboard(), options);
  ASSERT_EQ(views.size(), 9u);
  Eigen::Vector3d first_axis = Eigen::Vector3d::Zero();
  for (size_t k = 1; k < views.size(); ++k) {
    // The motion between consecutive positions: the same rotation about the same axis.
    const Eigen::Isometry3d step = views[k].cam_from_board * views[k - 1].cam_from_board.inverse();
    const Eigen::AngleAxisd turn(step.linear());
    EXPECT_NEAR(turn.angle(), options.turntable_span_rad / 8, 1e-9);
    if (k == 1) first_axis = turn.axis();
    EXPECT_GT(turn.axis().dot(first_axis), 1.0 - 1e-9);
    // Pure rotation about a fixed line: the translation has no component along the axis.
    EXPECT_NEAR(step.translation().dot(turn.axis()), 0.0, 1e-9);
  }
}

TEST(SyntheticRig, ImpossibleRequestsAreErrors) {
  std::string error;
  const auto camera = MakeAnalyticCamera("pinhole", 0, 0, &error);
  std::vector<SyntheticView> views;
  SyntheticRigOptions options;
  options.num_images = 0;
  EXPECT_FALSE(MakeSyntheticViews(*camera, Checkerboard(), options, &views, &error));
  EXPECT_NE(error.find("number of synthetic images"), std::string::npos) << error;
  options.num_images = 5;
  options.plan = PosePlan::kTurntable;
  options.turntable_span_rad = 179.0 * kDeg;
  EXPECT_FALSE(MakeSyntheticViews(*camera, Checkerboard(), options, &views, &error));
  EXPECT_NE(error.find("turntable position"), std::string::npos) << error;
}

}  // namespace
}  // namespace raycal
