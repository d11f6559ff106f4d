#include "acquire/detector.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <ctime>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "acquire/detect/detector_testing.h"
#include "acquire/detect/grid_orientation.h"
#include "acquire/detect/grower.h"
#include "acquire/render/renderer.h"
#include "calib/synthetic/analytic_camera.h"
#include "calib/synthetic/synthetic_rig.h"

namespace raycal {
namespace {

// Two supersamples per pixel and axis, no blur or noise: fast, and enough to check detection and
// numbering. Their coarse edges leave corners up to 0.36 px off on a clean pinhole render
// (accuracy, 0.03 to 0.05 px RMS, is asserted on 4 and 6 supersamples below and measured by `raycal
// eval-detect`); each bound on these renders is the largest error measured plus 10 to 25%.
std::unique_ptr<BoardRenderer> FastRenderer(const AnalyticCamera& camera, const Board& board) {
  RenderOptions options;
  options.supersample = 2;
  options.blur_sigma_px = 0.0;
  options.noise_sigma = 0.0;
  std::string error;
  auto renderer = BoardRenderer::Create(camera, board, options, &error);
  EXPECT_TRUE(renderer) << error;
  return renderer;
}

cv::Mat RenderFast(const AnalyticCamera& camera, const Board& board,
                   const Eigen::Isometry3d& cam_from_board) {
  return FastRenderer(camera, board)->Render(cam_from_board, 0);
}

// The board centred on the optical axis at `distance`, turned by `roll` about it and tilted.
Eigen::Isometry3d Pose(const Board& board, double distance, double roll, double tilt = 0.3) {
  Eigen::Isometry3d cam_from_board = Eigen::Isometry3d::Identity();
  cam_from_board.linear() = (Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(tilt, Eigen::Vector3d::UnitY()))
                                .toRotationMatrix();
  const Eigen::Vector2d middle =
      0.5 * (board.PointInBoard(0) + board.PointInBoard(board.NumPoints() - 1));
  cam_from_board.translation() =
      Eigen::Vector3d(0, 0, distance) -
      cam_from_board.linear() * Eigen::Vector3d(middle.x(), middle.y(), 0);
  return cam_from_board;
}

// Largest distance from a detected point to the exact projection of the board point it names.
double MaxError(const AnalyticCamera& camera, const Board& board,
                const Eigen::Isometry3d& cam_from_board, const Detection& detection) {
  double worst = 0;
  for (const DetectedPoint& p : detection.points) {
    const Eigen::Vector2d x = board.PointInBoard(p.point_id);
    Eigen::Vector2d truth;
    if (!camera.Project(cam_from_board * Eigen::Vector3d(x.x(), x.y(), 0), &truth)) return INFINITY;
    worst = std::max(worst, (truth - p.pixel).norm());
  }
  return worst;
}

// Distance from each detected point to the exact projection of the board point it names, up to the
// lattice symmetries the orientation rule may apply (the best of them), or INFINITY for a point
// the camera does not see.
std::vector<double> PointErrors(const AnalyticCamera& camera, const Board& board,
                                const Eigen::Isometry3d& cam_from_board,
                                const Detection& detection) {
  std::vector<double> best;
  double best_sum = INFINITY;
  const int cols = board.PointCols(), rows = board.PointRows();
  for (int flips = 0; flips < 4; ++flips) {
    std::vector<double> errors;
    double sum = 0;
    for (const DetectedPoint& p : detection.points) {
      int row = p.point_id / cols, col = p.point_id % cols;
      if (flips & 1) col = cols - 1 - col;
      if (flips & 2) row = rows - 1 - row;
      const Eigen::Vector2d x = board.PointInBoard(row * cols + col);
      Eigen::Vector2d truth;
      const double error = camera.Project(cam_from_board * Eigen::Vector3d(x.x(), x.y(), 0), &truth)
                               ? (truth - p.pixel).norm()
                               : INFINITY;
      errors.push_back(error);
      sum += std::min(error, 1e3) * std::min(error, 1e3);
    }
    if (sum < best_sum) {
      best_sum = sum;
      best = errors;
    }
  }
  return best;
}

double MaxErrorUpToSymmetry(const AnalyticCamera& camera, const Board& board,
                            const Eigen::Isometry3d& cam_from_board, const Detection& detection) {
  const std::vector<double> errors = PointErrors(camera, board, cam_from_board, detection);
  return errors.empty() ? 0.0 : *std::max_element(errors.begin(), errors.end());
}

// `live`: the live mode as the capture preview of a video runs it (the full detector in the
// background, so a single frame gets the live search's answer).
Detection Detect(const Board& board, const cv::Mat& image, bool live = false) {
  std::string error;
  DetectorOptions options;
  options.live = live;
  options.background = live;
  auto detector = MakeDetector(board, options, &error);
  EXPECT_TRUE(detector) << error;
  Detection detection;
  EXPECT_TRUE(detector->Detect(image, &detection, &error)) << error;
  return detection;
}

TEST(Detector, CheckerboardOnPinholeIsCompleteAndAccurate) {
  const Board board = MakeBoard("checkerboard:9x6:0.04");
  const auto camera = Camera("pinhole");
  const Eigen::Isometry3d pose = Pose(board, 0.7, 0.0);
  const cv::Mat image = RenderFast(*camera, board, pose);
  const Detection detection = Detect(board, image);
  ASSERT_EQ(detection.points.size(), 54u);
  // Board held level: the rule keeps the board's own numbering (point 0 at the top-left).
  EXPECT_LT(MaxError(*camera, board, pose, detection), 0.40);  // measured 0.356
}

TEST(Detector, NumberingFollowsTheImageNotTheBoardTurn) {
  const Board board = MakeBoard("checkerboard:9x6:0.04");
  const auto camera = Camera("pinhole");
  // Turned by 180 degrees in the image: the same rule numbers it from the image's top-left again.
  for (const double roll : {0.0, M_PI, 0.2, M_PI - 0.2}) {
    const Eigen::Isometry3d pose = Pose(board, 0.7, roll);
    const Detection detection = Detect(board, RenderFast(*camera, board, pose));
    ASSERT_EQ(detection.points.size(), 54u) << roll;
    const Eigen::Vector2d x_axis = detection.points[8].pixel - detection.points[0].pixel;
    const Eigen::Vector2d y_axis = detection.points[45].pixel - detection.points[0].pixel;
    EXPECT_GT(x_axis.x(), 0) << roll;
    EXPECT_GT(y_axis.y(), 0) << roll;
    EXPECT_LT(MaxErrorUpToSymmetry(*camera, board, pose, detection), 0.40)
        << roll;  // measured 0.356
  }
}

TEST(Detector, CheckerboardOnFisheye) {
  const Board board = MakeBoard("checkerboard:9x6:0.04");
  const auto camera = Camera("fisheye");
  const Eigen::Isometry3d pose = Pose(board, 0.35, 0.1, 0.5);
  const Detection detection = Detect(board, RenderFast(*camera, board, pose));
  ASSERT_EQ(detection.points.size(), 54u);
  EXPECT_LT(MaxErrorUpToSymmetry(*camera, board, pose, detection), 0.30);  // measured 0.266
}

TEST(Detector, GrowerFollowsAStronglyDistortedBoard) {
  const Board board = MakeBoard("checkerboard:9x6:0.04");
  const auto camera = Camera("fisheye");
  // Close and steeply tilted: cells shrink and bend across the board.
  const Eigen::Isometry3d pose = Pose(board, 0.22, 0.3, 0.9);
  const cv::Mat image = RenderFast(*camera, board, pose);
  const Lattice lattice = GrowLattice(FindSaddlePoints(image), 11, board.NumPoints());
  Detection detection;
  ASSERT_TRUE(LatticeToDetection(board, lattice, &detection)) << lattice.size() << " points grown";
  // Saddle points, not refined: measured 0.412.
  EXPECT_LT(MaxErrorUpToSymmetry(*camera, board, pose, detection), 0.45);
}

// View `index` of the pose plan `raycal eval-detect` renders (the synthetic rig's defaults).
Eigen::Isometry3d EvalDetectPose(const AnalyticCamera& camera, const Board& board, size_t index) {
  std::vector<SyntheticView> views;
  std::string error;
  EXPECT_TRUE(MakeSyntheticViews(camera, board, SyntheticRigOptions(), &views, &error)) << error;
  EXPECT_GT(views.size(), index);
  return views.size() > index ? views[index].cam_from_board : Eigen::Isometry3d::Identity();
}

// A distant board seen low in the catadioptric image (view 13 of `raycal eval-detect`'s plan):
// its far squares are 4 to 5 pixels wide, where a 7x7 cornerSubPix window drifts off the saddle
// candidates; 44 of the 54 corners were found before the candidates were also refined with a 5x5
// window (the one fully visible hypercata board of 15 that was not found).
TEST(Detector, GrowerFindsTheSmallSquaresOfADistantCatadioptricBoard) {
  const Board board = MakeBoard("checkerboard:9x6:0.04");
  const auto camera = Camera("hypercata");
  const Eigen::Isometry3d pose = EvalDetectPose(*camera, board, 13);
  const cv::Mat image = RenderFast(*camera, board, pose);
  const Lattice lattice = GrowLattice(FindSaddlePoints(image), 11, board.NumPoints());
  Detection detection;
  ASSERT_TRUE(LatticeToDetection(board, lattice, &detection)) << lattice.size() << " points grown";
  // Saddle points, not refined: measured 0.380.
  EXPECT_LT(MaxErrorUpToSymmetry(*camera, board, pose, detection), 0.42);
}

TEST(Detector, GrowerRejectsAStrayFeatureOffTheGrid) {
  // A perfect lattice plus clutter: the grower keeps the lattice, numbered by the board.
  const Board board = MakeBoard("checkerboard:5x4:0.04");
  std::vector<Eigen::Vector2d> features;
  for (int j = 0; j < 4; ++j)
    for (int i = 0; i < 5; ++i) features.emplace_back(100 + 30 * i + 2 * j, 80 + 28 * j + 1.5 * i);
  features.emplace_back(160, 96);   // inside a cell
  features.emplace_back(400, 400);  // far away
  Detection detection;
  ASSERT_TRUE(LatticeToDetection(board, GrowLattice(features, 7, 20), &detection));
  ASSERT_EQ(detection.points.size(), 20u);
  EXPECT_NEAR(detection.points[0].pixel.x(), 100, 1e-9);
  EXPECT_NEAR(detection.points[0].pixel.y(), 80, 1e-9);
  EXPECT_NEAR(detection.points[19].pixel.x(), 100 + 120 + 6, 1e-9);
}

TEST(Detector, CircleGrids) {
  const auto camera = Camera("pinhole");
  for (const std::string spec : {"circles:7x5:0.05", "acircles:4x11:0.03"}) {
    const Board board = MakeBoard(spec);
    const Eigen::Isometry3d pose = Pose(board, 0.8, 0.05, 0.5);
    const Detection detection = Detect(board, RenderFast(*camera, board, pose));
    ASSERT_EQ(static_cast<int>(detection.points.size()), board.NumPoints()) << spec;
    EXPECT_LT(MaxErrorUpToSymmetry(*camera, board, pose, detection), 0.10)
        << spec;  // measured 0.049, 0.080
  }
}

// Views of a pose plan, rendered without noise at `supersample` rays per pixel side.
struct RenderedPlan {
  std::vector<SyntheticView> views;
  std::vector<cv::Mat> images;
};

RenderedPlan RenderPlan(const AnalyticCamera& camera, const Board& board, int num_images,
                        double min_visible_fraction, int supersample) {
  RenderedPlan plan;
  SyntheticRigOptions rig;
  rig.num_images = num_images;
  rig.min_visible_fraction = min_visible_fraction;
  std::string error;
  EXPECT_TRUE(MakeSyntheticViews(camera, board, rig, &plan.views, &error)) << error;
  RenderOptions options;
  options.supersample = supersample;
  options.blur_sigma_px = 0.0;
  options.noise_sigma = 0.0;
  const auto renderer = BoardRenderer::Create(camera, board, options, &error);
  EXPECT_TRUE(renderer) << error;
  for (size_t i = 0; i < plan.views.size(); ++i)
    plan.images.push_back(renderer->Render(plan.views[i].cam_from_board, static_cast<int>(i)));
  return plan;
}

std::vector<Detection> DetectEach(const Board& board, const RenderedPlan& plan) {
  std::vector<Detection> detections;
  for (const cv::Mat& image : plan.images) detections.push_back(Detect(board, image));
  return detections;
}

// Corner accuracy under strong distortion, on these 6 views at 6 supersamples: 0.031 px RMS on the
// fisheye, 0.051 px on the catadioptric camera (0.057 before small cells got a window of at least
// 3 px and runaway corners a second refinement in half the window; 0.063 and 0.080 before the
// refinement blurred its patch). At 4 supersamples the render's coarser edges add about 0.02 px.
TEST(Detector, CheckerboardCornersOnFisheyeAndCatadioptricRenders) {
  const Board board = MakeBoard("checkerboard:9x6:0.04");
  for (const auto& [camera_name, bound] :
       {std::pair<std::string, double>{"fisheye", 0.040}, {"hypercata", 0.052}}) {
    const auto camera = Camera(camera_name);
    const RenderedPlan plan = RenderPlan(*camera, board, 6, 1.0, 6);
    const std::vector<Detection> detections = DetectEach(board, plan);
    double sum = 0;
    int points = 0;
    for (size_t i = 0; i < plan.views.size(); ++i) {
      EXPECT_EQ(static_cast<int>(detections[i].points.size()), board.NumPoints())
          << camera_name << " view " << i;
      for (const double error :
           PointErrors(*camera, board, plan.views[i].cam_from_board, detections[i])) {
        sum += error * error;
        ++points;
      }
    }
    ASSERT_GT(points, 0) << camera_name;
    std::cout << camera_name << ": corner RMS " << std::sqrt(sum / points) << " px\n";
    EXPECT_LT(std::sqrt(sum / points), bound) << camera_name;
  }
}

// Corners of large, curved catadioptric cells: cornerSubPix on the image is biased towards the
// concave side of the edges that bend within its window; refined again on a patch resampled onto
// the board plane through the biquadratic map of the 3x3 neighbours, the interior corners with a
// grid spacing of 12 px or more measure 0.040 px RMS here (0.049 without).
TEST(Detector, CurvedCatadioptricCornersAreRefinedOnTheBoardPlane) {
  const Board board = MakeBoard("checkerboard:9x6:0.04");
  const auto camera = Camera("hypercata");
  const RenderedPlan plan = RenderPlan(*camera, board, 20, 1.0, 4);
  const std::vector<Detection> detections = DetectEach(board, plan);
  const int cols = board.PointCols(), rows = board.PointRows();
  double sum = 0;
  int points = 0;
  for (size_t i = 0; i < plan.views.size(); ++i) {
    auto truth = [&](int row, int col) {
      const Eigen::Vector2d x = board.PointInBoard(row * cols + col);
      Eigen::Vector2d pixel(INFINITY, INFINITY);
      camera->Project(plan.views[i].cam_from_board * Eigen::Vector3d(x.x(), x.y(), 0), &pixel);
      return pixel;
    };
    const std::vector<double> errors =
        PointErrors(*camera, board, plan.views[i].cam_from_board, detections[i]);
    for (size_t k = 0; k < errors.size(); ++k) {
      const int row = detections[i].points[k].point_id / cols,
                col = detections[i].points[k].point_id % cols;
      if (row == 0 || col == 0 || row == rows - 1 || col == cols - 1) continue;
      const Eigen::Vector2d centre = truth(row, col);
      const double spacing =
          std::min({(truth(row, col - 1) - centre).norm(), (truth(row, col + 1) - centre).norm(),
                    (truth(row - 1, col) - centre).norm(), (truth(row + 1, col) - centre).norm()});
      if (!(spacing >= 12.0)) continue;
      sum += errors[k] * errors[k];
      ++points;
    }
  }
  ASSERT_GT(points, 50);
  EXPECT_LT(std::sqrt(sum / points), 0.044) << points << " corners";
}

// A board reaching beyond the fisheye's image circle: the sector detector completes the grid with
// corners it cannot see; only corners with image evidence are returned.
TEST(Detector, CheckerboardCornersBeyondTheImageCircleAreDropped) {
  const Board board = MakeBoard("checkerboard:9x6:0.04");
  const auto camera = Camera("fisheye");
  const RenderedPlan plan = RenderPlan(*camera, board, 8, 0.9, 3);
  const std::vector<Detection> detections = DetectEach(board, plan);
  int partial_views_found = 0;
  for (size_t i = 0; i < plan.views.size(); ++i) {
    const bool partial = static_cast<int>(plan.views[i].matches.matches.size()) < board.NumPoints();
    partial_views_found += partial && detections[i].found();
    // Measured at most 0.176 (view 4).
    EXPECT_LT(MaxErrorUpToSymmetry(*camera, board, plan.views[i].cam_from_board, detections[i]),
              0.20)
        << "view " << i;
  }
  EXPECT_GT(partial_views_found, 0) << "the plan has no partly visible board the detector finds";
}

// Symmetric circle grids on the catadioptric camera: small, bent grids that findCirclesGrid gives
// up on are found by the grower on the blob centres (7 of 18 fully visible boards found without
// it, 17 with it, 18 with the second blob search; `raycal eval-detect --boards circles:7x5:0.05
// --cameras hypercata --images 20`), and no centre refinement runs away (3.5 px before its move
// was bounded by the local spacing).
TEST(Detector, CircleGridsOnCatadioptricRenders) {
  const Board board = MakeBoard("circles:7x5:0.05");
  const auto camera = Camera("hypercata");
  const RenderedPlan plan = RenderPlan(*camera, board, 20, 1.0, 3);
  const std::vector<Detection> detections = DetectEach(board, plan);
  int found = 0;
  for (size_t i = 0; i < detections.size(); ++i) {
    if (!detections[i].found()) continue;
    ++found;
    EXPECT_EQ(static_cast<int>(detections[i].points.size()), board.NumPoints()) << "view " << i;
    // Measured at most 0.157 (view 19).
    EXPECT_LT(MaxErrorUpToSymmetry(*camera, board, plan.views[i].cam_from_board, detections[i]),
              0.18)
        << "view " << i;
  }
  EXPECT_GE(found, static_cast<int>(0.8 * plan.views.size()));
}

// A small, distant circle grid (view 4 of `raycal eval-detect`'s catadioptric plan): at the
// blob detector's brighter thresholds four neighbouring circles merge into one blob and the grid
// is lost; the second blob search, stopping at mid-grey, finds it (17 of 18 fully visible boards
// found before, 18 after).
TEST(Detector, SmallCircleGridWhoseCirclesMergeAtBrightThresholds) {
  const Board board = MakeBoard("circles:7x5:0.05");
  const auto camera = Camera("hypercata");
  const Eigen::Isometry3d pose = EvalDetectPose(*camera, board, 4);
  const Detection detection = Detect(board, RenderFast(*camera, board, pose));
  ASSERT_EQ(static_cast<int>(detection.points.size()), board.NumPoints());
  EXPECT_LT(MaxErrorUpToSymmetry(*camera, board, pose, detection), 0.12);  // measured 0.106
}

TEST(Detector, CharucoPartialView) {
  const Board board = MakeBoard("charuco:5x7:0.04:0.02:DICT_6X6_250");
  const auto dictionary = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_6X6_250);
  const auto charuco = cv::aruco::CharucoBoard::create(5, 7, 0.04f, 0.02f, dictionary);
  cv::Mat image;
  charuco->draw(cv::Size(500, 700), image, 0, 1);  // 100 px per square
  cv::Mat padded(800, 600, CV_8UC1, cv::Scalar(255));
  image.copyTo(padded(cv::Rect(50, 50, 500, 700)));
  // Hide the bottom two rows of squares: a partial view keeps the marker-given ids.
  padded(cv::Rect(0, 550, 600, 250)).setTo(255);
  const Detection detection = Detect(board, padded);
  ASSERT_GE(detection.points.size(), 8u);
  ASSERT_LT(static_cast<int>(detection.points.size()), board.NumPoints());
  for (const DetectedPoint& p : detection.points) {
    const int row = p.point_id / 4, col = p.point_id % 4;
    // Square corners at 50 + 100 * (k + 1), minus OpenCV's half-pixel of the drawn image.
    EXPECT_NEAR(p.pixel.x(), 50 + 100 * (col + 1) - 0.5, 0.6) << p.point_id;
    EXPECT_NEAR(p.pixel.y(), 50 + 100 * (row + 1) - 0.5, 0.6) << p.point_id;
  }
}

// An inverted board (white squares and markers on black) is found at the same corners.
TEST(Detector, CharucoInvertedBoard) {
  const Board board = MakeBoard("charuco:5x7:0.04:0.03:DICT_4X4_1000");
  const auto dictionary = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_4X4_1000);
  const auto charuco = cv::aruco::CharucoBoard::create(5, 7, 0.04f, 0.03f, dictionary);
  cv::Mat image;
  charuco->draw(cv::Size(500, 700), image, 0, 1);  // 100 px per square
  cv::Mat padded(800, 600, CV_8UC1, cv::Scalar(255));
  image.copyTo(padded(cv::Rect(50, 50, 500, 700)));
  const Detection detection = Detect(board, 255 - padded);
  ASSERT_EQ(static_cast<int>(detection.points.size()), board.NumPoints());
  for (const DetectedPoint& p : detection.points) {
    const int row = p.point_id / 4, col = p.point_id % 4;
    EXPECT_NEAR(p.pixel.x(), 50 + 100 * (col + 1) - 0.5, 0.6) << p.point_id;
    EXPECT_NEAR(p.pixel.y(), 50 + 100 * (row + 1) - 0.5, 0.6) << p.point_id;
  }
}

TEST(Detector, LiveModeTracksAMovingBoard) {
  const Board board = MakeBoard("checkerboard:9x6:0.04");
  const auto camera = Camera("pinhole");
  std::string error;
  DetectorOptions options;
  options.live = true;
  auto detector = MakeDetector(board, options, &error);
  const auto renderer = FastRenderer(*camera, board);
  for (int frame = 0; frame < 3; ++frame) {
    Eigen::Isometry3d pose = Pose(board, 0.7, 0.0);
    pose.translation().x() += 0.002 * frame;
    Detection detection;
    ASSERT_TRUE(detector->Detect(renderer->Render(pose, frame), &detection, &error));
    ASSERT_EQ(detection.points.size(), 54u) << frame;
    // Measured at most 0.456 (frame 1): the live mode's tracking refines less.
    EXPECT_LT(MaxError(*camera, board, pose, detection), 0.5) << frame;
  }
}

// A board that jumps between two frames: the live mode must not keep the previous frame's corners
// (its tracking checks each refined corner for an X-junction in the new image) but find the board
// again, for every ordered pair of views of a pose plan.
TEST(Detector, LiveModeFindsABoardThatJumped) {
  const Board board = MakeBoard("checkerboard:9x6:0.04");
  for (const std::string camera_name : {"pinhole", "fisheye"}) {
    const auto camera = Camera(camera_name);
    const RenderedPlan plan = RenderPlan(*camera, board, 10, 1.0, 2);
    // Per view: whether a fresh live detector finds it, and the full mode's worst corner there.
    std::vector<bool> found_fresh;
    std::vector<double> full_error;
    for (size_t j = 0; j < plan.views.size(); ++j) {
      found_fresh.push_back(Detect(board, plan.images[j], true).found());
      full_error.push_back(MaxErrorUpToSymmetry(*camera, board, plan.views[j].cam_from_board,
                                                Detect(board, plan.images[j])));
    }
    for (size_t i = 0; i < plan.views.size(); ++i) {
      for (size_t j = 0; j < plan.views.size(); ++j) {
        if (i == j) continue;
        std::string error;
        DetectorOptions options;
        options.live = true;
        options.background = true;
        auto detector = MakeDetector(board, options, &error);
        Detection before, after;
        ASSERT_TRUE(detector->Detect(plan.images[i], &before, &error));
        ASSERT_TRUE(detector->Detect(plan.images[j], &after, &error));
        EXPECT_EQ(after.found(), static_cast<bool>(found_fresh[j]))
            << camera_name << " " << i << " " << j;
        // Measured at most 0.421 over the 180 pairs, on the views the live search found before it
        // had the grower; fisheye view 8, which it finds since, has corners at 0.509 px in the full
        // mode too (a board at its old place would be several pixels off).
        EXPECT_LT(MaxErrorUpToSymmetry(*camera, board, plan.views[j].cam_from_board, after),
                  std::max(0.47, full_error[j] + 0.01))
            << camera_name << " " << i << " " << j;
      }
    }
  }
}

TEST(Detector, NoBoardAndBadInput) {
  const Board board = MakeBoard("checkerboard:9x6:0.04");
  std::string error;
  auto detector = MakeDetector(board, {}, &error);
  Detection detection;
  EXPECT_TRUE(detector->Detect(cv::Mat(480, 640, CV_8UC1, cv::Scalar(128)), &detection, &error));
  EXPECT_FALSE(detection.found());
  EXPECT_FALSE(detector->Detect(cv::Mat(), &detection, &error));
  EXPECT_NE(error.find("empty"), std::string::npos);
  EXPECT_FALSE(detector->Detect(cv::Mat(10, 10, CV_32FC1), &detection, &error));
  EXPECT_NE(error.find("unsupported"), std::string::npos);
  Board charuco = MakeBoard("charuco:5x7:0.04:0.02:DICT_6X6_250");
  charuco.dictionary = "DICT_NOPE";
  EXPECT_EQ(MakeDetector(charuco, {}, &error), nullptr);
  EXPECT_NE(error.find("DICT_NOPE"), std::string::npos);
}

// The smallest board of each kind that ParseBoardSpec accepts (calib/board.h) is found whole.
TEST(Detector, SmallestBoardOfEachKindIsFound) {
  const auto camera = Camera("pinhole");
  for (const std::string spec : {"checkerboard:3x3:0.08", "circles:3x3:0.08", "acircles:3x3:0.06",
                                 "charuco:3x3:0.1:0.07:DICT_4X4_50"}) {
    const Board board = MakeBoard(spec);
    const Eigen::Isometry3d pose = Pose(board, 0.8, 0.05, 0.3);
    const Detection detection = Detect(board, RenderFast(*camera, board, pose));
    ASSERT_EQ(static_cast<int>(detection.points.size()), board.NumPoints()) << spec;
    EXPECT_LT(MaxErrorUpToSymmetry(*camera, board, pose, detection), 0.5) << spec;
  }
}

// A SPEC smaller than the board in view (7x5 for a 9x6 board) finds a block of its corners; such
// detections are refused, in full and live modes, while the right SPEC finds it. (5x4 was found
// in full mode until LatticeEvidence::corners_between: the sector detector fitted it to every
// second row or column.)
TEST(Detector, BlockOfALargerCheckerboardIsRefused) {
  const Board board = MakeBoard("checkerboard:9x6:0.04");
  const auto camera = Camera("pinhole");
  for (const double roll : {0.0, 0.3}) {
    const Eigen::Isometry3d pose = Pose(board, 0.7, roll);
    const cv::Mat image = RenderFast(*camera, board, pose);
    EXPECT_EQ(Detect(board, image).points.size(), 54u) << roll;
    for (const char* smaller : {"checkerboard:7x5:0.04", "checkerboard:9x5:0.04",
                                "checkerboard:8x6:0.04", "checkerboard:5x4:0.04"}) {
      for (const bool live : {false, true})
        EXPECT_FALSE(Detect(MakeBoard(smaller), image, live).found())
            << smaller << " live " << live << " roll " << roll;
    }
  }
}

// The same under strong distortion, where the sector detector fits smaller SPECs to rows and
// columns one to three apart and the corners beyond a block's side are extrapolated a pixel or
// two off (they are refined before the X-junction test). (6x5 is still found in one of these 16
// views, hypercata view 0, whose squares of about 8 px are below the reach of the checks.)
TEST(Detector, BlockOfALargerCheckerboardIsRefusedOnFisheyeAndCatadioptricRenders) {
  const Board board = MakeBoard("checkerboard:9x6:0.04");
  for (const std::string camera_name : {"fisheye", "hypercata"}) {
    const RenderedPlan plan = RenderPlan(*Camera(camera_name), board, 8, 1.0, 2);
    for (size_t i = 0; i < plan.images.size(); ++i)
      for (const char* smaller : {"checkerboard:7x5:0.04", "checkerboard:8x6:0.04"})
        EXPECT_FALSE(Detect(MakeBoard(smaller), plan.images[i]).found())
            << camera_name << " view " << i << " " << smaller;
  }
}

// Real images: OpenCV's stereo sample (Debian package opencv-doc, installed by dev.sh), required.
const char kOpenCvData[] = "/usr/share/doc/opencv-doc/examples/data";

TEST(Detector, BlockOfARealLargerCheckerboardIsRefused) {
  const std::string dir = kOpenCvData;
  const Board board = MakeBoard("checkerboard:9x6:0.025"),
              smaller = MakeBoard("checkerboard:7x5:0.025");
  // Before, 7x5 was "found" in 12 of the 13 images, then in 3: in left09 and left14 the sector
  // detector fits it to every second row or column of the 9x6 board (LatticeEvidence::
  // corners_between), in left02 to the 5 px squares of a board on the monitor in view (an inner
  // corner without an X-junction).
  for (const char* name : {"left01", "left02", "left03", "left04", "left05", "left06", "left07",
                           "left08", "left09", "left11", "left12", "left13", "left14"}) {
    const std::string path = dir + "/" + name + ".jpg";
    const cv::Mat image = cv::imread(path, cv::IMREAD_GRAYSCALE);
    ASSERT_FALSE(image.empty()) << path << " not readable: install the Debian package opencv-doc";
    EXPECT_EQ(Detect(board, image).points.size(), 54u) << name;
    EXPECT_FALSE(Detect(smaller, image).found()) << name;
  }
}

// Pure noise holds no board: each detector says so within a bound of CPU time. Before, on this
// 640x480 image, the checkerboard detector's classic fallback took 6.3 s (now 0.65 s with its fast
// check first) and the circle grid detectors ran for more than 150 s (now 2.4 s: no grid search
// among more than 400 blobs); ChArUco took 0.2 s.
TEST(Detector, NoiseIsRejectedQuickly) {
#if defined(__SANITIZE_ADDRESS__)
  constexpr double kBoundS = 100.0;  // ASan runs the detectors 8 to 17 times slower
#else
  constexpr double kBoundS = 5.0;
#endif
  cv::Mat noise(480, 640, CV_8UC1);
  cv::RNG(7).fill(noise, cv::RNG::UNIFORM, 0, 256);
  for (const std::string spec : {"checkerboard:9x6:0.04", "circles:7x5:0.05", "acircles:4x11:0.03",
                                 "charuco:5x7:0.04:0.02:DICT_6X6_250"}) {
    const std::clock_t start = std::clock();
    EXPECT_FALSE(Detect(MakeBoard(spec), noise).found()) << spec;
    const double cpu_s = static_cast<double>(std::clock() - start) / CLOCKS_PER_SEC;
    std::cout << spec << ": " << cpu_s << " s of CPU on noise\n";
    EXPECT_LT(cpu_s, kBoundS) << spec;
  }
}

TEST(Detector, RealCheckerboardMatchesOpenCv) {
  const std::string path = std::string(kOpenCvData) + "/left01.jpg";
  const cv::Mat image = cv::imread(path, cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(image.empty()) << path << " not readable: install the Debian package opencv-doc";
  const Board board = MakeBoard("checkerboard:9x6:0.025");
  const Detection detection = Detect(board, image);
  ASSERT_EQ(detection.points.size(), 54u);
  std::vector<cv::Point2f> corners;
  ASSERT_TRUE(cv::findChessboardCornersSB(image, cv::Size(9, 6), corners, cv::CALIB_CB_ACCURACY));
  // The same corners as OpenCV's, which numbers this image from its bottom-right corner; the rule
  // numbers it from the top-left: OpenCV's numbering turned by 180 degrees. The sector detector's
  // corners sit up to about half a pixel from the refined ones here (its placement error, see
  // `raycal eval-detect`), hence the tolerance.
  const bool reversed = corners[0].x > corners[53].x;
  for (int id = 0; id < 54; ++id) {
    const cv::Point2f& corner = corners[reversed ? 53 - id : id];
    EXPECT_NEAR(detection.points[id].pixel.x(), corner.x, 1.0) << id;
    EXPECT_NEAR(detection.points[id].pixel.y(), corner.y, 1.0) << id;
  }
  EXPECT_LT(detection.points[0].pixel.x(), detection.points[8].pixel.x());
  EXPECT_LT(detection.points[0].pixel.y(), detection.points[45].pixel.y());
}

}  // namespace
}  // namespace raycal
