// The axial kind (calib/axial_kind.h): the axis fit on exact rays, and calibrations through
// IncrementalCalibrator on exact synthetic points.
#include "calib/axial_kind.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>

#include "calib/calibrator.h"
#include "calib/ground_truth_error.h"
#include "calib/model_io.h"
#include "calib/testing/model_round_trip.h"
#include "calib/testing/synthetic_scene.h"

namespace raycal {
namespace {

double DistanceBetweenLines(const Ray& a, const Ray& b) {
  const Eigen::Vector3d n = a.direction.cross(b.direction);
  if (n.norm() < 1e-12) return a.DistanceTo(b.origin);
  return std::abs((b.origin - a.origin).dot(n.normalized()));
}

// The true rays of an analytic camera every step_px pixels.
std::vector<Ray> TrueRays(const AnalyticCamera& camera, double step_px) {
  std::vector<Ray> rays;
  for (double v = 0; v < camera.Height(); v += step_px) {
    for (double u = 0; u < camera.Width(); u += step_px) {
      Ray ray;
      if (camera.Unproject({u, v}, &ray)) rays.push_back(ray);
    }
  }
  return rays;
}

TEST(FitAxis, TheSphericalMirrorsAxisIsItsZAxis) {
  std::string error;
  const auto camera = MakeAnalyticCamera("spherecata", 320, 240, &error);
  ASSERT_NE(camera, nullptr) << error;
  const std::vector<Ray> rays = TrueRays(*camera, 8.0);
  ASSERT_GT(rays.size(), 100u);
  // The rays are not central: no point lies on all of them.
  Ray axis;
  ASSERT_TRUE(FitAxis(rays, &axis));
  EXPECT_GT(std::abs(axis.direction.z()), 1.0 - 1e-9);
  EXPECT_LT(axis.origin.norm(), 1e-9);
  for (const Ray& ray : rays) EXPECT_LT(DistanceBetweenLines(axis, ray), 1e-9);
}

TEST(FitAxis, TwoCentresGiveTheirBaseline) {
  const Eigen::Vector3d c1(0.1, -0.02, 0.3), c2(-0.05, 0.04, 0.25);
  std::vector<Ray> rays;
  for (int i = 0; i < 40; ++i) {
    const Eigen::Vector3d d =
        Eigen::Vector3d(std::sin(i * 0.7), std::cos(i * 1.3), 2.0 + std::sin(i * 0.2)).normalized();
    rays.push_back({i % 2 ? c1 : c2, d});
  }
  Ray axis;
  ASSERT_TRUE(FitAxis(rays, &axis));
  EXPECT_LT(axis.DistanceTo(c1), 1e-9);
  EXPECT_LT(axis.DistanceTo(c2), 1e-9);
  double sin2 = 0.0;
  const double t = AxisParameter(axis, rays[1], &sin2);
  EXPECT_GT(sin2, 0.0);
  EXPECT_LT((axis.At(t) - c1).norm(), 1e-9);
}

TEST(FitAxis, ThreeCentresOffOneLineAreNotAxial) {
  const std::array<Eigen::Vector3d, 3> centres = {Eigen::Vector3d(0.0, 0.0, 0.0),
                                                  Eigen::Vector3d(0.05, 0.0, 0.0),
                                                  Eigen::Vector3d(0.0, 0.05, 0.0)};
  std::vector<Ray> rays;
  for (int i = 0; i < 60; ++i) {
    const Eigen::Vector3d d =
        Eigen::Vector3d(std::sin(i * 0.7), std::cos(i * 1.3), 2.0 + std::sin(i * 0.2)).normalized();
    rays.push_back({centres[i % 3], d});
  }
  Ray axis;
  ASSERT_TRUE(FitAxis(rays, &axis));
  double worst = 0.0;
  for (const Ray& ray : rays) worst = std::max(worst, DistanceBetweenLines(axis, ray));
  EXPECT_GT(worst, 1e-3);
  EXPECT_FALSE(FitAxis({rays[0], rays[1], rays[2]}, &axis)) << "four rays at least";
}

SyntheticScene SphericalMirror(int num_images) {
  SyntheticScene rig;
  std::string error;
  SyntheticRigOptions options;
  options.num_images = num_images;
  EXPECT_TRUE(
      MakeSyntheticScene("spherecata", "checkerboard:7x5:0.04", options, 0.0, 1, &rig, &error))
      << error;
  // Numbered as a detector numbers the mirror-reversed images (calib/noncentral_kind_test.cc).
  NumberAsMirrorReversed(&rig);
  return rig;
}

bool Calibrate(const SyntheticScene& rig, CameraKind kind, GenericCamera* camera,
               CalibrationReport* report, std::string* error) {
  CalibratorOptions options;
  options.kind = kind;
  options.defer_to_finish = true;
  IncrementalCalibrator calibrator(rig.board, rig.camera->Width(), rig.camera->Height(), options);
  for (const ImageMatches& image : rig.noisy) calibrator.AddImage(image);
  return calibrator.Finish(camera, report, error);
}

// The spherical mirror seen on its axis (exact points): every ray of the axial model cuts one
// line, the rays are as close to the truth as the non-central model's, and the model file keeps
// them.
TEST(AxialCalibration, TheSphericalMirrorIsAxial) {
  const SyntheticScene rig = SphericalMirror(12);
  GenericCamera camera;
  CalibrationReport report;
  std::string error;
  ASSERT_TRUE(Calibrate(rig, CameraKind::kAxial, &camera, &report, &error)) << error;
  EXPECT_EQ(camera.kind, CameraKind::kAxial);
  ASSERT_FALSE(camera.origins.empty());
  // The origin field's control points lie on one line, the axis.
  std::vector<Ray> rays;
  for (const RaySample& sample : camera.samples) rays.push_back(sample.ray);
  Ray axis;
  ASSERT_TRUE(FitAxis(rays, &axis));
  for (const Eigen::Vector3d& c : camera.origins.control) EXPECT_LT(axis.DistanceTo(c), 1e-9);
  for (const Ray& ray : rays) EXPECT_LT(DistanceBetweenLines(axis, ray), 1e-9);
  const GroundTruthError truth = CompareWithTruth(camera, *rig.camera, rig.board, rig.noisy);
  std::printf(
      "axial: %d images, reprojection %.4f px, angle %.4f deg, distance %.3f mm, union %.3f\n",
      report.statistics.num_images, report.statistics.rms_reprojection_px,
      truth.rms_angle_rad * 180 / M_PI, truth.rms_distance_m * 1e3,
      truth.union_calibrated_fraction);
  EXPECT_TRUE(truth.mirrored);
  EXPECT_LT(report.statistics.rms_reprojection_px, 0.05);
  EXPECT_LT(truth.rms_angle_rad, 0.3 * M_PI / 180);
  EXPECT_LT(truth.rms_distance_m, 1e-3);
  EXPECT_GT(truth.union_calibrated_fraction, 0.95);
  EXPECT_EQ(camera.kind, CameraKind::kAxial);
  // Unproject then project comes back; the model file keeps the kind and the rays.
  ExpectRoundTripsAndModelFile(camera, report.statistics);
}

// A central camera (pinhole, 0.3 px of noise): the axial model's held-out reprojection error is
// not below the central model's by more than the model selection's tolerance (10%), so `auto`
// keeps the central model.
TEST(AxialCalibration, APinholeIsNoBetterAxialOnHeldOutImages) {
  SyntheticScene rig;
  std::string error;
  SyntheticRigOptions options;
  options.num_images = 8;
  ASSERT_TRUE(
      MakeSyntheticScene("pinhole", kTestBoardSpec, options, 0.3, 1, &rig, &error, 320, 240))
      << error;
  SyntheticScene train;
  train.camera = MakeAnalyticCamera("pinhole", 320, 240, &error);
  train.board = rig.board;
  std::vector<ImageMatches> held;
  for (size_t i = 0; i < rig.noisy.size(); ++i) {
    (i % 4 == 0 ? held : train.noisy).push_back(rig.noisy[i]);
  }
  double rms[2] = {0.0, 0.0};
  const CameraKind kinds[2] = {CameraKind::kCentral, CameraKind::kAxial};
  for (int k = 0; k < 2; ++k) {
    GenericCamera camera;
    CalibrationReport report;
    ASSERT_TRUE(Calibrate(train, kinds[k], &camera, &report, &error)) << error;
    EXPECT_EQ(camera.kind, kinds[k]);
    double sum = 0.0;
    int n = 0;
    for (const ImageMatches& image : held) {
      ImageStatistics stats;
      Eigen::Isometry3d cam_from_board;
      ASSERT_TRUE(EvaluateHeldOutImage(camera, image, &stats, &cam_from_board, &error)) << error;
      const int projected = stats.num_points - stats.num_not_projected;
      sum += projected * stats.rms_reprojection_px * stats.rms_reprojection_px;
      n += projected;
    }
    ASSERT_GT(n, 0);
    rms[k] = std::sqrt(sum / n);
  }
  std::printf("pinhole held-out: central %.4f px, axial %.4f px\n", rms[0], rms[1]);
  EXPECT_GT(rms[1], 0.9 * rms[0]);
}

}  // namespace
}  // namespace raycal
