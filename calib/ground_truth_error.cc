#include "calib/ground_truth_error.h"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>

#include "calib/board_interpolation.h"

namespace raycal {

GroundTruthError CompareWithTruth(const GenericCamera& model, const AnalyticCamera& truth,
                                  const Board& board, const std::vector<ImageMatches>& images,
                                  double step_px) {
  std::vector<BoardInterpolator> interpolators;
  for (const ImageMatches& image : images) interpolators.emplace_back(board, image);
  GroundTruthError result;
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> pairs;  // (model, truth)
  for (double v = 0.0; v < model.height; v += step_px) {
    for (double u = 0.0; u < model.width; u += step_px) {
      const Eigen::Vector2d pixel(u, v);
      Eigen::Vector2d x;
      const bool in_union =
          std::any_of(interpolators.begin(), interpolators.end(),
                      [&](const BoardInterpolator& b) { return b.Interpolate(pixel, &x); });
      if (!in_union) continue;
      ++result.union_pixels;
      Ray ray, true_ray;
      if (!model.Unproject(pixel, &ray)) continue;
      ++result.calibrated_pixels;
      if (truth.Unproject(pixel, &true_ray)) pairs.emplace_back(ray.direction, true_ray.direction);
    }
  }
  if (result.union_pixels > 0) {
    result.union_calibrated_fraction =
        static_cast<double>(result.calibrated_pixels) / result.union_pixels;
  }
  const AlignedAngles angles = AlignedAngularError(pairs);
  result.rms_angle_rad = angles.rms_rad;
  result.max_angle_rad = angles.max_rad;
  return result;
}

AlignedAngles AlignedAngularError(
    const std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>& model_truth_directions) {
  AlignedAngles angles;
  if (model_truth_directions.empty()) return angles;
  Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
  for (const auto& [m, t] : model_truth_directions) h += m * t.transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1.0 : 1.0;
  const Eigen::Matrix3d truth_from_model = svd.matrixV() * d * svd.matrixU().transpose();
  double sum = 0.0;
  for (const auto& [m, t] : model_truth_directions) {
    const Eigen::Vector3d a = truth_from_model * m;
    const double angle = std::atan2(a.cross(t).norm(), a.dot(t));
    sum += angle * angle;
    angles.max_rad = std::max(angles.max_rad, angle);
  }
  angles.rms_rad = std::sqrt(sum / model_truth_directions.size());
  return angles;
}

}  // namespace raycal
