#include "acquire/render/renderer.h"

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "acquire/board_kinds.h"

namespace raycal {
namespace {

constexpr float kBlack = 25.0f, kWhite = 230.0f, kBackground = 128.0f;

}  // namespace

bool RenderOptions::IsValid(std::string* error) const {
  if (supersample < 1 || supersample > 8) {
    *error = "supersampling must be 1 to 8 rays per pixel side, not " + std::to_string(supersample);
  } else if (!(blur_sigma_px >= 0.0 && blur_sigma_px <= 20.0)) {
    *error = "the blur sigma must be 0 to 20 pixels";
  } else if (!(noise_sigma >= 0.0 && noise_sigma <= 100.0)) {
    *error = "the noise sigma must be 0 to 100 grey levels";
  } else if (!(vignetting >= 0.0 && vignetting <= 1.0)) {
    *error = "the vignetting must be between 0 and 1";
  } else {
    return true;
  }
  return false;
}

struct BoardRenderer::Impl {
  int width = 0, height = 0, k = 1;
  RenderOptions options;
  std::unique_ptr<BoardPattern> pattern;
  bool central = true;
  // Per supersample, pixel-major (k * k per pixel): ray direction and (non-central) origin, and
  // whether the camera has a ray there. Floats: 24 bytes a sample at most.
  std::vector<Eigen::Vector3f> directions, origins;
  std::vector<uint8_t> has_ray;
  cv::Mat no_ray_pixel;     // CV_8UC1, 1 where no supersample of the pixel has a ray
  cv::Mat vignetting_gain;  // CV_32FC1, empty when vignetting == 0
};

BoardRenderer::BoardRenderer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
BoardRenderer::~BoardRenderer() = default;

std::unique_ptr<BoardRenderer> BoardRenderer::Create(const AnalyticCamera& camera,
                                                     const Board& board,
                                                     const RenderOptions& options,
                                                     std::string* error) {
  if (!options.IsValid(error)) return nullptr;
  auto impl = std::make_unique<Impl>();
  impl->pattern = KindSupport(board.kind).make_pattern(board, error);
  if (!impl->pattern) return nullptr;
  impl->width = camera.Width();
  impl->height = camera.Height();
  impl->k = options.supersample;
  impl->options = options;
  impl->central = camera.IsCentral();
  const int k = impl->k;
  const size_t samples = static_cast<size_t>(impl->width) * impl->height * k * k;
  impl->directions.resize(samples, Eigen::Vector3f::Zero());
  if (!impl->central) impl->origins.resize(samples, Eigen::Vector3f::Zero());
  impl->has_ray.resize(samples, 0);
  impl->no_ray_pixel = cv::Mat(impl->height, impl->width, CV_8UC1, cv::Scalar(1));
  size_t index = 0;
  for (int v = 0; v < impl->height; ++v) {
    for (int u = 0; u < impl->width; ++u) {
      for (int j = 0; j < k; ++j) {
        for (int i = 0; i < k; ++i, ++index) {
          const Eigen::Vector2d pixel(u + (i + 0.5) / k - 0.5, v + (j + 0.5) / k - 0.5);
          Ray ray;
          if (!camera.Unproject(pixel, &ray)) continue;
          impl->has_ray[index] = 1;
          impl->no_ray_pixel.at<uint8_t>(v, u) = 0;
          impl->directions[index] = ray.direction.cast<float>();
          if (!impl->central) impl->origins[index] = ray.origin.cast<float>();
        }
      }
    }
  }
  if (options.vignetting > 0.0) {
    impl->vignetting_gain = cv::Mat(impl->height, impl->width, CV_32FC1);
    const double cx = (impl->width - 1) / 2.0, cy = (impl->height - 1) / 2.0;
    const double corner2 = cx * cx + cy * cy;
    for (int v = 0; v < impl->height; ++v)
      for (int u = 0; u < impl->width; ++u)
        impl->vignetting_gain.at<float>(v, u) = static_cast<float>(
            1.0 - options.vignetting * ((u - cx) * (u - cx) + (v - cy) * (v - cy)) / corner2);
  }
  return std::unique_ptr<BoardRenderer>(new BoardRenderer(std::move(impl)));
}

cv::Mat BoardRenderer::Render(const Eigen::Isometry3d& cam_from_board, int image_index) const {
  const Impl& m = *impl_;
  const int kk = m.k * m.k;
  // Everything in the board frame: ray o + t d meets z = 0 at t = -o_z / d_z.
  const Eigen::Matrix3f board_from_cam_rotation = cam_from_board.linear().transpose().cast<float>();
  const Eigen::Vector3d board_from_cam_translation =
      -(cam_from_board.linear().transpose() * cam_from_board.translation());
  const Eigen::Vector3f camera_origin_in_board = board_from_cam_translation.cast<float>();
  cv::Mat shade(m.height, m.width, CV_32FC1);
  size_t index = 0;
  for (int v = 0; v < m.height; ++v) {
    float* row = shade.ptr<float>(v);
    for (int u = 0; u < m.width; ++u) {
      float sum = 0.0f;
      for (int s = 0; s < kk; ++s, ++index) {
        if (!m.has_ray[index]) continue;
        const Eigen::Vector3f d = board_from_cam_rotation * m.directions[index];
        const Eigen::Vector3f o = m.central
                                      ? camera_origin_in_board
                                      : Eigen::Vector3f(board_from_cam_rotation * m.origins[index] +
                                                        camera_origin_in_board);
        // The board is seen from the front only: its z axis points away from the camera.
        float value = kBackground;
        if (d.z() > 0.0f && o.z() < 0.0f) {
          const double t = -static_cast<double>(o.z()) / d.z();
          const float shade_value = m.pattern->Shade(o.x() + t * d.x(), o.y() + t * d.y());
          if (shade_value >= 0.0f) value = kBlack + (kWhite - kBlack) * shade_value;
        }
        sum += value;
      }
      row[u] = sum / kk;
    }
  }
  if (m.options.blur_sigma_px > 0.0) {
    cv::GaussianBlur(shade, shade, cv::Size(), m.options.blur_sigma_px, m.options.blur_sigma_px,
                     cv::BORDER_REPLICATE);
  }
  if (!m.vignetting_gain.empty()) shade = shade.mul(m.vignetting_gain);
  if (m.options.noise_sigma > 0.0) {
    cv::Mat noise(shade.size(), CV_32FC1);
    cv::RNG rng(m.options.seed * 1000003ULL + static_cast<uint64_t>(image_index) + 1);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, m.options.noise_sigma);
    shade += noise;
  }
  cv::Mat image;
  shade.convertTo(image, CV_8UC1);  // rounds and saturates
  image.setTo(0, m.no_ray_pixel);
  return image;
}

}  // namespace raycal
