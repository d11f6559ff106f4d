// The non-central kind through IncrementalCalibrator (calib/noncentral_kind.h).
#include <gtest/gtest.h>

#include <cmath>

#include "calib/calibrator.h"
#include "calib/ground_truth_error.h"
#include "calib/model_io.h"
#include "calib/testing/model_round_trip.h"
#include "calib/testing/synthetic_scene.h"

namespace raycal {
namespace {

SyntheticScene MakeRig(const std::string& camera_name, int num_images, double noise_px) {
  SyntheticScene rig;
  std::string error;
  SyntheticRigOptions options;
  options.num_images = num_images;
  EXPECT_TRUE(MakeSyntheticScene(camera_name, kTestBoardSpec, options, noise_px, 1, &rig, &error))
      << error;
  return rig;
}

bool Calibrate(const SyntheticScene& rig, GenericCamera* camera, CalibrationReport* report,
               std::string* error) {
  CalibratorOptions options;
  options.kind = CameraKind::kNonCentral;
  options.defer_to_finish = true;
  IncrementalCalibrator calibrator(rig.board, rig.camera->Width(), rig.camera->Height(), options);
  for (const ImageMatches& image : rig.noisy) calibrator.AddImage(image);
  return calibrator.Finish(camera, report, error);
}

struct Case {
  std::string camera;
  int images;
  double noise_px;
  double max_rms_angle_rad;
  double max_rms_distance_m;
  double min_union_fraction;
};

class NonCentralCalibrationTest : public testing::TestWithParam<Case> {};

TEST_P(NonCentralCalibrationTest, RaysAreCloseToTheTruth) {
  const Case c = GetParam();
  const SyntheticScene rig = MakeRig(c.camera, c.images, c.noise_px);
  GenericCamera camera;
  CalibrationReport report;
  std::string error;
  ASSERT_TRUE(Calibrate(rig, &camera, &report, &error)) << error;
  EXPECT_EQ(camera.kind, CameraKind::kNonCentral);
  EXPECT_FALSE(camera.origins.empty());
  const GroundTruthError truth = CompareWithTruth(camera, *rig.camera, rig.board, rig.noisy);
  std::printf("%s: %d of %d images, angle %.4f deg, distance %.3f mm at %.1f m, union %.3f\n",
              c.camera.c_str(), report.statistics.num_images, c.images,
              truth.rms_angle_rad * 180 / M_PI, truth.rms_distance_m * 1e3, kRayDistanceDepthM,
              truth.union_calibrated_fraction);
  EXPECT_LT(truth.rms_angle_rad, c.max_rms_angle_rad);
  EXPECT_LT(truth.rms_distance_m, c.max_rms_distance_m);
  EXPECT_GT(truth.union_calibrated_fraction, c.min_union_fraction);
  EXPECT_EQ(camera.kind, CameraKind::kNonCentral);
  // Unproject then project comes back; the model file keeps the kind and the rays.
  ExpectRoundTripsAndModelFile(camera, report.statistics);
}

INSTANTIATE_TEST_SUITE_P(Cameras, NonCentralCalibrationTest,
                         // rig3 (three pinholes 2 to 5 cm apart), exact points: 0.0006 degrees
                         // and 0.28 mm at 0.5 m over the 43% of the boards' union seen by two
                         // boards (the rest is not calibrated: a line needs two points).
                         testing::Values(Case{"rig3", 10, 0.0, 2e-4, 1e-3, 0.35}),
                         [](const testing::TestParamInfo<Case>& info) {
                           return info.param.camera;
                         });

// The spherical mirror (exact points, numbered as a detector numbers its mirror-reversed images):
// the three grids do not give a non-central start, so the central calibration starts it and is
// relaxed (a free origin field, the poses refined with it on every detected point). Its model
// then covers the whole union of the boards and is closer to the truth than the central model
// (0.21 degrees and 0.63 mm at 0.5 m against 0.46 degrees; the lines' model was 3.9 degrees,
// 2.6 px).
TEST(NonCentralCalibration, TheSphericalMirrorRelaxesTheCentralStart) {
  SyntheticScene rig;
  std::string error;
  SyntheticRigOptions options;
  options.num_images = 12;
  ASSERT_TRUE(
      MakeSyntheticScene("spherecata", "checkerboard:7x5:0.04", options, 0.0, 1, &rig, &error))
      << error;
  NumberAsMirrorReversed(&rig);
  GenericCamera camera;
  CalibrationReport report;
  ASSERT_TRUE(Calibrate(rig, &camera, &report, &error)) << error;
  EXPECT_EQ(camera.kind, CameraKind::kNonCentral);
  EXPECT_EQ(report.statistics.noncentral_poses, "interpolant");
  EXPECT_LT(report.statistics.rms_reprojection_px, 0.05);
  const GroundTruthError truth = CompareWithTruth(camera, *rig.camera, rig.board, rig.noisy);
  EXPECT_TRUE(truth.mirrored);
  EXPECT_LT(truth.rms_angle_rad, 0.3 * M_PI / 180);
  EXPECT_LT(truth.rms_distance_m, 1e-3);
  EXPECT_GT(truth.union_calibrated_fraction, 0.95);
}

}  // namespace
}  // namespace raycal
