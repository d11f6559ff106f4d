// bench_gige: GigE Vision replay through the real stack (GigeServer, i.e. Aravis's camera
// simulator, and the aravis: backend over UDP on 127.0.0.1) in a private network namespace.
// Reports frames/s, per-frame latency from the frame's first packet to its delivery by NextFrame
// (reassembly, resend waits and conversion), and loss counts, at 640x480 and 2592x1944 Mono8.
// Arguments: width, height, GVSP packet size (0: the simulator's 1400 bytes, as on a link with a
// standard MTU; 8192: jumbo frames, as on a link with MTU 9000).
//
//   build/bin/bench_gige [--benchmark_min_time=5]
#include <benchmark/benchmark.h>

#include <ctime>
#include <iostream>
#include <opencv2/core.hpp>

#include "drivers/aravis/gige_server.h"
#include "drivers/aravis/private_network.h"
#include "drivers/frame_source.h"

namespace raycal {
namespace {

int64_t MonotonicNowNs() {
  timespec now{};
  clock_gettime(CLOCK_MONOTONIC, &now);
  return int64_t{now.tv_sec} * 1000000000 + now.tv_nsec;
}

void BM_GigeReplayMono8(benchmark::State& state) {
  const int width = static_cast<int>(state.range(0));
  const int height = static_cast<int>(state.range(1));
  const int64_t packet_size = state.range(2);
  std::vector<cv::Mat> frames;
  cv::RNG rng(1);
  for (int i = 0; i < 4; ++i) {
    cv::Mat frame(height, width, CV_8UC1);
    rng.fill(frame, cv::RNG::UNIFORM, 0, 256);
    frames.push_back(frame);
  }
  GigeServerOptions options;
  options.frames_per_second = 1000;  // the simulator's fastest: the client sets the pace
  std::unique_ptr<GigeServer> server;
  std::unique_ptr<FrameSource> source;
  Status status = GigeServer::Start(frames, options, &server);
  if (status.ok())
    status = OpenFrameSource(packet_size > 0
                                 ? "aravis:127.0.0.1?packet_size=" + std::to_string(packet_size)
                                 : std::string("aravis:127.0.0.1"),
                             &source);
  if (status.ok()) status = source->Configure({});
  if (status.ok()) status = source->Start();
  if (!status.ok()) {
    state.SkipWithError(status.ToString().c_str());
    return;
  }
  int64_t latency_ns = 0;
  int64_t delivered = 0, incomplete = 0, timeouts = 0;
  for (auto _ : state) {
    Frame frame;
    status = source->NextFrame(&frame, std::chrono::milliseconds(2000));
    if (status.ok()) {
      latency_ns += MonotonicNowNs() - frame.timestamp_ns;
      ++delivered;
    } else if (status.code() == StatusCode::kIncompleteFrame) {
      ++incomplete;
    } else if (status.code() == StatusCode::kTimeout) {
      ++timeouts;
    } else {
      state.SkipWithError(status.ToString().c_str());
      break;
    }
  }
  const SourceStats stats = source->Stats();
  if (Status stopped = source->Stop(); !stopped.ok())
    state.SkipWithError(stopped.ToString().c_str());
  state.counters["frames_per_s"] =
      benchmark::Counter(static_cast<double>(delivered), benchmark::Counter::kIsRate);
  state.counters["MB_per_s"] = benchmark::Counter(
      static_cast<double>(delivered) * width * height / 1e6, benchmark::Counter::kIsRate);
  state.counters["latency_ms"] = delivered > 0 ? latency_ns / 1e6 / delivered : 0.0;
  state.counters["incomplete"] = static_cast<double>(incomplete);
  state.counters["timeouts"] = static_cast<double>(timeouts);
  state.counters["failed"] = static_cast<double>(stats.failed);
  state.counters["resent_packets"] = static_cast<double>(stats.resent);
}
BENCHMARK(BM_GigeReplayMono8)
    ->ArgNames({"width", "height", "packet"})
    ->Args({640, 480, 0})
    ->Args({2592, 1944, 0})
    ->Args({2592, 1944, 8192})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(3.0);

}  // namespace
}  // namespace raycal

int main(int argc, char** argv) {
  std::string error;
  if (!raycal::EnterPrivateNetwork(&error)) {
    std::cerr << "bench_gige: " << error << "\n";
    return 1;
  }
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
