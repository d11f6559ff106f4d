// Frames per second and per-frame latency of the V4L2 backend through the fake kernel device at
// 640x480 YUYV. The fake captures on demand, so this measures the backend's own cost per frame
// (poll, DQBUF, conversion, QBUF) plus the fake's copy into the mapped buffer, with no camera
// pacing. Latency is from the frame's capture timestamp to NextFrame returning it.
//   build-v4l2/bin/bench_v4l2
#include <benchmark/benchmark.h>
#include <time.h>

#include "drivers/v4l2/fake_v4l2_device.h"
#include "drivers/v4l2/v4l2_source.h"

namespace raycal {
namespace {

int64_t MonotonicNowNs() {
  timespec now;
  clock_gettime(CLOCK_MONOTONIC, &now);
  return static_cast<int64_t>(now.tv_sec) * 1000000000 + now.tv_nsec;
}

void BM_V4l2FakeYuyv640x480(benchmark::State& state, const char* uri_text) {
  FakeV4l2Camera camera;
  camera.formats = {{V4L2_PIX_FMT_YUYV, {{640, 480}}}};
  FakeV4l2Device device(camera);
  SourceUri uri;
  std::unique_ptr<FrameSource> source;
  if (!SourceUri::Parse(uri_text, &uri).ok() || !OpenV4l2Source(uri, device, &source).ok() ||
      !source->Configure({}).ok() || !source->Start().ok()) {
    state.SkipWithError("cannot start the V4L2 source on the fake device");
    return;
  }
  double latency_sum_us = 0.0, latency_max_us = 0.0;
  uint64_t errors = 0;
  for (auto _ : state) {
    Frame frame;
    if (!source->NextFrame(&frame, std::chrono::milliseconds(1000)).ok()) {
      ++errors;
      continue;
    }
    const double latency_us = (MonotonicNowNs() - frame.timestamp_ns) / 1000.0;
    latency_sum_us += latency_us;
    latency_max_us = std::max(latency_max_us, latency_us);
    benchmark::DoNotOptimize(frame.image.data);
  }
  const SourceStats stats = source->Stats();
  state.SetItemsProcessed(static_cast<int64_t>(stats.completed));
  state.counters["fps"] =
      benchmark::Counter(static_cast<double>(stats.completed), benchmark::Counter::kIsRate);
  state.counters["latency_mean_us"] = stats.completed ? latency_sum_us / stats.completed : 0.0;
  state.counters["latency_max_us"] = latency_max_us;
  state.counters["lost"] = static_cast<double>(stats.failed + errors);
}

BENCHMARK_CAPTURE(BM_V4l2FakeYuyv640x480, mono, "v4l2:/dev/video0")
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_V4l2FakeYuyv640x480, bgr, "v4l2:/dev/video0?output=bgr")
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();

}  // namespace
}  // namespace raycal

BENCHMARK_MAIN();
