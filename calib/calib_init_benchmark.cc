// Speed and accuracy of the initial calibration (calib/central_init.h) and of the pose from rays
// (calib/ray_pose.h) on the synthetic rig. Accuracy is reported as counters:
//   centre_mm   distance of the estimated optical centre from the truth, millimetres
//   rot_deg     largest rotation error of a used grid's pose, degrees
//   trans_mm    largest translation error of a used grid's pose, millimetres
//   sigma_ratio largest centre_uncertainty_m / centre_distance_m of the solved sets (the quantity
//               CentralInitOptions::max_centre_uncertainty bounds)
//   failures    sets whose initialisation failed
// BM_NearlyParallel is the probe behind CentralInitOptions::min_tilt_rad and
// max_centre_uncertainty: sets whose board planes lie within a given angle of one another
// (calib/testing/synthetic_scene.h).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <random>

#include "calib/central_init.h"
#include "calib/ray_pose.h"
#include "calib/testing/synthetic_scene.h"

namespace raycal {
namespace {

const char* const kCameras[] = {"pinhole", "fisheye", "hypercata"};

// `count` scenes of five grids of the synthetic rig (seeds 1, 2, ...) with noise sigma_px; false
// after SkipWithError when one cannot be made.
bool MakeRigScenes(const std::string& camera_name, double sigma_px, int count,
                   std::vector<SyntheticScene>* scenes, benchmark::State& state) {
  scenes->resize(count);
  for (int i = 0; i < count; ++i) {
    SyntheticRigOptions rig;
    rig.num_images = 5;
    rig.seed = i + 1;
    std::string error;
    if (!MakeSyntheticScene(camera_name, kTestBoardSpec, rig, sigma_px, rig.seed, &(*scenes)[i],
                            &error)) {
      state.SkipWithError(error.c_str());
      return false;
    }
  }
  return true;
}

// The benchmark's timing: InitializeCentral on each of `scenes` in turn.
void TimeInitializeCentral(const std::vector<SyntheticScene>& scenes, benchmark::State& state) {
  size_t next = 0;
  for (auto _ : state) {
    const SyntheticScene& scene = scenes[next++ % scenes.size()];
    CentralInit init;
    std::string error;
    benchmark::DoNotOptimize(
        InitializeCentral(scene.board, scene.noisy, CentralInitOptions(), &init, &error));
  }
}

// Distance of the solved centre from the truth over the truth's distance from the reference board.
double RelativeCentreError(const SyntheticScene& scene, const CentralInit& init) {
  const Eigen::Vector3d truth = scene.views[init.reference].cam_from_board.inverse().translation();
  return (init.centre_in_ref - truth).norm() / truth.norm();
}

// Args: camera index, noise in tenths of a pixel. Five grids of 54 points.
void BM_InitializeCentral(benchmark::State& state) {
  const std::string camera_name = kCameras[state.range(0)];
  const double sigma_px = 0.1 * static_cast<double>(state.range(1));
  state.SetLabel(camera_name + " sigma " + std::to_string(sigma_px).substr(0, 3) + " px");
  // Accuracy over several seeds (plans); timing on all of them in turn.
  std::vector<SyntheticScene> scenes;
  if (!MakeRigScenes(camera_name, sigma_px, 5, &scenes, state)) return;
  double centre_mm = 0.0, rot_deg = 0.0, trans_mm = 0.0, sigma_ratio = 0.0;
  int failures = 0;
  for (const SyntheticScene& scene : scenes) {
    CentralInit init;
    std::string error;
    if (!InitializeCentral(scene.board, scene.noisy, CentralInitOptions(), &init, &error)) {
      ++failures;
      continue;
    }
    sigma_ratio = std::max(sigma_ratio, init.centre_uncertainty_m / init.centre_distance_m);
    const Eigen::Isometry3d ref_from_cam = scene.views[init.reference].cam_from_board.inverse();
    centre_mm += 1e3 * (init.centre_in_ref - ref_from_cam.translation()).norm();
    double worst_rot = 0.0, worst_trans = 0.0;
    for (size_t y = 0; y < scene.noisy.size(); ++y) {
      if (!init.ref_from_board[y]) continue;
      const Eigen::Isometry3d truth = ref_from_cam * scene.views[y].cam_from_board;
      worst_rot = std::max(worst_rot, RotationErrorRad(truth, *init.ref_from_board[y]));
      worst_trans = std::max(worst_trans,
                             (truth.translation() - init.ref_from_board[y]->translation()).norm());
    }
    rot_deg += worst_rot * 180.0 / M_PI;
    trans_mm += 1e3 * worst_trans;
  }
  const int solved = static_cast<int>(scenes.size()) - failures;
  TimeInitializeCentral(scenes, state);
  state.counters["centre_mm"] = solved > 0 ? centre_mm / solved : NAN;
  state.counters["rot_deg"] = solved > 0 ? rot_deg / solved : NAN;
  state.counters["trans_mm"] = solved > 0 ? trans_mm / solved : NAN;
  state.counters["sigma_ratio"] = sigma_ratio;
  state.counters["failures"] = failures;
}
BENCHMARK(BM_InitializeCentral)
    ->ArgsProduct({{0, 1, 2}, {0, 1, 3, 5}})
    ->Unit(benchmark::kMillisecond);

// Args: largest angle between the board planes, degrees; number of images. The board, noise
// (0.2 px) and camera (pinhole) of opencv_charuco_tutorial, 20 seeds. Counters: failures, the
// median and largest centre_uncertainty_m / centre_distance_m, and the largest relative centre
// error of the sets that pass (err_rel). Timing: all 20 sets in turn.
void BM_NearlyParallel(benchmark::State& state) {
  const double tilt_rad = static_cast<double>(state.range(0)) * 3.14159265358979323846 / 180.0;
  const int num_images = static_cast<int>(state.range(1));
  std::vector<SyntheticScene> scenes(20);
  for (uint64_t seed = 1; seed <= scenes.size(); ++seed) {
    std::string error;
    if (!MakeNearlyParallelScene("pinhole", "charuco:5x7:0.04:0.02:DICT_6X6_250", num_images,
                                 tilt_rad, 0.2, seed, &scenes[seed - 1], &error)) {
      state.SkipWithError(error.c_str());
      return;
    }
  }
  std::vector<double> ratios;
  double err_rel = 0.0;
  int failures = 0;
  for (const SyntheticScene& scene : scenes) {
    CentralInit init;
    std::string error;
    const bool solved =
        InitializeCentral(scene.board, scene.noisy, CentralInitOptions(), &init, &error);
    if (init.centre_distance_m > 0.0)
      ratios.push_back(init.centre_uncertainty_m / init.centre_distance_m);
    if (!solved) {
      ++failures;
      continue;
    }
    err_rel = std::max(err_rel, RelativeCentreError(scene, init));
  }
  TimeInitializeCentral(scenes, state);
  std::sort(ratios.begin(), ratios.end());
  state.counters["failures"] = failures;
  state.counters["sigma_ratio_median"] = ratios.empty() ? NAN : ratios[ratios.size() / 2];
  state.counters["sigma_ratio_max"] = ratios.empty() ? NAN : ratios.back();
  state.counters["err_rel"] = err_rel;
}
BENCHMARK(BM_NearlyParallel)->ArgsProduct({{4, 10, 20, 40}, {3, 4}})->Unit(benchmark::kMillisecond);

// Args: camera index, noise in tenths of a pixel. 40 seeds of five grids of the synthetic rig.
// Counters: sets whose linear centre is not real (the solve without the polish fails so),
// recovered (of those, solved by the restarts of the polish), failures (of all sets), err_rel
// (largest centre error of a recovered set over its distance). Timing: all sets in turn.
void BM_Restarts(benchmark::State& state) {
  const std::string camera_name = kCameras[state.range(0)];
  const double sigma_px = 0.1 * static_cast<double>(state.range(1));
  state.SetLabel(camera_name);
  std::vector<SyntheticScene> scenes;
  if (!MakeRigScenes(camera_name, sigma_px, 40, &scenes, state)) return;
  CentralInitOptions linear_only;
  linear_only.polish = false;
  int not_real = 0, recovered = 0, failures = 0;
  double err_rel = 0.0;
  for (const SyntheticScene& scene : scenes) {
    CentralInit init;
    std::string error;
    const bool linear_not_real =
        !InitializeCentral(scene.board, scene.noisy, linear_only, &init, &error) &&
        error.find("no real") != std::string::npos;
    not_real += linear_not_real;
    if (!InitializeCentral(scene.board, scene.noisy, CentralInitOptions(), &init, &error)) {
      ++failures;
      continue;
    }
    if (!linear_not_real) continue;
    ++recovered;
    err_rel = std::max(err_rel, RelativeCentreError(scene, init));
  }
  TimeInitializeCentral(scenes, state);
  state.counters["not_real"] = not_real;
  state.counters["recovered"] = recovered;
  state.counters["failures"] = failures;
  state.counters["err_rel"] = err_rel;
}
BENCHMARK(BM_Restarts)->ArgsProduct({{0, 1, 2}, {5, 10}})->Unit(benchmark::kMillisecond);

// 100 rays of a 10x10 board seen by the fisheye; Arg: percent of outliers.
void BM_EstimatePoseFromRays(benchmark::State& state) {
  std::string error;
  SyntheticRigOptions options;
  options.num_images = 1;
  options.min_visible_fraction = 1.0;
  SyntheticScene scene;
  if (!MakeSyntheticScene("fisheye", "checkerboard:10x10:0.02", options, 0.0, 0, &scene, &error)) {
    state.SkipWithError(error.c_str());
    return;
  }
  const std::vector<SyntheticView>& views = scene.views;
  std::vector<Ray> rays;
  std::vector<Eigen::Vector3d> x_in_board;
  std::mt19937 rng(3);
  std::normal_distribution<double> normal;
  for (size_t i = 0; i < views[0].matches.matches.size(); ++i) {
    const Match& m = views[0].matches.matches[i];
    Ray ray;
    if (!scene.camera->Unproject(m.pixel, &ray)) continue;
    if (static_cast<int>(i % 100) < state.range(0)) {
      ray.direction = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
    }
    rays.push_back(ray);
    x_in_board.emplace_back(m.x_in_board.x(), m.x_in_board.y(), 0.0);
  }
  Eigen::Isometry3d pose;
  std::vector<int> inliers;
  for (auto _ : state) {
    benchmark::DoNotOptimize(
        EstimatePoseFromRays(rays, x_in_board, RayPoseOptions(), &pose, &inliers, &error));
  }
  state.counters["rays"] = static_cast<double>(rays.size());
  state.counters["inliers"] = static_cast<double>(inliers.size());
  state.counters["rot_deg"] = RotationErrorRad(pose, views[0].cam_from_board) * 180.0 / M_PI;
}
BENCHMARK(BM_EstimatePoseFromRays)->Arg(0)->Arg(30)->Unit(benchmark::kMillisecond);

void BM_SolveThreeRayPose(benchmark::State& state) {
  const Eigen::Isometry3d ref_from_board =
      Eigen::Translation3d(0.05, 0.02, 0.8) *
      Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 0.5).normalized());
  const std::array<Eigen::Vector3d, 3> x = {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.2, 0, 0),
                                            Eigen::Vector3d(0.05, 0.15, 0)};
  std::array<Ray, 3> rays;
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3d origin(0.03 * i, 0.0, 0.0);  // non-central
    rays[i] = {origin, (ref_from_board * x[i] - origin).normalized()};
  }
  std::vector<Eigen::Isometry3d> solutions;
  for (auto _ : state) benchmark::DoNotOptimize(SolveThreeRayPose(rays, x, &solutions));
  state.counters["solutions"] = static_cast<double>(solutions.size());
}
BENCHMARK(BM_SolveThreeRayPose);

}  // namespace
}  // namespace raycal

BENCHMARK_MAIN();
