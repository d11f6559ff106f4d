// bench_detect: detection time per frame on 1280x1024 synthetic frames of a moving checkerboard
// (acquire/render/renderer.h), live mode as the capture preview runs it (tracking, and cold frames
// without a previous detection; the full detector in the background) beside the full mode.
// Counters: points found per frame and their RMS error against the exact projections, pixels.
#include <benchmark/benchmark.h>

#include <cmath>
#include <opencv2/core/utility.hpp>
#include <stdexcept>
#include <vector>

#include "acquire/detector.h"
#include "acquire/render/renderer.h"
#include "calib/synthetic/analytic_camera.h"

namespace raycal {
namespace {

struct Frames {
  Board board;
  std::vector<cv::Mat> images;
  std::vector<std::vector<Eigen::Vector2d>> truth;  // by point id
};

// 30 frames of a 9x6 board drifting and turning slowly in front of the pinhole camera; with
// cut_by_border, 0.3 m further left, so that the image's left border cuts it (a board the live
// mode cannot find: what it costs to look for it).
Frames MakeMovingBoard(bool cut_by_border) {
  Frames f;
  std::string error;
  if (!ParseBoardSpec("checkerboard:9x6:0.04", &f.board, &error)) throw std::runtime_error(error);
  const auto camera = MakeAnalyticCamera("pinhole", 1280, 1024, &error);
  RenderOptions options;
  options.supersample = 2;
  options.noise_sigma = 1.5;
  options.blur_sigma_px = 0.6;
  const auto renderer = BoardRenderer::Create(*camera, f.board, options, &error);
  for (int i = 0; i < 30; ++i) {
    Eigen::Isometry3d cam_from_board = Eigen::Isometry3d::Identity();
    cam_from_board.linear() = (Eigen::AngleAxisd(0.2 + 0.005 * i, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(-0.15, Eigen::Vector3d::UnitX()))
                                  .toRotationMatrix();
    cam_from_board.translation() =
        Eigen::Vector3d(-0.16 + 0.002 * i - (cut_by_border ? 0.3 : 0.0), -0.1, 0.6);
    f.images.push_back(renderer->Render(cam_from_board, i));
    std::vector<Eigen::Vector2d> truth;
    for (int id = 0; id < f.board.NumPoints(); ++id) {
      const Eigen::Vector2d x = f.board.PointInBoard(id);
      Eigen::Vector2d pixel = Eigen::Vector2d::Constant(NAN);
      camera->Project(cam_from_board * Eigen::Vector3d(x.x(), x.y(), 0.0), &pixel);
      truth.push_back(pixel);
    }
    f.truth.push_back(truth);
  }
  return f;
}

const Frames& MovingBoard(bool cut_by_border) {
  static const Frames whole = MakeMovingBoard(false);
  static const Frames cut = MakeMovingBoard(true);
  return cut_by_border ? cut : whole;
}

void Run(benchmark::State& state, bool live, bool fresh_detector_per_frame,
         bool cut_by_border = false) {
  cv::setNumThreads(1);  // the target is one core
  const Frames& frames = MovingBoard(cut_by_border);
  std::string error;
  DetectorOptions options;
  options.live = live;
  options.background = live;  // as the capture preview runs it
  std::unique_ptr<Detector> detector = MakeDetector(frames.board, options, &error);
  size_t frame = 0;
  double points = 0, squared_error = 0, frames_done = 0;
  for (auto _ : state) {
    if (fresh_detector_per_frame) {
      state.PauseTiming();
      detector = MakeDetector(frames.board, options, &error);
      state.ResumeTiming();
    }
    Detection detection;
    detector->Detect(frames.images[frame], &detection, &error);
    state.PauseTiming();
    for (const DetectedPoint& p : detection.points) {
      double nearest = INFINITY;
      for (const Eigen::Vector2d& t : frames.truth[frame])
        nearest = std::min(nearest, (t - p.pixel).norm());
      squared_error += nearest * nearest;
      ++points;
    }
    ++frames_done;
    frame = (frame + 1) % frames.images.size();
    state.ResumeTiming();
  }
  state.counters["points_per_frame"] = points / std::max(1.0, frames_done);
  state.counters["rms_px"] = points > 0 ? std::sqrt(squared_error / points) : NAN;
  state.counters["fps"] = benchmark::Counter(frames_done, benchmark::Counter::kIsRate);
}

void BM_DetectLiveTracking(benchmark::State& state) { Run(state, true, false); }
void BM_DetectLiveCold(benchmark::State& state) { Run(state, true, true); }
void BM_DetectFull(benchmark::State& state) { Run(state, false, true); }
void BM_DetectLiveColdCutBoard(benchmark::State& state) { Run(state, true, true, true); }

BENCHMARK(BM_DetectLiveTracking)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_DetectLiveCold)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_DetectFull)->Unit(benchmark::kMillisecond)->Iterations(5);
BENCHMARK(BM_DetectLiveColdCutBoard)->Unit(benchmark::kMillisecond)->Iterations(30);

}  // namespace
}  // namespace raycal

BENCHMARK_MAIN();
