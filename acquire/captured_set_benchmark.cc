// Throughput of the capture path's storage: writing frames into a captured set (PNG encoding and
// the fsyncs of two atomic writes per frame), reading a set back (every frame decoded), and the
// replay source serving it unpaced. Frames are 640x480 grey checkerboards with noise, a stand-in
// for real board images (pure noise would not compress and make PNG slower than reality).
#include <benchmark/benchmark.h>
#include <stdlib.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <opencv2/core.hpp>
#include <string>

#include "acquire/captured_set.h"

namespace raycal {
namespace {

constexpr int kWidth = 640;
constexpr int kHeight = 480;
constexpr int kSetFrames = 20;

cv::Mat BoardImage(int seed) {
  cv::Mat image(kHeight, kWidth, CV_8UC1);
  for (int v = 0; v < kHeight; ++v)
    for (int u = 0; u < kWidth; ++u) image.at<uint8_t>(v, u) = ((u / 40 + v / 40) % 2) ? 220 : 30;
  cv::Mat noise(kHeight, kWidth, CV_8UC1);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::NORMAL, 4, 3);  // 8-bit: a mean of 0 would clip half of it
  return image + noise;
}

std::string TempDir() {
  std::string pattern =
      std::filesystem::temp_directory_path().string() + "/bench_captured_set.XXXXXX";
  if (::mkdtemp(pattern.data()) == nullptr) std::abort();
  return pattern;
}

void WriteSet(const std::string& dir, int frames) {
  std::string error;
  auto writer = CapturedSetWriter::Create(dir, {}, "checkerboard:15x11:0.04", &error);
  for (int i = 0; writer != nullptr && i < frames; ++i)
    if (!writer->AddFrame(BoardImage(i), {}, &error)) break;
  if (!error.empty()) std::fprintf(stderr, "%s\n", error.c_str());
}

// Frames per second the writer sustains, manifest rewrite included.
void BM_AddFrame(benchmark::State& state) {
  const std::string root = TempDir();
  const cv::Mat image = BoardImage(1);
  std::string error;
  auto writer = CapturedSetWriter::Create(root + "/set", {}, "", &error);
  for (auto _ : state) {
    if (!writer->AddFrame(image, {}, &error)) state.SkipWithError(error.c_str());
  }
  state.SetItemsProcessed(state.iterations());
  std::filesystem::remove_all(root);
}
BENCHMARK(BM_AddFrame)->Unit(benchmark::kMillisecond)->Iterations(60)->UseRealTime();

// Reading a set of kSetFrames frames, each decoded to prove it whole.
void BM_ReadCapturedSet(benchmark::State& state) {
  const std::string root = TempDir();
  WriteSet(root + "/set", kSetFrames);
  for (auto _ : state) {
    CapturedSet set;
    std::string error;
    if (!ReadCapturedSet(root + "/set", &set, &error)) state.SkipWithError(error.c_str());
  }
  state.SetItemsProcessed(state.iterations() * kSetFrames);
  std::filesystem::remove_all(root);
}
BENCHMARK(BM_ReadCapturedSet)->Unit(benchmark::kMillisecond)->UseRealTime();

// Frames per second of replay:SET_DIR?loop=1, unpaced.
void BM_ReplayNextFrame(benchmark::State& state) {
  const std::string root = TempDir();
  WriteSet(root + "/set", kSetFrames);
  std::unique_ptr<FrameSource> source;
  Status status = OpenFrameSource("replay:" + root + "/set?loop=1", &source);
  if (status.ok()) status = source->Configure({});
  if (status.ok()) status = source->Start();
  for (auto _ : state) {
    Frame frame;
    if (status.ok()) status = source->NextFrame(&frame, std::chrono::milliseconds(1000));
    if (!status.ok()) state.SkipWithError(status.ToString().c_str());
  }
  state.SetItemsProcessed(state.iterations());
  std::filesystem::remove_all(root);
}
BENCHMARK(BM_ReplayNextFrame)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace raycal

BENCHMARK_MAIN();
