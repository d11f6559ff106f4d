#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "acquire/board_kinds.h"
#include "acquire/detect/detectors.h"
#include "acquire/live_detector.h"

namespace raycal {

bool ToGray8(const cv::Mat& image, cv::Mat* gray, std::string* error) {
  if (image.empty()) {
    *error = "the image is empty";
    return false;
  }
  switch (image.type()) {
    case CV_8UC1:
      *gray = image;
      return true;
    case CV_8UC3:
      cv::cvtColor(image, *gray, cv::COLOR_BGR2GRAY);
      return true;
    case CV_16UC1: {
      double max_value;
      cv::minMaxLoc(image, nullptr, &max_value);
      image.convertTo(*gray, CV_8U, max_value > 0 ? 255.0 / max_value : 1.0);
      return true;
    }
    default:
      *error = "unsupported image type " + std::to_string(image.type()) +
               " (expected 8-bit grey, 16-bit grey or 8-bit BGR)";
      return false;
  }
}

namespace {

// Grid bend (LocalGridMap::NonProjective), pixels, above which a corner is refined again on the
// board plane, and the smallest cornerSubPix half-window (grid spacing about 10.5 px) where that
// helps: on smaller squares the resampling costs more than the curvature (`raycal eval-detect`,
// hypercata, 6 px spacing: 0.061 px RMS on the image, 0.076 on the board plane; 15 px: 0.041,
// 0.029).
constexpr double kCurvedGridPx = 0.1;
constexpr int kMinRectifiedHalf = 4;

// One cornerSubPix run on a lightly blurred patch of `gray` around `pixel`, window half-width
// `half`; false when the window does not fit in the image. cornerSubPix samples its window by
// bilinear interpolation, which misplaces the sharp edges of a well-focused board by a sub-pixel
// phase-dependent amount (0.06 px RMS on clean renders); a light blur, which keeps an X-junction
// point-symmetric, removes most of it.
bool SubPixOnBlurredPatch(const cv::Mat& gray, double sigma, int half, Eigen::Vector2d* pixel) {
  const int reach = half + static_cast<int>(std::ceil(3.0 * sigma)) + 4;
  const cv::Rect roi =
      cv::Rect(0, 0, gray.cols, gray.rows) &
      cv::Rect(static_cast<int>(std::lround(pixel->x())) - reach,
               static_cast<int>(std::lround(pixel->y())) - reach, 2 * reach + 1, 2 * reach + 1);
  // cornerSubPix needs its whole window inside the patch.
  if (roi.width < 2 * half + 5 || roi.height < 2 * half + 5) return false;
  cv::Mat patch;
  gray(roi).convertTo(patch, CV_32F);
  cv::GaussianBlur(patch, patch, cv::Size(0, 0), sigma);
  std::vector<cv::Point2f> corner{cv::Point2f(pixel->x() - roi.x, pixel->y() - roi.y)};
  cv::cornerSubPix(patch, corner, cv::Size(half, half), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 40, 0.001));
  *pixel = Eigen::Vector2d(corner[0].x + roi.x, corner[0].y + roi.y);
  return true;
}

// The board-to-image map around one corner: the biquadratic (Lagrange) interpolation of the 3x3
// corners centred on it, with board coordinates (s, t) in grid cells along the board's columns and
// rows, (0, 0) at the centre corner.
class LocalGridMap {
 public:
  explicit LocalGridMap(const Eigen::Vector2d (&x_in_image)[3][3]) {
    for (int b = 0; b < 3; ++b)
      for (int a = 0; a < 3; ++a) x_[b][a] = x_in_image[b][a];
  }
  void SetCentre(const Eigen::Vector2d& pixel) { x_[1][1] = pixel; }
  Eigen::Vector2d operator()(double s, double t) const {
    const double ls[3] = {0.5 * s * (s - 1), 1 - s * s, 0.5 * s * (s + 1)};
    const double lt[3] = {0.5 * t * (t - 1), 1 - t * t, 0.5 * t * (t + 1)};
    Eigen::Vector2d x = Eigen::Vector2d::Zero();
    for (int b = 0; b < 3; ++b)
      for (int a = 0; a < 3; ++a) x += ls[a] * lt[b] * x_[b][a];
    return x;
  }
  // Largest distance, pixels, of the 9 corners from the homography fitted to them: how far the
  // board's image bends away from a projective map within one cell.
  double NonProjective() const {
    std::vector<cv::Point2f> board, image;
    for (int b = 0; b < 3; ++b)
      for (int a = 0; a < 3; ++a) {
        board.emplace_back(a - 1, b - 1);
        image.emplace_back(x_[b][a].x(), x_[b][a].y());
      }
    const cv::Mat h = cv::findHomography(board, image, 0);
    if (h.empty()) return INFINITY;
    std::vector<cv::Point2f> mapped;
    cv::perspectiveTransform(board, mapped, h);
    double worst = 0;
    for (size_t i = 0; i < board.size(); ++i)
      worst = std::max(worst, static_cast<double>(cv::norm(mapped[i] - image[i])));
    return worst;
  }

 private:
  Eigen::Vector2d x_[3][3];
};

// The saddle point refined on a patch resampled through `map` onto the board plane, where the
// board's edges are straight and orthogonal again; cornerSubPix's gradient-orthogonality condition
// is biased towards the concave side of edges that curve within its window. The patch keeps about
// one sample per image pixel along each board axis. Returns the corner's image through the map;
// false when the patch leaves the image.
bool SubPixThroughLocalMap(const cv::Mat& gray, const LocalGridMap& map, double sigma, int half,
                           Eigen::Vector2d* pixel) {
  const double spacing_s = 0.5 * (map(1, 0) - map(-1, 0)).norm(),
               spacing_t = 0.5 * (map(0, 1) - map(0, -1)).norm();
  const int n = 2 * (half + 4) + 1, c = half + 4;
  cv::Mat map_u(n, n, CV_32F), map_v(n, n, CV_32F);
  for (int row = 0; row < n; ++row)
    for (int col = 0; col < n; ++col) {
      const Eigen::Vector2d x = map((col - c) / spacing_s, (row - c) / spacing_t);
      map_u.at<float>(row, col) = static_cast<float>(x.x());
      map_v.at<float>(row, col) = static_cast<float>(x.y());
    }
  double u_lo, u_hi, v_lo, v_hi;
  cv::minMaxLoc(map_u, &u_lo, &u_hi);
  cv::minMaxLoc(map_v, &v_lo, &v_hi);
  const int margin = static_cast<int>(std::ceil(3.0 * sigma)) + 2;
  const cv::Rect roi(static_cast<int>(std::floor(u_lo)) - margin,
                     static_cast<int>(std::floor(v_lo)) - margin,
                     static_cast<int>(std::ceil(u_hi - u_lo)) + 2 * margin + 1,
                     static_cast<int>(std::ceil(v_hi - v_lo)) + 2 * margin + 1);
  if ((roi & cv::Rect(0, 0, gray.cols, gray.rows)) != roi) return false;
  cv::Mat source, patch;
  gray(roi).convertTo(source, CV_32F);
  cv::GaussianBlur(source, source, cv::Size(0, 0), sigma);
  map_u -= static_cast<float>(roi.x);
  map_v -= static_cast<float>(roi.y);
  cv::remap(source, patch, map_u, map_v, cv::INTER_LINEAR);
  std::vector<cv::Point2f> corner{cv::Point2f(c, c)};
  cv::cornerSubPix(patch, corner, cv::Size(half, half), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 40, 0.001));
  *pixel = map((corner[0].x - c) / spacing_s, (corner[0].y - c) / spacing_t);
  return true;
}

}  // namespace

void RefineCheckerboardCorners(const cv::Mat& gray, const Board& board, Detection* detection) {
  const int cols = board.PointCols(), rows = board.PointRows();
  std::vector<int> index_of(board.NumPoints(), -1);
  for (size_t i = 0; i < detection->points.size(); ++i)
    index_of[detection->points[i].point_id] = static_cast<int>(i);
  auto neighbour = [&](int row, int col) -> const DetectedPoint* {
    if (row < 0 || row >= rows || col < 0 || col >= cols || index_of[row * cols + col] < 0)
      return nullptr;
    return &detection->points[index_of[row * cols + col]];
  };
  std::vector<Eigen::Vector2d> refined;
  std::vector<int> halves;
  std::vector<double> sigmas;
  for (const DetectedPoint& p : detection->points) {
    double nearest = INFINITY;
    const int row = p.point_id / cols, col = p.point_id % cols;
    const int neighbours[4][2] = {{row, col - 1}, {row, col + 1}, {row - 1, col}, {row + 1, col}};
    for (const auto& n : neighbours)
      if (const DetectedPoint* q = neighbour(n[0], n[1]))
        nearest = std::min(nearest, (q->pixel - p.pixel).norm());
    if (!std::isfinite(nearest)) nearest = 15.0;
    // The window reaches a third of the way to the nearest neighbour (at most 10 px): a window of
    // 0.4 (at most 12 px) measured the same on renders but raised the held-out reprojection error
    // of every model on the real stereo set by 28% (`raycal evaluate real`, docs/evaluation.md).
    // Cells of 6 px and more get at least 3 px: on the hypercata renders' smallest cells (6 to
    // 8 px, near the mirror's centre) that took the clean RMS of their views from 0.067 and 0.078
    // to 0.054 and 0.070 px. Smaller cells keep 2 (with 3 from 5.5 px, a corner of a 5.8 px cell
    // at a board's edge lost its X-junction evidence).
    const double sigma = std::min(1.5, 0.1 * nearest);
    int half = std::max(std::clamp(static_cast<int>(std::lround(nearest / 3.0)), 2, 10),
                        nearest >= 6.0 ? 3 : 2);
    // A corner that runs away (an edge that is not its own inside the window: the image circle of
    // a fisheye or mirror, clutter) is refined again in half the window; one at the image border,
    // or that runs away again, keeps its detected position.
    Eigen::Vector2d moved;
    auto refine = [&] {
      moved = p.pixel;
      return SubPixOnBlurredPatch(gray, sigma, half, &moved) &&
             (moved - p.pixel).norm() < 0.5 * half;
    };
    bool ok = refine();
    if (!ok && half > 2) {
      half = std::max(2, half / 2);
      ok = refine();
    }
    refined.push_back(ok ? moved : p.pixel);
    halves.push_back(half);
    sigmas.push_back(sigma);
  }
  // Where the 3x3 corners around a corner bend away from a homography (catadioptric and fisheye
  // views), the board's edges curve within the window: refine again through the local map of the
  // refined neighbours.
  std::vector<Eigen::Vector2d> curved = refined;
  for (size_t i = 0; i < detection->points.size(); ++i) {
    if (halves[i] < kMinRectifiedHalf) continue;
    const int row = detection->points[i].point_id / cols,
              col = detection->points[i].point_id % cols;
    Eigen::Vector2d x_in_image[3][3];
    bool complete = true;
    for (int b = 0; b < 3 && complete; ++b)
      for (int a = 0; a < 3 && complete; ++a) {
        const DetectedPoint* q = neighbour(row + b - 1, col + a - 1);
        complete = q != nullptr;
        if (complete) x_in_image[b][a] = refined[index_of[q->point_id]];
      }
    if (!complete) continue;
    LocalGridMap map(x_in_image);
    if (!(map.NonProjective() > kCurvedGridPx)) continue;
    Eigen::Vector2d pixel = refined[i];
    bool ok = true;
    // The map passes through the corner being refined: a few rounds let it follow.
    for (int round = 0; round < 3 && ok; ++round) {
      map.SetCentre(pixel);
      ok = SubPixThroughLocalMap(gray, map, sigmas[i], halves[i], &pixel);
    }
    if (ok && (pixel - refined[i]).norm() < 0.25 * halves[i]) curved[i] = pixel;
  }
  for (size_t i = 0; i < curved.size(); ++i) detection->points[i].pixel = curved[i];
}

void DropPointsOffImage(int width, int height, Detection* detection) {
  std::erase_if(detection->points, [&](const DetectedPoint& point) {
    return !PixelOnImage(point.pixel, width, height);
  });
}

namespace {

// Every detector's points lie on the image (PixelOnImage), as the captured set, corners.vnl and
// the corrections require: a corner refined a fraction of a pixel past the border is dropped
// here, once for every board kind and mode, instead of failing the frame downstream.
class OnImageDetector : public Detector {
 public:
  explicit OnImageDetector(std::unique_ptr<Detector> detector) : detector_(std::move(detector)) {}
  bool Detect(const cv::Mat& image, Detection* detection, std::string* error) override {
    if (!detector_->Detect(image, detection, error)) return false;
    DropPointsOffImage(image.cols, image.rows, detection);
    return true;
  }

 private:
  std::unique_ptr<Detector> detector_;
};

}  // namespace

std::unique_ptr<Detector> MakeKindDetector(const Board& board, const DetectorOptions& options,
                                           std::string* error) {
  std::unique_ptr<Detector> detector = KindSupport(board.kind).make_detector(board, options, error);
  if (!detector) return nullptr;
  return std::make_unique<OnImageDetector>(std::move(detector));
}

std::unique_ptr<Detector> MakeDetector(const Board& board, const DetectorOptions& options,
                                       std::string* error) {
  if (board.cols < board.Spec().min_size || board.rows < board.Spec().min_size) {
    *error = "the board " + board.ToSpec() + " is smaller than ParseBoardSpec accepts";
    return nullptr;
  }
  if (options.live) return LiveDetector::Create(board, options.background, error);
  return MakeKindDetector(board, options, error);
}

}  // namespace raycal
