// bench_capture: the capture preview at 1280x1024 (docs/benchmarks.md).
//   BM_Preview             one preview frame: NextFrame, live detection, the acceptance rules and
//                          the overlay drawing, on a board drifting and coming to rest (a video);
//                          keeps up with 30 frames/s if frame_ms < 33.3.
//   BM_PreviewCalibrating  the same while the background calibrator works on accepted frames:
//                          frame_ms over the frames seen while it had work queued or running,
//                          accept frames (which also write a PNG) reported apart.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <filesystem>

#include "acquire/capture_session.h"
#include "acquire/capture_view.h"
#include "tests/capture_test_scene.h"

namespace raycal {
namespace {

using testing::PinholeScene;

PinholeScene BigScene() {
  PinholeScene scene = testing::DefaultScene();
  scene.width = 1280;
  scene.height = 1024;
  scene.focal_px = 1000.0;
  return scene;
}

// Video of the board visiting `stops` poses: 8 frames moving 2 px per frame, 6 at rest at each.
std::vector<cv::Mat> Video(const PinholeScene& scene,
                           const std::vector<std::array<double, 5>>& stops) {
  std::vector<cv::Mat> frames;
  for (const auto& p : stops) {
    for (int i = 8; i > 0; --i)
      frames.push_back(scene.Render(scene.Pose(p[0] - 0.0012 * i, p[1], p[2], p[3], p[4])));
    for (int i = 0; i < 6; ++i) frames.push_back(frames.back());
  }
  return frames;
}

// CPU time of the calling thread: what the preview itself spends, whatever else loads the machine.
double ThreadCpuMs() {
  timespec now{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &now);
  return now.tv_sec * 1e3 + now.tv_nsec * 1e-6;
}

struct PreviewRun {
  std::vector<double> ms;         // per preview frame, wall clock
  std::vector<double> cpu_ms;     // per preview frame, the preview thread's CPU time
  std::vector<bool> calibrating;  // calibrator busy during that frame
  std::vector<bool> accepted;
};

PreviewRun RunPreview(const std::vector<cv::Mat>& frames, const PinholeScene& scene,
                      const std::string& dir) {
  std::filesystem::remove_all(dir);
  testing::VectorSource source(frames);
  std::string error;
  auto session =
      CaptureSession::Create(&source, scene.board, dir, CaptureOptions(), nullptr, &error);
  PreviewRun run;
  if (!session) return run;
  CoverageLayer layer;
  while (true) {
    const auto start = std::chrono::steady_clock::now();
    const double cpu_start = ThreadCpuMs();
    FrameDecision decision;
    const StepResult step = session->Step(&decision, &error);
    if (step != StepResult::kFrame) break;
    const bool busy = session->Progress().calibration_pending > 0;
    benchmark::DoNotOptimize(DrawCaptureOverlay(*session, &layer));
    run.ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
            .count());
    run.cpu_ms.push_back(ThreadCpuMs() - cpu_start);
    run.calibrating.push_back(busy);
    run.accepted.push_back(decision.verdict == FrameVerdict::kAccepted);
  }
  std::filesystem::remove_all(dir);
  return run;
}

void Report(benchmark::State& state, const std::vector<double>& ms, const std::string& prefix) {
  if (ms.empty()) return;
  std::vector<double> sorted = ms;
  std::sort(sorted.begin(), sorted.end());
  double sum = 0.0;
  for (double m : ms) sum += m;
  state.counters[prefix + "frames"] = static_cast<double>(ms.size());
  state.counters[prefix + "mean_ms"] = sum / ms.size();
  state.counters[prefix + "p95_ms"] = sorted[static_cast<size_t>(0.95 * (sorted.size() - 1))];
  state.counters[prefix + "max_ms"] = sorted.back();
}

void BM_Preview(benchmark::State& state) {
  const PinholeScene scene = BigScene();
  const std::vector<cv::Mat> frames =
      Video(scene, {testing::VariedPoses()[0], testing::VariedPoses()[1]});
  std::vector<double> all, cpu;
  for (auto _ : state) {
    const PreviewRun run = RunPreview(frames, scene, "/tmp/raycal_bench_preview");
    all.insert(all.end(), run.ms.begin(), run.ms.end());
    cpu.insert(cpu.end(), run.cpu_ms.begin(), run.cpu_ms.end());
  }
  Report(state, all, "");
  Report(state, cpu, "cpu_");
  double sum = 0.0;
  for (double m : all) sum += m;
  state.counters["frames_per_s"] = all.empty() ? 0.0 : 1000.0 * all.size() / sum;
}
BENCHMARK(BM_Preview)->Unit(benchmark::kMillisecond)->Iterations(1);

void BM_PreviewCalibrating(benchmark::State& state) {
  const PinholeScene scene = BigScene();
  const std::vector<cv::Mat> frames = Video(scene, testing::VariedPoses());
  std::vector<double> calibrating, idle, accepting, accepting_cpu, calibrating_cpu, idle_cpu;
  for (auto _ : state) {
    const PreviewRun run = RunPreview(frames, scene, "/tmp/raycal_bench_calibrating");
    for (size_t i = 0; i < run.ms.size(); ++i) {
      if (run.accepted[i]) {
        accepting.push_back(run.ms[i]);
        accepting_cpu.push_back(run.cpu_ms[i]);
      } else {
        (run.calibrating[i] ? calibrating : idle).push_back(run.ms[i]);
        (run.calibrating[i] ? calibrating_cpu : idle_cpu).push_back(run.cpu_ms[i]);
      }
    }
  }
  Report(state, calibrating, "calibrating_");
  Report(state, calibrating_cpu, "calibrating_cpu_");
  Report(state, idle, "idle_");
  Report(state, idle_cpu, "idle_cpu_");
  Report(state, accepting, "accept_");
  // What saving costs the preview thread itself (the writer thread saves off it).
  Report(state, accepting_cpu, "accept_cpu_");
}
BENCHMARK(BM_PreviewCalibrating)->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace
}  // namespace raycal

BENCHMARK_MAIN();
