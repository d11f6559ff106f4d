#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "acquire/detect/detectors.h"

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

void RefineCheckerboardCorners(const cv::Mat& gray, const Board& board, Detection* detection) {
  const int cols = board.PointCols();
  std::vector<const DetectedPoint*> by_id(board.NumPoints(), nullptr);
  for (const DetectedPoint& p : detection->points) by_id[p.point_id] = &p;
  std::vector<Eigen::Vector2d> refined;
  for (const DetectedPoint& p : detection->points) {
    double nearest = INFINITY;
    const int row = p.point_id / cols, col = p.point_id % cols;
    const int neighbours[4][2] = {{row, col - 1}, {row, col + 1}, {row - 1, col}, {row + 1, col}};
    for (const auto& n : neighbours) {
      if (n[0] < 0 || n[0] >= board.PointRows() || n[1] < 0 || n[1] >= cols) continue;
      if (const DetectedPoint* q = by_id[n[0] * cols + n[1]]) nearest = std::min(nearest, (q->pixel - p.pixel).norm());
    }
    const int half = std::isfinite(nearest) ? std::clamp(static_cast<int>(nearest / 3.0), 2, 10) : 5;
    std::vector<cv::Point2f> corner{cv::Point2f(p.pixel.x(), p.pixel.y())};
    cv::cornerSubPix(gray, corner, cv::Size(half, half), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 40, 0.001));
    const Eigen::Vector2d moved(corner[0].x, corner[0].y);
    // A corner that runs away (low contrast, clutter) keeps its detected position.
    refined.push_back((moved - p.pixel).norm() < 0.5 * half ? moved : p.pixel);
  }
  for (size_t i = 0; i < refined.size(); ++i) detection->points[i].pixel = refined[i];
}

std::unique_ptr<Detector> MakeDetector(const Board& board, const DetectorOptions& options,
                                       std::string* error) {
  if (board.PointCols() < 2 || board.PointRows() < 2) {
    *error = "the board " + board.ToSpec() + " has fewer than 2x2 points";
    return nullptr;
  }
  switch (board.kind) {
    case BoardKind::kCheckerboard:
      return MakeCheckerboardDetector(board, options);
    case BoardKind::kCircles:
    case BoardKind::kAsymmetricCircles:
      return MakeCircleGridDetector(board, options);
    case BoardKind::kCharuco:
      return MakeCharucoDetector(board, options, error);
  }
  *error = "unknown board kind";
  return nullptr;
}

}  // namespace raycal
