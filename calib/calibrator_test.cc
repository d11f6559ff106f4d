#include "calib/calibrator.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <thread>

#include "calib/ground_truth_error.h"
#include "calib/testing/synthetic_scene.h"

namespace raycal {
namespace {

constexpr double kNoisePx = 0.3;

using Rig = SyntheticScene;

Rig MakeRig(const std::string& camera_name, int num_images, double noise_px, uint64_t seed = 1) {
  Rig rig;
  std::string error;
  SyntheticRigOptions options;
  options.num_images = num_images;
  options.seed = seed;
  EXPECT_TRUE(
      MakeSyntheticScene(camera_name, kTestBoardSpec, options, noise_px, seed, &rig, &error))
      << error;
  return rig;
}

bool Calibrate(const Rig& rig, const CalibratorOptions& options, GenericCamera* camera,
               CalibrationReport* report, std::string* error) {
  IncrementalCalibrator calibrator(rig.board, rig.camera->Width(), rig.camera->Height(), options);
  for (const ImageMatches& image : rig.noisy) calibrator.AddImage(image);
  return calibrator.Finish(camera, report, error);
}

// The angle a pixel of noise subtends at the image centre: the noise floor's scale.
double RadiansPerPixelAtCentre(const AnalyticCamera& camera) {
  const Eigen::Vector2d c((camera.Width() - 1) / 2.0, (camera.Height() - 1) / 2.0);
  Ray a, b;
  EXPECT_TRUE(camera.Unproject(c, &a) && camera.Unproject(c + Eigen::Vector2d(1.0, 0.0), &b));
  return std::acos(std::clamp(a.direction.dot(b.direction), -1.0, 1.0));
}

class CentralCalibrationTest : public testing::TestWithParam<std::string> {};

// The calibrator's targets on the synthetic rig: the whole union of board regions calibrated and
// rays close to the truth (within three times the angle of the pixel noise at the image centre).
TEST_P(CentralCalibrationTest, CalibratesTheUnionOfBoardsCloseToTheTruth) {
  const Rig rig = MakeRig(GetParam(), 16, kNoisePx);
  CalibratorOptions options;
  options.defer_to_finish = true;
  GenericCamera camera;
  CalibrationReport report;
  std::string error;
  ASSERT_TRUE(Calibrate(rig, options, &camera, &report, &error)) << error;
  const CalibrationStatistics& stats = report.statistics;
  std::cout << stats.Table().substr(0, 400);
  for (const ImageStatistics& image : stats.images) {
    if (image.role != "used") std::cout << image.name << ": " << image.reason << "\n";
  }
  // At most one image may be left out (with its reason); the union of the used ones is calibrated.
  EXPECT_GE(stats.num_images_used, 15);
  std::vector<ImageMatches> used;
  for (size_t i = 0; i < rig.noisy.size(); ++i) {
    if (stats.images[i].role == "used") used.push_back(rig.noisy[i]);
  }
  const GroundTruthError truth = CompareWithTruth(camera, *rig.camera, rig.board, used);
  const double noise_rad = kNoisePx * RadiansPerPixelAtCentre(*rig.camera);
  std::cout << GetParam() << ": union calibrated " << truth.union_calibrated_fraction
            << ", ray RMS error " << truth.rms_angle_rad * 1e3 << " mrad (max "
            << truth.max_angle_rad * 1e3 << "), noise " << noise_rad * 1e3 << " mrad\n";
  EXPECT_GE(truth.union_calibrated_fraction, 0.995);
  EXPECT_LT(truth.rms_angle_rad, 3.0 * noise_rad);
  // The fit reproduces the detections to about the noise.
  EXPECT_LT(stats.rms_reprojection_px, 1.5 * kNoisePx);
  EXPECT_GT(stats.rms_reprojection_px, 0.5 * kNoisePx);
  EXPECT_GT(stats.scene_size_m, 0.0);
  EXPECT_GT(stats.num_rays, 100);
}

INSTANTIATE_TEST_SUITE_P(Cameras, CentralCalibrationTest,
                         testing::Values("pinhole", "fisheye", "hypercata"));

// With 8 images validation keeps the coarsest spline (213 px knots), whose error on exact data is
// 0.06 px; 20 images allow 107 px knots and 0.008 px (`raycal evaluate synthetic --input points
// --plan chains --images 20 --noise-px 0`).
TEST(CalibratorTest, ExactDataGiveExactRays) {
  const Rig rig = MakeRig("pinhole", 20, 0.0);
  GenericCamera camera;
  CalibrationReport report;
  std::string error;
  ASSERT_TRUE(Calibrate(rig, CalibratorOptions{}, &camera, &report, &error)) << error;
  const GroundTruthError truth = CompareWithTruth(camera, *rig.camera, rig.board, rig.noisy);
  EXPECT_LT(truth.rms_angle_rad, 0.05 * RadiansPerPixelAtCentre(*rig.camera));
  EXPECT_LT(report.statistics.rms_reprojection_px, 0.05);
}

// Batch calibration as `raycal calibrate` runs it, with the pose anchor (calib/anchor_camera.h) or
// without it.
void CalibrateAnchored(const Rig& rig, bool anchored, GenericCamera* camera,
                       CalibrationReport* report) {
  CalibratorOptions options;
  options.defer_to_finish = true;
  options.anchor_tolerance = anchored ? CalibratorOptions{}.anchor_tolerance : 0.0;
  std::string error;
  ASSERT_TRUE(Calibrate(rig, options, camera, report, &error)) << error;
}

// The joint refinement of poses and interpolant lets the noise move a board and bend the field
// under it; the anchor's poses do not (on the evaluation's rig: 0.17 degrees of ray error
// without, 0.03 with; `raycal evaluate synthetic --input points --plan chains --images 20
// --camera fisheye`).
TEST(CalibratorTest, AnchoredPosesKeepTheFisheyeRaysNearTheTruth) {
  const Rig rig = MakeRig("fisheye", 20, kNoisePx);
  double rms_rad[2];
  for (bool anchored : {false, true}) {
    GenericCamera camera;
    CalibrationReport report;
    ASSERT_NO_FATAL_FAILURE(CalibrateAnchored(rig, anchored, &camera, &report));
    EXPECT_EQ(report.statistics.pose_anchor, anchored ? "kannala-brandt" : "");
    rms_rad[anchored] = CompareWithTruth(camera, *rig.camera, rig.board, rig.noisy).rms_angle_rad;
  }
  std::cout << "ray RMS error: " << rms_rad[0] * 1e3 << " mrad refined with the interpolant, "
            << rms_rad[1] * 1e3 << " mrad anchored\n";
  EXPECT_LT(rms_rad[1], 0.7 * rms_rad[0]);
  EXPECT_LT(rms_rad[1], 1.5 * kNoisePx * RadiansPerPixelAtCentre(*rig.camera));
}

// Boards that share too few calibrated rays with the others are posed by the anchor's rays, so
// the whole union of boards is calibrated.
TEST(CalibratorTest, TheAnchorPosesBoardsOutsideTheCalibratedRegion) {
  const Rig rig = MakeRig("hypercata", 20, kNoisePx, 3);
  int used[2];
  for (bool anchored : {false, true}) {
    GenericCamera camera;
    CalibrationReport report;
    ASSERT_NO_FATAL_FAILURE(CalibrateAnchored(rig, anchored, &camera, &report));
    used[anchored] = report.statistics.num_images_used;
    if (!anchored) continue;
    const GroundTruthError truth = CompareWithTruth(camera, *rig.camera, rig.board, rig.noisy);
    EXPECT_GE(truth.union_calibrated_fraction, 0.995);
    EXPECT_LT(truth.rms_angle_rad, 3.0 * kNoisePx * RadiansPerPixelAtCentre(*rig.camera));
  }
  std::cout << "images used: " << used[0] << " without the anchor, " << used[1] << " with it\n";
  EXPECT_LT(used[0], 20);
  EXPECT_EQ(used[1], 20);
}

// Where the grids overlap too little for the paper's initial calibration (forced here by asking
// for more shared points than a board has), a parametric camera fitted without any overlap
// (calib/anchor_camera.h, BootstrapAnchorCamera) poses every grid, and the calibration goes on
// from its poses: every image used, the whole union calibrated, the rays as close to the truth.
TEST(CalibratorTest, GridsThatOverlapTooLittleAreInitialisedParametrically) {
  for (const std::string name : {"fisheye", "hypercata"}) {
    const Rig rig = MakeRig(name, 12, kNoisePx);
    CalibratorOptions options;
    options.defer_to_finish = true;
    options.init.min_shared_points = 100000;
    GenericCamera camera;
    CalibrationReport report;
    std::string error;
    ASSERT_TRUE(Calibrate(rig, options, &camera, &report, &error)) << name << ": " << error;
    EXPECT_EQ(report.statistics.num_images_used, 12) << name;
    const GroundTruthError truth = CompareWithTruth(camera, *rig.camera, rig.board, rig.noisy);
    std::cout << name << ": " << truth.union_calibrated_fraction * 100.0 << "% of the union, "
              << truth.rms_angle_rad * 1e3 << " mrad\n";
    EXPECT_GE(truth.union_calibrated_fraction, 0.99) << name;
    EXPECT_LT(truth.rms_angle_rad, 3.0 * kNoisePx * RadiansPerPixelAtCentre(*rig.camera)) << name;
  }
}

// A camera outside both anchor families (a 1 px ripple of 350 px wavelength over a pinhole): the
// anchor fits its points far worse than the joint refinement does, so the poses are refined with
// the interpolant and the rays follow the ripple (measured 0.25 ripple, 0.48 mrad).
TEST(CalibratorTest, ACameraOutsideTheFamiliesKeepsTheJointRefinement) {
  const Rig rig = MakeRig("wavy", 16, 0.05);
  GenericCamera camera;
  CalibrationReport report;
  ASSERT_NO_FATAL_FAILURE(CalibrateAnchored(rig, true, &camera, &report));
  EXPECT_EQ(report.statistics.pose_anchor, "");
  const GroundTruthError truth = CompareWithTruth(camera, *rig.camera, rig.board, rig.noisy);
  const double ripple_rad = 1.0 * RadiansPerPixelAtCentre(*rig.camera);
  std::cout << "wavy: " << truth.rms_angle_rad * 1e3 << " mrad, the ripple " << ripple_rad * 1e3
            << " mrad\n";
  EXPECT_LT(truth.rms_angle_rad, 0.5 * ripple_rad);  // anchored: 1.3 ripples (0.147 degrees)
}

// The initial calibration sees at most max_initial_grids grids (its cost grows with the square of
// its grids); the others join one by one from the calibrated rays, and the set calibrates as well.
TEST(CalibratorTest, GridsBeyondTheInitialOnesJoinOneByOne) {
  const Rig rig = MakeRig("pinhole", 20, kNoisePx);
  CalibratorOptions options;
  options.defer_to_finish = true;
  options.max_initial_grids = 4;
  GenericCamera camera;
  CalibrationReport report;
  std::string error;
  ASSERT_TRUE(Calibrate(rig, options, &camera, &report, &error)) << error;
  EXPECT_GE(report.statistics.num_images_used, 19);
  const GroundTruthError truth = CompareWithTruth(camera, *rig.camera, rig.board, rig.noisy);
  EXPECT_GE(truth.union_calibrated_fraction, 0.99);
  EXPECT_LT(truth.rms_angle_rad, 3.0 * kNoisePx * RadiansPerPixelAtCentre(*rig.camera));
}

// The camera frame (docs/calibration.md, "Camera frame") is the camera's, not the images': the
// same set without four of its images (another reference grid, other calibrated rays) gives a
// frame turned by a small angle only. Before x was fixed along the image's u direction, the turn
// about z followed the reference grid's board frame.
TEST(CalibratorTest, TheCameraFrameIsStableAcrossImageSubsets) {
  for (const std::string name : {"pinhole", "fisheye"}) {
    const Rig rig = MakeRig(name, 20, kNoisePx);
    CalibratorOptions options;
    options.defer_to_finish = true;
    std::vector<Eigen::Matrix3d> cam_from_board0;
    for (int skip : {-1, 0}) {
      IncrementalCalibrator calibrator(rig.board, rig.camera->Width(), rig.camera->Height(),
                                       options);
      // All images, then the set without images 1, 6, 11 and 16 (image 0 stays in both).
      for (size_t i = 0; i < rig.noisy.size(); ++i) {
        if (skip >= 0 && i % 5 == 1) continue;
        calibrator.AddImage(rig.noisy[i]);
      }
      GenericCamera camera;
      CalibrationReport report;
      std::string error;
      ASSERT_TRUE(calibrator.Finish(&camera, &report, &error)) << error;
      ASSERT_EQ(report.state[0], ImageState::kUsed) << name;
      cam_from_board0.push_back(report.cam_from_board[0].linear());
    }
    const Eigen::Matrix3d cam_all_from_cam_subset =
        cam_from_board0[0] * cam_from_board0[1].transpose();
    const Eigen::Vector3d x = cam_all_from_cam_subset * Eigen::Vector3d::UnitX();
    const double x_angle_rad = std::acos(std::clamp(x.x(), -1.0, 1.0));
    const double turn_rad = Eigen::AngleAxisd(cam_all_from_cam_subset).angle();
    const double z_angle_rad =
        std::acos(std::clamp((cam_all_from_cam_subset * Eigen::Vector3d::UnitZ()).z(), -1.0, 1.0));
    std::cout << name << ": z axes " << z_angle_rad * 180.0 / M_PI << ", x axes "
              << x_angle_rad * 180.0 / M_PI << " degrees apart, frames " << turn_rad * 180.0 / M_PI
              << " degrees\n";
    EXPECT_LT(x_angle_rad, 0.2 * M_PI / 180.0) << name;
    EXPECT_LT(turn_rad, 0.2 * M_PI / 180.0) << name;
  }
}

// The progress callback hears every step, in order: the initial calibration, each image added,
// the global adjustment, the interpolant, the uncertainty.
TEST(CalibratorTest, ProgressSaysWhichStepStarts) {
  const Rig rig = MakeRig("pinhole", 8, kNoisePx);
  CalibratorOptions options;
  options.defer_to_finish = true;
  std::vector<std::string> lines;
  options.progress = [&](const std::string& line) { lines.push_back(line); };
  GenericCamera camera;
  CalibrationReport report;
  std::string error;
  ASSERT_TRUE(Calibrate(rig, options, &camera, &report, &error)) << error;
  ASSERT_GE(lines.size(), 4u);
  EXPECT_EQ(lines.front().rfind("initial calibration: 8 candidate images of 8", 0), 0u)
      << lines.front();
  EXPECT_EQ(lines[lines.size() - 3].rfind("global bundle adjustment of", 0), 0u);
  EXPECT_EQ(lines[lines.size() - 2].rfind("fitting the interpolant", 0), 0u);
  EXPECT_EQ(lines.back(), "the rays' uncertainty");
  size_t added = 0;
  for (const std::string& line : lines) added += line.rfind("adding ", 0) == 0;
  EXPECT_EQ(added, lines.size() - 4);  // every line between is an image being added
}

TEST(CalibratorTest, FewerThanThreeGridsIsExplained) {
  const Rig rig = MakeRig("pinhole", 4, kNoisePx);
  IncrementalCalibrator calibrator(rig.board, rig.camera->Width(), rig.camera->Height());
  calibrator.AddImage(rig.noisy[0]);
  calibrator.AddImage(rig.noisy[1]);
  EXPECT_FALSE(calibrator.Progress().initialized);
  EXPECT_NE(calibrator.Progress().message.find("three"), std::string::npos);
  GenericCamera camera;
  CalibrationReport report;
  std::string error;
  EXPECT_FALSE(calibrator.Finish(&camera, &report, &error));
  EXPECT_NE(error.find("three"), std::string::npos) << error;
}

TEST(CalibratorTest, GridsWithoutOverlapAreReportedWithTheReason) {
  const Rig rig = MakeRig("pinhole", 10, kNoisePx);
  CalibratorOptions options;
  options.min_shared_rays = 1000000;  // nothing can join after the initial calibration
  options.anchor_tolerance = 0.0;     // nor be posed by the anchor
  GenericCamera camera;
  CalibrationReport report;
  std::string error;
  ASSERT_TRUE(Calibrate(rig, options, &camera, &report, &error)) << error;
  int unused = 0;
  for (const ImageStatistics& image : report.statistics.images) {
    if (image.role == "used") continue;
    ++unused;
    EXPECT_NE(image.reason.find("overlap"), std::string::npos) << image.reason;
  }
  EXPECT_GT(unused, 0);
  EXPECT_EQ(unused + report.statistics.num_images_used, 10);
}

TEST(CalibratorTest, IncrementalProgressUndoAndConcurrentReaders) {
  const Rig rig = MakeRig("fisheye", 10, kNoisePx);
  IncrementalCalibrator calibrator(rig.board, rig.camera->Width(), rig.camera->Height());
  std::atomic<bool> done{false};
  std::atomic<int> reads{0};
  std::thread reader([&] {
    while (!done) {
      const CalibrationProgress progress = calibrator.Progress();
      const std::vector<uint8_t> mask = calibrator.CalibratedMask(32);
      EXPECT_LE(progress.images_used, progress.images_added);
      EXPECT_FALSE(mask.empty());
      ++reads;
    }
  });
  double last_fraction = 0.0;
  for (const ImageMatches& image : rig.noisy) {
    calibrator.AddImage(image);
    const CalibrationProgress progress = calibrator.Progress();
    EXPECT_GE(progress.calibrated_fraction, last_fraction);
    last_fraction = progress.calibrated_fraction;
  }
  done = true;
  reader.join();
  EXPECT_GT(reads.load(), 0);
  const CalibrationProgress full = calibrator.Progress();
  EXPECT_TRUE(full.initialized) << full.message;
  EXPECT_EQ(full.images_added, 10);
  EXPECT_GE(full.images_used, 8);
  EXPECT_GT(full.calibrated_fraction, 0.1);
  EXPECT_GT(full.rms_px, 0.0);
  EXPECT_LT(full.rms_px, 3.0 * kNoisePx);
  const std::vector<uint8_t> mask = calibrator.CalibratedMask(16);
  const int cols = (rig.camera->Width() + 15) / 16, rows = (rig.camera->Height() + 15) / 16;
  ASSERT_EQ(mask.size(), static_cast<size_t>(cols * rows));

  calibrator.RemoveLastImage();
  const CalibrationProgress undone = calibrator.Progress();
  EXPECT_EQ(undone.images_added, 9);
  EXPECT_LE(undone.calibrated_fraction, full.calibrated_fraction);
  GenericCamera camera;
  CalibrationReport report;
  std::string error;
  ASSERT_TRUE(calibrator.Finish(&camera, &report, &error)) << error;
  EXPECT_EQ(report.statistics.num_images, 9);
}

// The held-out error of the progress: the grids that join after the initial calibration are
// posed from the calibrated rays before their own rays join, so their error in that pose is how
// well the calibration predicts an image it has not used. At the detector's noise it is of the
// residual's order; unknown (< 0) while only the initial grids are used.
TEST(CalibratorTest, ProgressGivesTheHeldOutErrorOfTheLatestGrids) {
  const Rig rig = MakeRig("pinhole", 14, kNoisePx);
  CalibratorOptions options;
  options.max_initial_grids = 4;
  IncrementalCalibrator calibrator(rig.board, rig.camera->Width(), rig.camera->Height(), options);
  bool initialized = false;
  for (const ImageMatches& image : rig.noisy) {
    calibrator.AddImage(image);
    const CalibrationProgress progress = calibrator.Progress();
    if (progress.initialized && !initialized) {  // the initial calibration's grids only
      initialized = true;
      EXPECT_EQ(progress.images_used, 3);
      EXPECT_LT(progress.predicted_rms_px, 0.0);
      EXPECT_EQ(progress.predicted_grids, 0);
    }
  }
  const CalibrationProgress full = calibrator.Progress();
  ASSERT_TRUE(full.initialized) << full.message;
  ASSERT_GE(full.images_used, 8);
  EXPECT_EQ(full.predicted_grids, static_cast<int>(kPredictedGrids));
  EXPECT_GT(full.predicted_rms_px, 0.2 * kNoisePx);
  EXPECT_LT(full.predicted_rms_px, 4.0 * kNoisePx);
  EXPECT_GT(full.predicted_rms_px, 0.5 * full.rms_px);
}

}  // namespace
}  // namespace raycal
