// bench_undistort: `raycal undistort` on a 1200x900 (1.08 Mpixel) model, one core
// (cv::setNumThreads(1)). The model: a GenericCamera fitted to the directions of the analytic
// 195-degree equidistant fisheye (no base, every cell calibrated), written to a temporary file.
//   BM_BuildMaps          the command with --maps: read the model, build the pinhole maps (90
//                         degrees, the model's size), write them (the maps' time is in stderr)
//   BM_Remap/C            once the maps exist (read from that file with cv::FileStorage, as a
//                         user would): cv::remap of a C-channel 8-bit image, bilinear, float maps
//   BM_RemapFixed/C       the same with the maps converted to fixed point (cv::convertMaps)
// Counter images/s. Numbers and command: docs/undistort.md, "Speed".
#include <benchmark/benchmark.h>

#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "calib/model_io.h"
#include "calib/synthetic/analytic_camera.h"
#include "tools/command.h"

namespace raycal {
namespace {

constexpr int kWidth = 1200, kHeight = 900;  // pixels

std::string Folder() {
  const std::string dir =
      (std::filesystem::temp_directory_path() / "raycal_bench_undistort").string();
  std::filesystem::create_directories(dir);
  return dir;
}

// Writes the model (see the file comment); false with a sentence.
bool WriteFisheyeModel(const std::string& path, std::string* error) {
  auto truth = MakeAnalyticCamera("fisheye", kWidth, kHeight, error);
  if (!truth) return false;
  GenericCamera camera;
  camera.width = kWidth;
  camera.height = kHeight;
  camera.directions = PixelSpline::Layout(kWidth, kHeight, 50.0);
  std::vector<DirectionObservation> observations;
  for (double v = 0; v < kHeight; v += 6) {
    for (double u = 0; u < kWidth; u += 6) {
      Ray ray;
      if (truth->Unproject({u, v}, &ray)) observations.push_back({{u, v}, ray.direction});
    }
  }
  if (!FitDirectionSpline(observations, 1e-6, 2.0, &camera.directions, error)) return false;
  camera.mask.cell_px = 8;
  camera.mask.cols = (kWidth + 7) / 8;
  camera.mask.rows = (kHeight + 7) / 8;
  camera.mask.cells.assign(camera.mask.cols * camera.mask.rows, 0);
  for (int r = 0; r < camera.mask.rows; ++r) {
    for (int c = 0; c < camera.mask.cols; ++c) {
      RaySample sample;
      sample.pixel = {c * 8 + 3.5, r * 8 + 3.5};
      if (!truth->Unproject(sample.pixel, &sample.ray)) continue;
      camera.mask.cells[r * camera.mask.cols + c] = 1;
      sample.num_points = 1;
      camera.samples.push_back(sample);
    }
  }
  return WriteModel(path, camera, {}, {}, error);
}

int RunCommand(std::vector<std::string> args) {
  for (const Command& command : Commands()) {
    if (args[0] != command.name) continue;
    std::vector<char*> argv;
    for (std::string& arg : args) argv.push_back(arg.data());
    return command.run(static_cast<int>(argv.size()), argv.data());
  }
  return -1;
}

// The maps file, made once.
const std::string& MapsPath() {
  static const std::string path = [] {
    const std::string model = Folder() + "/model.json", maps = Folder() + "/maps.yml";
    std::string error;
    if (!WriteFisheyeModel(model, &error) ||
        RunCommand({"undistort", model, "--maps", maps}) != 0) {
      return std::string();
    }
    return maps;
  }();
  return path;
}

void BM_BuildMaps(benchmark::State& state) {
  cv::setNumThreads(1);
  const std::string model = Folder() + "/model.json", maps = Folder() + "/maps_build.yml";
  std::string error;
  if (!WriteFisheyeModel(model, &error)) {
    state.SkipWithError(error.c_str());
    return;
  }
  for (auto _ : state) {
    if (RunCommand({"undistort", model, "--maps", maps}) != 0) {
      state.SkipWithError("raycal undistort failed");
      return;
    }
  }
}
BENCHMARK(BM_BuildMaps)->Unit(benchmark::kSecond)->Iterations(1);

void Remap(benchmark::State& state, bool fixed_point) {
  cv::setNumThreads(1);
  if (MapsPath().empty()) {
    state.SkipWithError("the maps could not be made");
    return;
  }
  cv::FileStorage storage(MapsPath(), cv::FileStorage::READ);
  cv::Mat map_x, map_y;
  storage["map_x"] >> map_x;
  storage["map_y"] >> map_y;
  if (fixed_point) cv::convertMaps(cv::Mat(map_x), cv::Mat(map_y), map_x, map_y, CV_16SC2);
  const int channels = static_cast<int>(state.range(0));
  cv::Mat image(kHeight, kWidth, CV_8UC(channels));
  cv::randu(image, cv::Scalar::all(0), cv::Scalar::all(255));
  cv::Mat out;
  for (auto _ : state) {
    cv::remap(image, out, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar::all(0));
    benchmark::DoNotOptimize(out.data);
  }
  state.counters["images/s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

void BM_Remap(benchmark::State& state) { Remap(state, false); }
void BM_RemapFixed(benchmark::State& state) { Remap(state, true); }
BENCHMARK(BM_Remap)->Arg(1)->Arg(3)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RemapFixed)->Arg(1)->Arg(3)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace raycal
BENCHMARK_MAIN();
