#include "calib/testing/synthetic_scene.h"

#include <cmath>
#include <random>

namespace raycal {
namespace {

// scene->noisy: the views' matches, each pixel coordinate + N(0, noise_px^2).
void AddNoise(double noise_px, uint64_t noise_seed, SyntheticScene* scene) {
  std::mt19937 rng(noise_seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  for (const SyntheticView& view : scene->views) {
    scene->noisy.push_back(view.matches);
    if (noise_px == 0.0) continue;
    for (Match& m : scene->noisy.back().matches)
      m.pixel += noise_px * Eigen::Vector2d(noise(rng), noise(rng));
  }
}

}  // namespace

bool MakeSyntheticScene(const std::string& camera_name, const std::string& board_spec,
                        const SyntheticRigOptions& rig, double noise_px, uint64_t noise_seed,
                        SyntheticScene* scene, std::string* error, int width_px, int height_px) {
  *scene = SyntheticScene();
  scene->camera = MakeAnalyticCamera(camera_name, width_px, height_px, error);
  if (scene->camera == nullptr || !ParseBoardSpec(board_spec, &scene->board, error) ||
      !MakeSyntheticViews(*scene->camera, scene->board, rig, &scene->views, error)) {
    return false;
  }
  AddNoise(noise_px, noise_seed, scene);
  return true;
}

bool MakeNearlyParallelScene(const std::string& camera_name, const std::string& board_spec,
                             int num_images, double tilt_rad, double noise_px, uint64_t seed,
                             SyntheticScene* scene, std::string* error) {
  *scene = SyntheticScene();
  scene->camera = MakeAnalyticCamera(camera_name, 0, 0, error);
  if (scene->camera == nullptr || !ParseBoardSpec(board_spec, &scene->board, error)) return false;
  const std::vector<Eigen::Vector2d> points = scene->board.PointsInBoard();
  Eigen::Vector2d lo = points[0], hi = points[0];
  for (const Eigen::Vector2d& p : points) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  const Eigen::Vector3d centre_in_board(0.5 * (lo.x() + hi.x()), 0.5 * (lo.y() + hi.y()), 0.0);
  const double diagonal = (hi - lo).norm();

  // Unit-free pose draws first, so that every distance tried sees the same plan.
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  constexpr double kDegree = 3.14159265358979323846 / 180.0;
  std::vector<Eigen::Matrix3d> rotations;
  std::vector<Eigen::Vector3d> shifts;  // fractions of the distance
  for (int i = 0; i < num_images; ++i) {
    const double axis_angle = 180.0 * kDegree * uniform(rng);
    const Eigen::Vector3d tilt_axis(std::cos(axis_angle), std::sin(axis_angle), 0.0);
    const double tilt = 0.25 * tilt_rad * (1.0 + uniform(rng));
    rotations.push_back((Eigen::AngleAxisd(tilt, tilt_axis) *
                         Eigen::AngleAxisd(25.0 * kDegree, Eigen::Vector3d::UnitX()) *
                         Eigen::AngleAxisd(20.0 * kDegree * uniform(rng), Eigen::Vector3d::UnitZ()))
                            .toRotationMatrix());
    shifts.emplace_back(0.1 * uniform(rng), 0.1 * uniform(rng), 1.0 + 0.1 * uniform(rng));
  }
  for (double distance = diagonal; distance < 100.0 * diagonal; distance *= 1.1) {
    scene->views.clear();
    for (int i = 0; i < num_images; ++i) {
      SyntheticView view;
      view.cam_from_board.linear() = rotations[i];
      view.cam_from_board.translation() = distance * shifts[i] - rotations[i] * centre_in_board;
      view.matches.name = "view" + std::to_string(i);
      for (int id = 0; id < scene->board.NumPoints(); ++id) {
        Match m;
        m.point_id = id;
        m.x_in_board = points[id];
        if (!scene->camera->Project(BoardPointInCam(view.cam_from_board, m.x_in_board), &m.pixel))
          break;
        view.matches.matches.push_back(m);
      }
      if (static_cast<int>(view.matches.matches.size()) < scene->board.NumPoints()) break;
      scene->views.push_back(view);
    }
    if (static_cast<int>(scene->views.size()) == num_images) {
      AddNoise(noise_px, seed, scene);
      return true;
    }
  }
  *error = "the camera sees no distance at which every view shows the whole board";
  return false;
}

void NumberAsMirrorReversed(SyntheticScene* scene) {
  const int cols = scene->board.PointCols();
  const int rows = scene->board.PointRows();
  for (ImageMatches& image : scene->noisy) {
    for (Match& m : image.matches) {
      m.point_id = (rows - 1 - m.point_id / cols) * cols + m.point_id % cols;
      m.x_in_board = scene->board.PointInBoard(m.point_id);
    }
  }
}

double RotationErrorRad(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle();
}

}  // namespace raycal
