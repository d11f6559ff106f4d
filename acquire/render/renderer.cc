#include "acquire/render/renderer.h"

#include <algorithm>
#include <cmath>

#include <opencv2/aruco/charuco.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "acquire/aruco_dictionary.h"

namespace raycal {
namespace {

constexpr float kBlack = 25.0f, kWhite = 230.0f, kBackground = 128.0f;

// The board's shade (0 black .. 1 white) at a point of its plane, or a negative value off the
// board. See renderer.h for the patterns.
class BoardPattern {
 public:
  bool Init(const Board& board, std::string* error) {
    board_ = board;
    const double s = board.square_m;
    if (board.kind == BoardKind::kCharuco) {
      int id = 0;
      if (!ArucoDictionaryId(board.dictionary, &id, error)) return false;
      const cv::Ptr<cv::aruco::Dictionary> dictionary = cv::aruco::getPredefinedDictionary(id);
      const cv::Ptr<cv::aruco::CharucoBoard> charuco = cv::aruco::CharucoBoard::create(
          board.cols, board.rows, static_cast<float>(s), static_cast<float>(board.marker_m),
          dictionary);
      if (static_cast<int>(charuco->ids.size()) > dictionary->bytesList.rows) {
        *error = "the dictionary " + board.dictionary + " has too few markers for the board " +
                 board.ToSpec();
        return false;
      }
      marker_of_square_.assign(board.cols * board.rows, -1);
      for (size_t m = 0; m < charuco->ids.size(); ++m) {
        Marker marker;
        const std::vector<cv::Point3f>& c = charuco->objPoints[m];
        marker.corner0 = {c[0].x, c[0].y};
        marker.along_bits_col = Eigen::Vector2d(c[1].x, c[1].y) - marker.corner0;
        marker.along_bits_row = Eigen::Vector2d(c[3].x, c[3].y) - marker.corner0;
        marker.bits = cv::aruco::Dictionary::getBitsFromByteList(
            dictionary->bytesList.rowRange(charuco->ids[m], charuco->ids[m] + 1),
            dictionary->markerSize);
        const Eigen::Vector2d centre = 0.25 * Eigen::Vector2d(c[0].x + c[1].x + c[2].x + c[3].x,
                                                              c[0].y + c[1].y + c[2].y + c[3].y);
        const int col = static_cast<int>(std::floor(centre.x() / s));
        const int row = static_cast<int>(std::floor(centre.y() / s));
        if (col >= 0 && col < board.cols && row >= 0 && row < board.rows) {
          marker_of_square_[row * board.cols + col] = static_cast<int>(markers_.size());
        }
        markers_.push_back(marker);
      }
      lo_ = Eigen::Vector2d(-s, -s);
      hi_ = Eigen::Vector2d((board.cols + 1) * s, (board.rows + 1) * s);
      return true;
    }
    Eigen::Vector2d points_lo = board.PointInBoard(0), points_hi = points_lo;
    for (const Eigen::Vector2d& p : board.PointsInBoard()) {
      points_lo = points_lo.cwiseMin(p);
      points_hi = points_hi.cwiseMax(p);
    }
    if (board.kind == BoardKind::kCheckerboard) {
      lo_ = points_lo - Eigen::Vector2d::Constant(2 * s);
      hi_ = points_hi + Eigen::Vector2d::Constant(2 * s);
    } else {
      radius_ = (board.kind == BoardKind::kCircles ? 0.3 : 0.35) * s;
      lo_ = points_lo - Eigen::Vector2d::Constant(s + radius_);
      hi_ = points_hi + Eigen::Vector2d::Constant(s + radius_);
    }
    return true;
  }

  float Shade(double x, double y) const {
    if (x < lo_.x() || y < lo_.y() || x > hi_.x() || y > hi_.y()) return -1.0f;
    const double s = board_.square_m;
    switch (board_.kind) {
      case BoardKind::kCheckerboard: {
        const int col = static_cast<int>(std::floor(x / s));
        const int row = static_cast<int>(std::floor(y / s));
        if (col < -1 || row < -1 || col >= board_.cols || row >= board_.rows) return 1.0f;
        return (col + row) % 2 == 0 ? 0.0f : 1.0f;
      }
      case BoardKind::kCircles: {
        const int col = std::clamp(static_cast<int>(std::lround(x / s)), 0, board_.cols - 1);
        const int row = std::clamp(static_cast<int>(std::lround(y / s)), 0, board_.rows - 1);
        return std::hypot(x - col * s, y - row * s) <= radius_ ? 0.0f : 1.0f;
      }
      case BoardKind::kAsymmetricCircles: {
        const int nearest_row = static_cast<int>(std::lround(y / s));
        for (int row = std::max(0, nearest_row - 1);
             row <= std::min(board_.rows - 1, nearest_row + 1); ++row) {
          const int col = std::clamp(static_cast<int>(std::lround((x / s - row % 2) / 2.0)), 0,
                                     board_.cols - 1);
          if (std::hypot(x - (2 * col + row % 2) * s, y - row * s) <= radius_) return 0.0f;
        }
        return 1.0f;
      }
      case BoardKind::kCharuco:
        return CharucoShade(x, y);
    }
    return -1.0f;
  }

 private:
  struct Marker {
    Eigen::Vector2d corner0, along_bits_col, along_bits_row;  // board frame, metres
    cv::Mat bits;                                            // markerSize^2, 1 = white
  };

  float CharucoShade(double x, double y) const {
    const double s = board_.square_m;
    const int col = static_cast<int>(std::floor(x / s));
    const int row = static_cast<int>(std::floor(y / s));
    if (col < 0 || row < 0 || col >= board_.cols || row >= board_.rows) return 1.0f;
    const int m = marker_of_square_[row * board_.cols + col];
    if (m < 0) return 0.0f;
    const Marker& marker = markers_[m];
    const Eigen::Vector2d offset = Eigen::Vector2d(x, y) - marker.corner0;
    const double a = offset.dot(marker.along_bits_col) / marker.along_bits_col.squaredNorm();
    const double b = offset.dot(marker.along_bits_row) / marker.along_bits_row.squaredNorm();
    if (a < 0.0 || a >= 1.0 || b < 0.0 || b >= 1.0) return 1.0f;
    const int cells = marker.bits.cols + 2;  // a border of one black bit
    const int bit_col = static_cast<int>(a * cells) - 1;
    const int bit_row = static_cast<int>(b * cells) - 1;
    if (bit_col < 0 || bit_row < 0 || bit_col >= marker.bits.cols || bit_row >= marker.bits.rows) {
      return 0.0f;
    }
    return marker.bits.at<uint8_t>(bit_row, bit_col) ? 1.0f : 0.0f;
  }

  Board board_;
  Eigen::Vector2d lo_, hi_;  // the board's extent, margin included
  double radius_ = 0.0;      // circles
  std::vector<Marker> markers_;
  std::vector<int> marker_of_square_;  // charuco: marker index per square (row-major), or -1
};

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
  BoardPattern pattern;
  bool central = true;
  // Per supersample, pixel-major (k * k per pixel): ray direction and (non-central) origin, and
  // whether the camera has a ray there. Floats: 24 bytes a sample at most.
  std::vector<Eigen::Vector3f> directions, origins;
  std::vector<uint8_t> has_ray;
  cv::Mat no_ray_pixel;  // CV_8UC1, 1 where no supersample of the pixel has a ray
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
  if (!impl->pattern.Init(board, error)) return nullptr;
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
  const Eigen::Matrix3f board_from_cam_rotation =
      cam_from_board.linear().transpose().cast<float>();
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
        const Eigen::Vector3f o =
            m.central ? camera_origin_in_board
                      : Eigen::Vector3f(board_from_cam_rotation * m.origins[index] +
                                        camera_origin_in_board);
        // The board is seen from the front only: its z axis points away from the camera.
        float value = kBackground;
        if (d.z() > 0.0f && o.z() < 0.0f) {
          const double t = -static_cast<double>(o.z()) / d.z();
          const float shade_value = m.pattern.Shade(o.x() + t * d.x(), o.y() + t * d.y());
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
