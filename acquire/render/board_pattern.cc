#include "acquire/render/board_pattern.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <opencv2/aruco/charuco.hpp>
#include <vector>

#include "acquire/aruco_dictionary.h"

namespace raycal {
namespace {

class CheckerboardPattern : public BoardPattern {
 public:
  explicit CheckerboardPattern(const Board& board) : board_(board) {}
  float Shade(double x, double y) const override {
    const double s = board_.square_m;
    const int col = static_cast<int>(std::floor(x / s));
    const int row = static_cast<int>(std::floor(y / s));
    // Squares -1 .. PointCols() - 1 (and rows alike), a margin of one square beyond them.
    if (col < -2 || row < -2 || col > board_.PointCols() || row > board_.PointRows()) return -1.0f;
    if (col < -1 || row < -1 || col >= board_.PointCols() || row >= board_.PointRows()) return 1.0f;
    return (col + row) % 2 == 0 ? 0.0f : 1.0f;
  }

 private:
  const Board board_;
};

// Symmetric or asymmetric grids alike: the disk of the nearest point is found through the grid's
// own layout, among the points of the nearest rows.
class CirclePattern : public BoardPattern {
 public:
  CirclePattern(const Board& board, double radius_in_squares)
      : board_(board), radius_(radius_in_squares * board.square_m) {
    lo_ = hi_ = board.PointInBoard(0);
    for (const Eigen::Vector2d& p : board.PointsInBoard()) {
      lo_ = lo_.cwiseMin(p);
      hi_ = hi_.cwiseMax(p);
    }
    lo_ -= Eigen::Vector2d::Constant(board.square_m + radius_);
    hi_ += Eigen::Vector2d::Constant(board.square_m + radius_);
    // A point's column from its x: points of one row are `step` squares apart.
    step_ = board.PointCols() > 1
                ? (board.PointInBoard(1).x() - board.PointInBoard(0).x()) / board.square_m
                : 1.0;
  }
  float Shade(double x, double y) const override {
    if (x < lo_.x() || y < lo_.y() || x > hi_.x() || y > hi_.y()) return -1.0f;
    const double s = board_.square_m;
    const int cols = board_.PointCols(), rows = board_.PointRows();
    const int nearest_row = static_cast<int>(std::lround(y / s));
    for (int row = std::max(0, nearest_row - 1); row <= std::min(rows - 1, nearest_row + 1);
         ++row) {
      const double row_x0 = board_.PointInBoard(row * cols).x();
      const int col =
          std::clamp(static_cast<int>(std::lround((x - row_x0) / (step_ * s))), 0, cols - 1);
      const Eigen::Vector2d centre = board_.PointInBoard(row * cols + col);
      if (std::hypot(x - centre.x(), y - centre.y()) <= radius_) return 0.0f;
    }
    return 1.0f;
  }

 private:
  const Board board_;
  const double radius_;
  double step_ = 1.0;
  Eigen::Vector2d lo_, hi_;  // the board's extent, margin included
};

class CharucoPattern : public BoardPattern {
 public:
  bool Init(const Board& board, std::string* error) {
    board_ = board;
    const double s = board.square_m;
    int id = 0;
    if (!ArucoDictionaryId(board.dictionary, &id, error)) return false;
    const cv::Ptr<cv::aruco::Dictionary> dictionary = cv::aruco::getPredefinedDictionary(id);
    const cv::Ptr<cv::aruco::CharucoBoard> charuco =
        cv::aruco::CharucoBoard::create(board.cols, board.rows, static_cast<float>(s),
                                        static_cast<float>(board.marker_m), dictionary);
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
      if (col >= 0 && col < board.cols && row >= 0 && row < board.rows)
        marker_of_square_[row * board.cols + col] = static_cast<int>(markers_.size());
      markers_.push_back(marker);
    }
    return true;
  }

  float Shade(double x, double y) const override {
    const double s = board_.square_m;
    const int col = static_cast<int>(std::floor(x / s));
    const int row = static_cast<int>(std::floor(y / s));
    if (col < -1 || row < -1 || col > board_.cols || row > board_.rows) return -1.0f;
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
    if (bit_col < 0 || bit_row < 0 || bit_col >= marker.bits.cols || bit_row >= marker.bits.rows)
      return 0.0f;
    return marker.bits.at<uint8_t>(bit_row, bit_col) ? 1.0f : 0.0f;
  }

 private:
  struct Marker {
    Eigen::Vector2d corner0, along_bits_col, along_bits_row;  // board frame, metres
    cv::Mat bits;                                             // markerSize^2, 1 = white
  };

  Board board_;
  std::vector<Marker> markers_;
  std::vector<int> marker_of_square_;  // marker index per square (row-major), or -1
};

}  // namespace

std::unique_ptr<BoardPattern> MakeCheckerboardPattern(const Board& board) {
  return std::make_unique<CheckerboardPattern>(board);
}

std::unique_ptr<BoardPattern> MakeCirclePattern(const Board& board, double radius_in_squares) {
  return std::make_unique<CirclePattern>(board, radius_in_squares);
}

std::unique_ptr<BoardPattern> MakeCharucoPattern(const Board& board, std::string* error) {
  auto pattern = std::make_unique<CharucoPattern>();
  if (!pattern->Init(board, error)) return nullptr;
  return pattern;
}

}  // namespace raycal
