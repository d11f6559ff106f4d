// bench_calibrate_rig: `raycal calibrate` of the real four-camera rig (caliscope_4cam_charuco,
// docs/rig-set.md, "The caliscope rig"), the time target: under 60 s of one core,
// detection included. Process CPU time (MeasureProcessCPUTime), one iteration each:
//   BM_CalibrateVideoRig  the whole command, `raycal calibrate VIDEOS --frames-to DIR --board SPEC
//                         -o MODEL`: decoding the four MP4 files and writing the paired frames,
//                         detecting the inverted ChArUco board, calibrating the rig, writing it
//   BM_VideoRigPhases     the same steps through the library the command runs, each timed:
//                         counters decode_cpu_s (WriteRigSetFromVideos: decoding the videos,
//                         encoding and writing the frames as PNG), open_cpu_s
//                         (RigCalibrationJob::Open: reading the rig set, which decodes every
//                         frame to check it), detect_cpu_s (Detect: every frame decoded again and
//                         detected), calibrate_cpu_s (Calibrate: the four cameras and the rig)
// The dataset is read from $RAYCAL_DATASETS/caliscope_4cam_charuco (default /work/shared/datasets);
// without it both cases are skipped, saying so. Run pinned to one core:
//   taskset -c 0 build/bin/bench_calibrate_rig
// Numbers: docs/benchmarks.md, "Real rig".
#include <benchmark/benchmark.h>
#include <time.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <string>
#include <string_view>
#include <vector>

#include "acquire/rig_calibration_job.h"
#include "acquire/rig_video.h"
#include "tools/command.h"

namespace raycal {
namespace {

constexpr char kBoard[] = "charuco:4x5:0.054:0.0405:DICT_4X4_1000";  // tools/eval_rig_caliscope.py

// The rig's videos and timestamps.csv.
std::string VideoFolder() {
  const char* datasets = std::getenv("RAYCAL_DATASETS");
  return std::string(datasets != nullptr ? datasets : "/work/shared/datasets") +
         "/caliscope_4cam_charuco/calibration/extrinsic";
}

// False (the case skipped, saying why) without the dataset.
bool HaveDataset(benchmark::State& state) {
  if (IsVideoRigFolder(VideoFolder())) return true;
  const std::string message = "skipped: the caliscope rig is not at " + VideoFolder() +
                              " (set RAYCAL_DATASETS to the folder holding caliscope_4cam_charuco)";
  state.SkipWithError(message.c_str());
  return false;
}

// An empty temporary folder for a case's outputs (370 MB of frames a run), removed with it.
class ScratchFolder {
 public:
  explicit ScratchFolder(const std::string& name)
      : dir_(std::filesystem::temp_directory_path() / ("raycal_bench_calibrate_rig_" + name)) {
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  ~ScratchFolder() {
    std::error_code ignored;
    std::filesystem::remove_all(dir_, ignored);
  }
  std::string path() const { return dir_.string(); }

 private:
  std::filesystem::path dir_;
};

// CPU seconds of the whole process so far.
double ProcessCpuSeconds() {
  timespec now{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &now);
  return static_cast<double>(now.tv_sec) + 1e-9 * static_cast<double>(now.tv_nsec);
}

void Log(const std::string& line) { std::cerr << "bench_calibrate_rig: " << line << "\n"; }

void BM_CalibrateVideoRig(benchmark::State& state) {
  if (!HaveDataset(state)) return;
  const auto calibrate = std::find_if(Commands().begin(), Commands().end(), [](const Command& c) {
    return std::string_view(c.name) == "calibrate";
  });
  const ScratchFolder scratch("command");  // removed after the timing
  int run = 0;
  for (auto _ : state) {
    state.PauseTiming();
    const std::string dir = scratch.path() + "/" + std::to_string(run++);
    std::filesystem::create_directories(dir);
    std::vector<std::string> args = {"calibrate", VideoFolder(), "--frames-to", dir + "/rig",
                                     "--board",   kBoard,        "-o",          dir + "/rig.json"};
    std::vector<char*> argv;
    for (std::string& arg : args) argv.push_back(arg.data());
    state.ResumeTiming();
    if (calibrate->run(static_cast<int>(argv.size()), argv.data()) != 0) {
      state.SkipWithError("raycal calibrate of the caliscope rig failed (its error above)");
      return;
    }
  }
}
BENCHMARK(BM_CalibrateVideoRig)->Unit(benchmark::kSecond)->Iterations(1)->MeasureProcessCPUTime();

void BM_VideoRigPhases(benchmark::State& state) {
  if (!HaveDataset(state)) return;
  double decode = 0, open = 0, detect = 0, calibrate = 0;
  int cameras = 0, images = 0, detected = 0;
  const ScratchFolder scratch("phases");  // removed after the timing
  int run = 0;
  for (auto _ : state) {
    state.PauseTiming();
    const std::string rig_dir = scratch.path() + "/rig" + std::to_string(run++);
    state.ResumeTiming();
    std::string error;
    const double start = ProcessCpuSeconds();
    if (!WriteRigSetFromVideos(VideoFolder(), rig_dir, Log, &error)) {
      state.SkipWithError(error.c_str());
      return;
    }
    const double decoded = ProcessCpuSeconds();
    RigCalibrationInput input;
    input.rig_dir = rig_dir;
    input.board_spec = kBoard;
    RigCalibrationJob job;
    if (!job.Open(input, &error)) {
      state.SkipWithError(error.c_str());
      return;
    }
    const double opened = ProcessCpuSeconds();
    if (!job.Detect(Log, &error)) {
      state.SkipWithError(error.c_str());
      return;
    }
    const double detected_at = ProcessCpuSeconds();
    RigModel model;
    if (!job.Calibrate(RigCalibratorOptions{}, &model, nullptr, &error)) {
      state.SkipWithError(error.c_str());
      return;
    }
    const double calibrated = ProcessCpuSeconds();
    decode = decoded - start;
    open = opened - decoded;
    detect = detected_at - opened;
    calibrate = calibrated - detected_at;
    cameras = static_cast<int>(model.cameras.size());
    images = detected = 0;
    for (size_t c = 0; c < job.camera_names().size(); ++c) {
      for (const ImageDetection& image : job.camera_job(c).detections()) {
        ++images;
        detected += image.detection.found() ? 1 : 0;
      }
    }
  }
  state.counters["decode_cpu_s"] = decode;
  state.counters["open_cpu_s"] = open;
  state.counters["detect_cpu_s"] = detect;
  state.counters["calibrate_cpu_s"] = calibrate;
  state.counters["cameras"] = cameras;
  state.counters["frames"] = images;
  state.counters["frames_with_board"] = detected;
}
BENCHMARK(BM_VideoRigPhases)->Unit(benchmark::kSecond)->Iterations(1)->MeasureProcessCPUTime();

}  // namespace
}  // namespace raycal
BENCHMARK_MAIN();
