// Test helper: checks shared by the tests of models with ray origins (non-central, axial).
#ifndef RAYCAL_CALIB_TESTING_MODEL_ROUND_TRIP_H_
#define RAYCAL_CALIB_TESTING_MODEL_ROUND_TRIP_H_

#include <gtest/gtest.h>

#include <string>

#include "calib/generic_camera.h"
#include "calib/model_io.h"
#include "calib/statistics.h"

namespace raycal {

// The model's own rays answer inside its mask (unproject then project of the point 0.5 m along
// each sample's ray comes back within 1e-3 px, for at least 90% of the samples), and the model file
// keeps the kind, the origins and the directions (to 1e-9).
inline void ExpectRoundTripsAndModelFile(const GenericCamera& camera,
                                         const CalibrationStatistics& statistics) {
  int round_trips = 0;
  for (const RaySample& sample : camera.samples) {
    Ray ray;
    ASSERT_TRUE(camera.Unproject(sample.pixel, &ray));
    Eigen::Vector2d pixel;
    if (camera.Project(ray.At(0.5), &pixel)) {
      EXPECT_LT((pixel - sample.pixel).norm(), 1e-3);
      ++round_trips;
    }
  }
  EXPECT_GT(round_trips, 0.9 * camera.samples.size());
  GenericCamera read;
  std::string error;
  ASSERT_TRUE(
      ModelFromJson(ModelToJson(camera, statistics, ModelProvenance{}), &read, nullptr, &error))
      << error;
  EXPECT_EQ(read.kind, camera.kind);
  for (const RaySample& sample : camera.samples) {
    Ray a, b;
    ASSERT_TRUE(camera.Unproject(sample.pixel, &a) && read.Unproject(sample.pixel, &b));
    EXPECT_LT((a.origin - b.origin).norm(), 1e-9);
    EXPECT_LT((a.direction - b.direction).norm(), 1e-9);
  }
}

}  // namespace raycal

#endif  // RAYCAL_CALIB_TESTING_MODEL_ROUND_TRIP_H_
