#include "acquire/detect/board_image.h"

#include <cmath>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace raycal {
namespace {

constexpr double kBackground = 96.0 / 255.0;

// Reflectance in [0, 1] of the board at x_in_board (metres).
double BoardReflectance(const Board& board, const Eigen::Vector2d& x) {
  const double s = board.square_m;
  const Eigen::Vector2d last = board.PointInBoard(board.NumPoints() - 1);
  double x_max = last.x();
  for (int row = 0; row < std::min(2, board.PointRows()); ++row)
    x_max = std::max(x_max, board.PointInBoard(row * board.PointCols() + board.PointCols() - 1).x());
  const double margin = 2.0 * s;
  if (x.x() < -margin || x.y() < -margin || x.x() > x_max + margin || x.y() > last.y() + margin) return kBackground;
  switch (board.kind) {
    case BoardKind::kCheckerboard: {
      if (x.x() < -s || x.y() < -s || x.x() > x_max + s || x.y() > last.y() + s) return 1.0;
      const long i = static_cast<long>(std::floor(x.x() / s)), j = static_cast<long>(std::floor(x.y() / s));
      return ((i + j) & 1) ? 1.0 : 0.0;
    }
    case BoardKind::kCircles:
    case BoardKind::kAsymmetricCircles: {
      const bool asymmetric = board.kind == BoardKind::kAsymmetricCircles;
      const double radius = (asymmetric ? 0.35 : 0.3) * s;
      const long row = std::lround(x.y() / s);
      for (long r = row - 1; r <= row + 1; ++r) {
        if (r < 0 || r >= board.PointRows()) continue;
        const double offset = asymmetric ? static_cast<double>(r % 2) : 0.0;
        const double pitch = asymmetric ? 2.0 * s : s;
        const long col = std::lround((x.x() - offset * s) / pitch);
        if (col < 0 || col >= board.PointCols()) continue;
        const Eigen::Vector2d c = board.PointInBoard(static_cast<int>(r * board.PointCols() + col));
        if ((x - c).squaredNorm() <= radius * radius) return 0.0;
      }
      return 1.0;
    }
    case BoardKind::kCharuco:
      return kBackground;
  }
  return kBackground;
}

}  // namespace

cv::Mat RenderBoardImage(const AnalyticCamera& camera, const Board& board, const Eigen::Isometry3d& cam_from_board,
                         const BoardImageOptions& options) {
  cv::Mat image(camera.Height(), camera.Width(), CV_32F);
  const Eigen::Isometry3d board_from_cam = cam_from_board.inverse();
  const int n = std::max(1, options.supersampling);
  for (int v = 0; v < image.rows; ++v) {
    float* out = image.ptr<float>(v);
    for (int u = 0; u < image.cols; ++u) {
      double sum = 0.0;
      for (int sv = 0; sv < n; ++sv) {
        for (int su = 0; su < n; ++su) {
          const Eigen::Vector2d pixel(u - 0.5 + (su + 0.5) / n, v - 0.5 + (sv + 0.5) / n);
          Ray ray;
          double value = kBackground;
          if (camera.Unproject(pixel, &ray)) {
            const Eigen::Vector3d origin = board_from_cam * ray.origin;
            const Eigen::Vector3d direction = board_from_cam.linear() * ray.direction;
            const double t = -origin.z() / direction.z();
            if (std::isfinite(t) && t > 0) value = BoardReflectance(board, (origin + t * direction).head<2>());
          }
          sum += value;
        }
      }
      out[u] = static_cast<float>(options.black + (options.white - options.black) * sum / (n * n));
    }
  }
  if (options.blur_sigma_px > 0) cv::GaussianBlur(image, image, cv::Size(0, 0), options.blur_sigma_px);
  if (options.noise_sigma > 0) {
    cv::Mat noise(image.size(), CV_32F);
    cv::RNG rng(options.seed);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, options.noise_sigma);
    image += noise;
  }
  cv::Mat result;
  image.convertTo(result, CV_8U);
  return result;
}

}  // namespace raycal
