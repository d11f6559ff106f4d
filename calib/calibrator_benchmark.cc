// bench_calibrate: batch calibration time of the synthetic rig (pinhole, checkerboard 9x6, 0.3 px
// noise) against the number of images (the paper-sized problem is 24 images, about 1,300 points
// here) and the lattice density (ray spacing in pixels). One core (Ceres runs single-threaded).
#include <random>

#include <benchmark/benchmark.h>

#include "calib/calibrator.h"
#include "calib/synthetic/synthetic_rig.h"

namespace raycal {
namespace {

void BM_Calibrate(benchmark::State& state) {
  const int num_images = static_cast<int>(state.range(0));
  std::string error;
  const auto camera = MakeAnalyticCamera("pinhole", 0, 0, &error);
  Board board;
  ParseBoardSpec("checkerboard:9x6:0.03", &board, &error);
  SyntheticRigOptions rig;
  rig.num_images = num_images;
  std::vector<SyntheticView> views;
  if (camera == nullptr || !MakeSyntheticViews(*camera, board, rig, &views, &error)) {
    state.SkipWithError(error.c_str());
    return;
  }
  std::mt19937 rng(1);
  std::normal_distribution<double> noise(0.0, 0.3);
  std::vector<ImageMatches> images;
  int points = 0;
  for (const SyntheticView& view : views) {
    ImageMatches image = view.matches;
    for (Match& m : image.matches) m.pixel += Eigen::Vector2d(noise(rng), noise(rng));
    points += static_cast<int>(image.matches.size());
    images.push_back(image);
  }
  CalibratorOptions options;
  options.defer_to_finish = true;
  options.ray_spacing_px = static_cast<int>(state.range(1));
  int rays = 0;
  for (auto _ : state) {
    IncrementalCalibrator calibrator(board, camera->Width(), camera->Height(), options);
    for (const ImageMatches& image : images) calibrator.AddImage(image);
    GenericCamera model;
    CalibrationReport report;
    if (!calibrator.Finish(&model, &report, &error)) {
      state.SkipWithError(error.c_str());
      return;
    }
    rays = report.statistics.num_rays;
  }
  state.counters["points"] = points;
  state.counters["rays"] = rays;
}

BENCHMARK(BM_Calibrate)
    ->Args({6, 8})->Args({12, 8})->Args({24, 8})->Args({24, 4})->Args({24, 2})
    ->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace
}  // namespace raycal

BENCHMARK_MAIN();
