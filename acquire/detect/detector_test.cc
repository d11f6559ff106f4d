#include "acquire/detector.h"

#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "acquire/detect/board_image.h"
#include "acquire/detect/grid_orientation.h"
#include "acquire/detect/grower.h"
#include "calib/synthetic/analytic_camera.h"

namespace raycal {
namespace {

Board MakeBoard(const std::string& spec) {
  Board board;
  std::string error;
  EXPECT_TRUE(ParseBoardSpec(spec, &board, &error)) << error;
  return board;
}

std::unique_ptr<AnalyticCamera> Camera(const std::string& name) {
  std::string error;
  auto camera = MakeAnalyticCamera(name, 0, 0, &error);
  EXPECT_TRUE(camera) << error;
  return camera;
}

// Two supersamples per pixel and axis: fast, and enough to check detection and numbering with a
// half-pixel tolerance (accuracy is measured by `raycal eval-detect` on finer renders).
BoardImageOptions Fast() {
  BoardImageOptions options;
  options.supersampling = 2;
  return options;
}

// The board centred on the optical axis at `distance`, turned by `roll` about it and tilted.
Eigen::Isometry3d Pose(const Board& board, double distance, double roll, double tilt = 0.3) {
  Eigen::Isometry3d cam_from_board = Eigen::Isometry3d::Identity();
  cam_from_board.linear() = (Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(tilt, Eigen::Vector3d::UnitY()))
                                .toRotationMatrix();
  const Eigen::Vector2d middle = 0.5 * (board.PointInBoard(0) + board.PointInBoard(board.NumPoints() - 1));
  cam_from_board.translation() =
      Eigen::Vector3d(0, 0, distance) - cam_from_board.linear() * Eigen::Vector3d(middle.x(), middle.y(), 0);
  return cam_from_board;
}

// Largest distance from a detected point to the exact projection of the board point it names.
double MaxError(const AnalyticCamera& camera, const Board& board, const Eigen::Isometry3d& cam_from_board,
                const Detection& detection) {
  double worst = 0;
  for (const DetectedPoint& p : detection.points) {
    const Eigen::Vector2d x = board.PointInBoard(p.point_id);
    Eigen::Vector2d truth;
    if (!camera.Project(cam_from_board * Eigen::Vector3d(x.x(), x.y(), 0), &truth)) return INFINITY;
    worst = std::max(worst, (truth - p.pixel).norm());
  }
  return worst;
}

// Numbering by the board's true ids, up to the lattice symmetries the orientation rule may apply:
// the largest error under the best of them.
double MaxErrorUpToSymmetry(const AnalyticCamera& camera, const Board& board, const Eigen::Isometry3d& cam_from_board,
                            const Detection& detection) {
  double best = INFINITY;
  const int cols = board.PointCols(), rows = board.PointRows();
  for (int flips = 0; flips < 4; ++flips) {
    Detection relabelled = detection;
    for (DetectedPoint& p : relabelled.points) {
      int row = p.point_id / cols, col = p.point_id % cols;
      if (flips & 1) col = cols - 1 - col;
      if (flips & 2) row = rows - 1 - row;
      p.point_id = row * cols + col;
    }
    best = std::min(best, MaxError(camera, board, cam_from_board, relabelled));
  }
  return best;
}

Detection Detect(const Board& board, const cv::Mat& image, bool live = false) {
  std::string error;
  DetectorOptions options;
  options.live = live;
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
  const cv::Mat image = RenderBoardImage(*camera, board, pose, Fast());
  const Detection detection = Detect(board, image);
  ASSERT_EQ(detection.points.size(), 54u);
  // Board held level: the rule keeps the board's own numbering (point 0 at the top-left).
  EXPECT_LT(MaxError(*camera, board, pose, detection), 0.5);
}

TEST(Detector, NumberingFollowsTheImageNotTheBoardTurn) {
  const Board board = MakeBoard("checkerboard:9x6:0.04");
  const auto camera = Camera("pinhole");
  // Turned by 180 degrees in the image: the same rule numbers it from the image's top-left again.
  for (const double roll : {0.0, M_PI, 0.2, M_PI - 0.2}) {
    const Eigen::Isometry3d pose = Pose(board, 0.7, roll);
    const Detection detection = Detect(board, RenderBoardImage(*camera, board, pose, Fast()));
    ASSERT_EQ(detection.points.size(), 54u) << roll;
    const Eigen::Vector2d x_axis = detection.points[8].pixel - detection.points[0].pixel;
    const Eigen::Vector2d y_axis = detection.points[45].pixel - detection.points[0].pixel;
    EXPECT_GT(x_axis.x(), 0) << roll;
    EXPECT_GT(y_axis.y(), 0) << roll;
    EXPECT_LT(MaxErrorUpToSymmetry(*camera, board, pose, detection), 0.5) << roll;
  }
}

TEST(Detector, CheckerboardOnFisheye) {
  const Board board = MakeBoard("checkerboard:9x6:0.04");
  const auto camera = Camera("fisheye");
  const Eigen::Isometry3d pose = Pose(board, 0.35, 0.1, 0.5);
  const Detection detection = Detect(board, RenderBoardImage(*camera, board, pose, Fast()));
  ASSERT_EQ(detection.points.size(), 54u);
  EXPECT_LT(MaxErrorUpToSymmetry(*camera, board, pose, detection), 0.5);
}

TEST(Detector, GrowerFollowsAStronglyDistortedBoard) {
  const Board board = MakeBoard("checkerboard:9x6:0.04");
  const auto camera = Camera("fisheye");
  // Close and steeply tilted: cells shrink and bend across the board.
  const Eigen::Isometry3d pose = Pose(board, 0.22, 0.3, 0.9);
  const cv::Mat image = RenderBoardImage(*camera, board, pose, Fast());
  const Lattice lattice = GrowLattice(FindSaddlePoints(image), 11, board.NumPoints());
  Detection detection;
  ASSERT_TRUE(LatticeToDetection(board, lattice, &detection)) << lattice.size() << " points grown";
  EXPECT_LT(MaxErrorUpToSymmetry(*camera, board, pose, detection), 0.5);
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
    const Detection detection = Detect(board, RenderBoardImage(*camera, board, pose, Fast()));
    ASSERT_EQ(static_cast<int>(detection.points.size()), board.NumPoints()) << spec;
    EXPECT_LT(MaxErrorUpToSymmetry(*camera, board, pose, detection), 0.2) << spec;
  }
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

TEST(Detector, LiveModeTracksAMovingBoard) {
  const Board board = MakeBoard("checkerboard:9x6:0.04");
  const auto camera = Camera("pinhole");
  std::string error;
  DetectorOptions options;
  options.live = true;
  auto detector = MakeDetector(board, options, &error);
  for (int frame = 0; frame < 3; ++frame) {
    Eigen::Isometry3d pose = Pose(board, 0.7, 0.0);
    pose.translation().x() += 0.002 * frame;
    Detection detection;
    ASSERT_TRUE(detector->Detect(RenderBoardImage(*camera, board, pose, Fast()), &detection, &error));
    ASSERT_EQ(detection.points.size(), 54u) << frame;
    EXPECT_LT(MaxError(*camera, board, pose, detection), 0.5) << frame;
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

// Real images: OpenCV's stereo sample (Debian package opencv-doc, or the shared datasets folder).
TEST(Detector, RealCheckerboardMatchesOpenCv) {
  std::string path;
  for (const char* candidate : {"/usr/share/doc/opencv-doc/examples/data/left01.jpg",
                                "/work/shared/datasets/opencv_stereo_chess/left01.jpg"})
    if (std::filesystem::exists(candidate)) path = candidate;
  if (path.empty()) GTEST_SKIP() << "left01.jpg not found: install the Debian package opencv-doc";
  const cv::Mat image = cv::imread(path, cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(image.empty()) << path;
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
