// Speed and accuracy of the initial calibration (calib/central_init.h) and of the pose from rays
// (calib/ray_pose.h) on the synthetic rig. Accuracy is reported as counters:
//   centre_mm   distance of the estimated optical centre from the truth, millimetres
//   rot_deg     largest rotation error of a used grid's pose, degrees
//   trans_mm    largest translation error of a used grid's pose, millimetres
#include <random>

#include <benchmark/benchmark.h>

#include "calib/central_init.h"
#include "calib/ray_pose.h"
#include "calib/synthetic/analytic_camera.h"
#include "calib/synthetic/synthetic_rig.h"

namespace raycal {
namespace {

const char* const kCameras[] = {"pinhole", "fisheye", "hypercata"};

struct InitScene {
  std::unique_ptr<AnalyticCamera> camera;
  Board board;
  std::vector<SyntheticView> views;
  std::vector<ImageMatches> grids;  // with noise
};

InitScene MakeInitScene(const std::string& camera_name, double sigma_px, int num_images, uint64_t seed) {
  InitScene scene;
  std::string error;
  scene.camera = MakeAnalyticCamera(camera_name, 0, 0, &error);
  ParseBoardSpec("checkerboard:9x6:0.03", &scene.board, &error);
  SyntheticRigOptions options;
  options.num_images = num_images;
  options.seed = seed;
  if (!scene.camera || !MakeSyntheticViews(*scene.camera, scene.board, options, &scene.views, &error)) {
    scene.views.clear();
    return scene;
  }
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  for (const SyntheticView& view : scene.views) {
    scene.grids.push_back(view.matches);
    for (Match& m : scene.grids.back().matches) m.pixel += sigma_px * Eigen::Vector2d(noise(rng), noise(rng));
  }
  return scene;
}

// Args: camera index, noise in tenths of a pixel. Five grids of 54 points.
void BM_InitializeCentral(benchmark::State& state) {
  const std::string camera_name = kCameras[state.range(0)];
  const double sigma_px = 0.1 * static_cast<double>(state.range(1));
  state.SetLabel(camera_name + " sigma " + std::to_string(sigma_px).substr(0, 3) + " px");
  // Accuracy over several seeds (plans); timing on all of them in turn.
  std::vector<InitScene> scenes;
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    scenes.push_back(MakeInitScene(camera_name, sigma_px, 5, seed));
    if (scenes.back().views.empty()) {
      state.SkipWithError("the synthetic rig made no plan");
      return;
    }
  }
  double centre_mm = 0.0, rot_deg = 0.0, trans_mm = 0.0;
  int failures = 0;
  for (const InitScene& scene : scenes) {
    CentralInit init;
    std::string error;
    if (!InitializeCentral(scene.board, scene.grids, CentralInitOptions(), &init, &error)) {
      ++failures;
      continue;
    }
    const Eigen::Isometry3d ref_from_cam = scene.views[init.reference].cam_from_board.inverse();
    centre_mm += 1e3 * (init.centre_in_ref - ref_from_cam.translation()).norm();
    double worst_rot = 0.0, worst_trans = 0.0;
    for (size_t y = 0; y < scene.grids.size(); ++y) {
      if (!init.ref_from_board[y]) continue;
      const Eigen::Isometry3d truth = ref_from_cam * scene.views[y].cam_from_board;
      worst_rot = std::max(worst_rot, Eigen::AngleAxisd(truth.linear().transpose() *
                                                        init.ref_from_board[y]->linear()).angle());
      worst_trans = std::max(worst_trans, (truth.translation() - init.ref_from_board[y]->translation()).norm());
    }
    rot_deg += worst_rot * 180.0 / M_PI;
    trans_mm += 1e3 * worst_trans;
  }
  const int solved = static_cast<int>(scenes.size()) - failures;
  size_t next = 0;
  for (auto _ : state) {
    const InitScene& scene = scenes[next++ % scenes.size()];
    CentralInit init;
    std::string error;
    benchmark::DoNotOptimize(InitializeCentral(scene.board, scene.grids, CentralInitOptions(), &init, &error));
  }
  state.counters["centre_mm"] = solved > 0 ? centre_mm / solved : NAN;
  state.counters["rot_deg"] = solved > 0 ? rot_deg / solved : NAN;
  state.counters["trans_mm"] = solved > 0 ? trans_mm / solved : NAN;
  state.counters["failures"] = failures;
}
BENCHMARK(BM_InitializeCentral)
    ->ArgsProduct({{0, 1, 2}, {0, 1, 3, 5}})
    ->Unit(benchmark::kMillisecond);

// 100 rays of a 10x10 board seen by the fisheye; Arg: percent of outliers.
void BM_EstimatePoseFromRays(benchmark::State& state) {
  std::string error;
  const auto camera = MakeAnalyticCamera("fisheye", 0, 0, &error);
  Board board;
  ParseBoardSpec("checkerboard:10x10:0.02", &board, &error);
  SyntheticRigOptions options;
  options.num_images = 1;
  options.min_visible_fraction = 1.0;
  std::vector<SyntheticView> views;
  if (!camera || !MakeSyntheticViews(*camera, board, options, &views, &error)) {
    state.SkipWithError("the synthetic rig made no plan");
    return;
  }
  std::vector<Ray> rays;
  std::vector<Eigen::Vector3d> x_in_board;
  std::mt19937 rng(3);
  std::normal_distribution<double> normal;
  for (size_t i = 0; i < views[0].matches.matches.size(); ++i) {
    const Match& m = views[0].matches.matches[i];
    Ray ray;
    if (!camera->Unproject(m.pixel, &ray)) continue;
    if (static_cast<int>(i % 100) < state.range(0)) {
      ray.direction = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
    }
    rays.push_back(ray);
    x_in_board.emplace_back(m.x_in_board.x(), m.x_in_board.y(), 0.0);
  }
  Eigen::Isometry3d pose;
  std::vector<int> inliers;
  for (auto _ : state) {
    benchmark::DoNotOptimize(EstimatePoseFromRays(rays, x_in_board, RayPoseOptions(), &pose, &inliers, &error));
  }
  state.counters["rays"] = static_cast<double>(rays.size());
  state.counters["inliers"] = static_cast<double>(inliers.size());
  state.counters["rot_deg"] =
      Eigen::AngleAxisd(pose.linear().transpose() * views[0].cam_from_board.linear()).angle() * 180.0 / M_PI;
}
BENCHMARK(BM_EstimatePoseFromRays)->Arg(0)->Arg(30)->Unit(benchmark::kMillisecond);

void BM_SolveThreeRayPose(benchmark::State& state) {
  const Eigen::Isometry3d ref_from_board =
      Eigen::Translation3d(0.05, 0.02, 0.8) * Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 0.5).normalized());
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
