// Circle grids on wide cameras: asymmetric grids grown on the diagonal lattice, and
// circle centres refined through a local map that follows the camera's distortion. Renders of the
// pose plan `raycal eval-detect` uses (clean, 4 x 4 supersamples), scored against their exact
// projections.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "acquire/detect/asymmetric_grower.h"
#include "acquire/detect/detector_testing.h"
#include "acquire/detect/grid_orientation.h"
#include "acquire/detector.h"
#include "acquire/render/ground_truth.h"
#include "acquire/render/renderer.h"
#include "calib/synthetic/analytic_camera.h"
#include "calib/synthetic/synthetic_rig.h"

namespace raycal {
namespace {

// One view of the plan: whether the truth sees every board point, and the detection's errors.
struct ScoredView {
  bool full_view = false;
  bool found = false;
  std::vector<double> errors_px;
};

std::vector<ScoredView> DetectPlan(const std::string& camera_name, const Board& board) {
  std::string error;
  const auto camera = MakeAnalyticCamera(camera_name, 0, 0, &error);
  EXPECT_TRUE(camera) << error;
  std::vector<SyntheticView> views;
  EXPECT_TRUE(MakeSyntheticViews(*camera, board, SyntheticRigOptions(), &views, &error)) << error;
  RenderOptions options;
  options.supersample = 4;
  options.blur_sigma_px = 0.0;
  options.noise_sigma = 0.0;
  const auto renderer = BoardRenderer::Create(*camera, board, options, &error);
  EXPECT_TRUE(renderer) << error;
  const auto detector = MakeDetector(board, {}, &error);
  EXPECT_TRUE(detector) << error;
  std::vector<ScoredView> scored;
  for (size_t i = 0; i < views.size(); ++i) {
    Detection detection;
    EXPECT_TRUE(detector->Detect(renderer->Render(views[i].cam_from_board, static_cast<int>(i)),
                                 &detection, &error));
    const GroundTruthFrame frame = MakeGroundTruthFrame(*camera, board, views[i]);
    ScoredView view;
    view.full_view = std::all_of(frame.points.begin(), frame.points.end(),
                                 [](const GroundTruthPoint& p) { return p.visible; });
    view.found = detection.found();
    const DetectionScore score = ScoreDetection(board, frame, detection);
    EXPECT_EQ(score.unseen, 0) << camera_name << " view " << i;
    view.errors_px = score.errors_px;
    scored.push_back(view);
  }
  return scored;
}

double Rms(const std::vector<ScoredView>& views) {
  double sum = 0;
  int points = 0;
  for (const ScoredView& view : views)
    for (const double e : view.errors_px) {
      sum += e * e;
      ++points;
    }
  EXPECT_GT(points, 200);
  return std::sqrt(sum / std::max(points, 1));
}

double Median(std::vector<double> values) {
  if (values.empty()) return INFINITY;
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  return values[values.size() / 2];
}

// findCirclesGrid found 11 of 17 fully visible asymmetric boards on the fisheye and 9 of 19 on the
// catadioptric camera; with the grower on the diagonal lattice every one (two of them with a
// circle missing, merged with the dark beyond the image circle). Numbered right: a board numbered
// one node off would show errors of a grid spacing at most of its points. No centre is off its
// circle: a corner blob pulled 3.6 px away by the neighbours it merged with at bright thresholds
// (catadioptric view 0) is refined again from where the other circles put it.
TEST(CircleGrid, AsymmetricGridsOnWideCamerasAreFoundAndNumbered) {
  const Board board = MakeBoard("acircles:4x11:0.02");
  for (const std::string camera_name : {"fisheye", "hypercata"}) {
    const std::vector<ScoredView> views = DetectPlan(camera_name, board);
    int full_views = 0;
    for (size_t i = 0; i < views.size(); ++i) {
      if (!views[i].full_view) continue;
      ++full_views;
      EXPECT_TRUE(views[i].found) << camera_name << " view " << i;
      if (views[i].found) {
        EXPECT_LT(Median(views[i].errors_px), 0.1) << camera_name << " view " << i;
      }
    }
    for (size_t i = 0; i < views.size(); ++i)
      for (const double e : views[i].errors_px) EXPECT_LT(e, 0.3) << camera_name << " view " << i;
    EXPECT_GE(full_views, 15) << camera_name;
  }
}

// Fisheye circle centres: 0.051 px RMS with the patch resampled through the neighbours' homography
// alone (its bias radial, towards the image centre, on the large circles halfway out), 0.026 with
// the quadratic correction of LocalMap.
TEST(CircleGrid, FisheyeCircleCentresFollowTheDistortion) {
  EXPECT_LT(Rms(DetectPlan("fisheye", MakeBoard("circles:7x5:0.05"))), 0.035);
}

// Catadioptric circle centres: 0.042 px RMS with the homography alone, 0.062 with the quadratic
// correction but a patch that reaches the dark beyond the mirror's rim (one corner circle moved by
// 1.5 px), 0.021 when such patches keep their centre.
TEST(CircleGrid, CatadioptricCircleCentresIgnoreTheDarkBeyondTheMirror) {
  const std::vector<ScoredView> views = DetectPlan("hypercata", MakeBoard("circles:7x5:0.05"));
  EXPECT_LT(Rms(views), 0.03);
  for (size_t i = 0; i < views.size(); ++i)
    for (const double e : views[i].errors_px) EXPECT_LT(e, 0.3) << "view " << i;
}

// Circles cut by the image border: their blob centres are pulled inwards (up to 1.2 px on these
// pinhole views); they are dropped, every other centre is within a few hundredths of a pixel.
TEST(CircleGrid, CirclesCutByTheImageBorderAreDropped) {
  for (const std::string spec : {"circles:7x5:0.05", "acircles:4x11:0.02"}) {
    const std::vector<ScoredView> views = DetectPlan("pinhole", MakeBoard(spec));
    for (size_t i = 0; i < views.size(); ++i)
      for (const double e : views[i].errors_px) EXPECT_LT(e, 0.15) << spec << " view " << i;
  }
}

// The image of board point `id` under a similarity (turn, optionally mirrored) plus a mild
// projective term, so the lattice is not a perfect square grid.
Eigen::Vector2d Image(const Board& board, int id, double turn, bool mirror) {
  Eigen::Vector2d x = board.PointInBoard(id) / board.square_m;
  if (mirror) x.y() = -x.y();
  const Eigen::Vector2d p = Eigen::Rotation2Dd(turn) * x * 20.0;
  return Eigen::Vector2d(320, 240) + p / (1.0 + 0.002 * p.x());
}

// The truth's numbering, passed through the orientation rule: what every detector must return.
Detection Expected(const Board& board, double turn, bool mirror, int skipped_id = -1) {
  Detection detection;
  for (int id = 0; id < board.NumPoints(); ++id)
    if (id != skipped_id) detection.points.push_back({id, Image(board, id, turn, mirror)});
  OrientDetection(board, &detection);
  return detection;
}

void ExpectSame(const Detection& expected, const Detection& actual, const std::string& what) {
  ASSERT_EQ(actual.points.size(), expected.points.size()) << what;
  for (size_t k = 0; k < expected.points.size(); ++k) {
    EXPECT_EQ(actual.points[k].point_id, expected.points[k].point_id) << what;
    EXPECT_LT((actual.points[k].pixel - expected.points[k].pixel).norm(), 1e-9) << what;
  }
}

TEST(AsymmetricGrower, NumbersAsTheOrientationRuleInAnyTurnOrMirror) {
  for (const std::string spec : {"acircles:4x11:0.02", "acircles:4x10:0.02"}) {
    const Board board = MakeBoard(spec);
    for (const double turn : {0.1, 1.7, M_PI + 0.1, -0.8})
      for (const bool mirror : {false, true}) {
        // Rows of even count have no mirror symmetry: a mirrored view is a proper view's
        // relabelling only through the board's back, which the orientation rule allows.
        std::vector<Eigen::Vector2d> features;
        for (int id = 0; id < board.NumPoints(); ++id)
          features.push_back(Image(board, id, turn, mirror));
        features.push_back(Image(board, 0, turn, mirror) +
                           Eigen::Vector2d(500, 0));  // a stray blob
        Detection detection;
        const std::string what =
            spec + " turn " + std::to_string(turn) + (mirror ? " mirrored" : "");
        ASSERT_TRUE(GrowAsymmetricGrid(board, features, &detection)) << what;
        ExpectSame(Expected(board, turn, mirror), detection, what);
      }
  }
}

TEST(AsymmetricGrower, AMissingCornerCircleKeepsTheNumberingAMissingRowIsRefused) {
  const Board board = MakeBoard("acircles:4x11:0.02");
  const int missing_corner = board.NumPoints() - 1;
  std::vector<Eigen::Vector2d> features;
  for (int id = 0; id < board.NumPoints(); ++id)
    if (id != missing_corner) features.push_back(Image(board, id, 0.3, false));
  Detection detection;
  ASSERT_TRUE(GrowAsymmetricGrid(board, features, &detection));
  ExpectSame(Expected(board, 0.3, false, missing_corner), detection, "corner missing");
  // Without its last row, the board fits the lattice in two places a row apart.
  features.clear();
  for (int id = 0; id < board.NumPoints() - board.PointCols(); ++id)
    features.push_back(Image(board, id, 0.3, false));
  EXPECT_FALSE(GrowAsymmetricGrid(board, features, &detection));
  EXPECT_TRUE(detection.points.empty());
}

}  // namespace
}  // namespace raycal
