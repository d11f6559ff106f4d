// bench_render: images per second of the synthetic rig's renderer (acquire/render/renderer.h) at
// 640x480 and 1280x1024, pinhole and fisheye, default options (3 x 3 supersamples, blur 0.5 px,
// noise 0.5 grey levels), one thread; and the one-off cost of BoardRenderer::Create, which
// unprojects every supersample ray.
#include <benchmark/benchmark.h>

#include <opencv2/core/utility.hpp>
#include <stdexcept>
#include <string>

#include "acquire/render/renderer.h"

namespace raycal {
namespace {

const char* const kCameras[] = {"pinhole", "fisheye"};

struct Scene {
  std::unique_ptr<AnalyticCamera> camera;
  Board board;
  std::vector<SyntheticView> views;
};

Scene MakeScene(const benchmark::State& state) {
  Scene scene;
  std::string error;
  scene.camera = MakeAnalyticCamera(kCameras[state.range(0)], static_cast<int>(state.range(1)),
                                    static_cast<int>(state.range(2)), &error);
  if (!ParseBoardSpec("checkerboard:9x6:0.03", &scene.board, &error))
    throw std::runtime_error(error);
  SyntheticRigOptions rig;
  rig.num_images = 8;
  if (!MakeSyntheticViews(*scene.camera, scene.board, rig, &scene.views, &error))
    throw std::runtime_error(error);
  return scene;
}

void BM_Render(benchmark::State& state) {
  cv::setNumThreads(1);
  const Scene scene = MakeScene(state);
  std::string error;
  const auto renderer = BoardRenderer::Create(*scene.camera, scene.board, {}, &error);
  if (renderer == nullptr || scene.views.empty()) {
    state.SkipWithError(error.c_str());
    return;
  }
  int i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(
        renderer->Render(scene.views[i % scene.views.size()].cam_from_board, i));
    ++i;
  }
  state.SetLabel(std::string(kCameras[state.range(0)]));
  state.counters["frames_per_s"] = benchmark::Counter(i, benchmark::Counter::kIsRate);
}

void BM_CreateRenderer(benchmark::State& state) {
  cv::setNumThreads(1);
  const Scene scene = MakeScene(state);
  std::string error;
  for (auto _ : state) {
    benchmark::DoNotOptimize(BoardRenderer::Create(*scene.camera, scene.board, {}, &error));
  }
  state.SetLabel(std::string(kCameras[state.range(0)]));
}

// Arguments: camera index in kCameras, width, height.
void Sizes(benchmark::internal::Benchmark* b) {
  for (int camera = 0; camera < 2; ++camera) {
    b->Args({camera, 640, 480});
    b->Args({camera, 1280, 1024});
  }
  b->Unit(benchmark::kMillisecond)->ArgNames({"camera", "width", "height"});
}

BENCHMARK(BM_Render)->Apply(Sizes);
BENCHMARK(BM_CreateRenderer)->Apply(Sizes)->Iterations(2);

}  // namespace
}  // namespace raycal

BENCHMARK_MAIN();
