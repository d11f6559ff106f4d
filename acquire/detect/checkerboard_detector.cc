// Checkerboards: OpenCV's sector-based detector, then its classic quad detector with cornerSubPix,
// then the paper's grower on saddle points (grower.h) for boards the OpenCV detectors give up on.
//
// Partial boards. When none of them finds the full board, the grower's largest lattice is taken
// as a board cut by the image border (or a fisheye's image circle) only when its numbering is
// unique (PartialLatticeToDetection, grid_orientation.h): a checkerboard has no absolute
// reference, so a partial view is numbered only from the board edges and square colours it shows.
// A lattice side is a board edge when the grid ends there although the image continues: the next
// corners it predicts lie inside the image, at least a cell from the border, show no X-junction,
// and the squares beyond are the board's white margin (ExamineCheckerboardLattice, grower.h).
// Along an axis with the board's full count the numbering is fixed; along a shorter one, one seen
// edge fixes it; the colour of the squares (which corner square is black) tells apart what a
// mirror or a 180-degree turn confuses. Anything still ambiguous, such as a board cut on two
// opposite sides, is not detected: never a guessed numbering. Points keep their board ids, so a
// partial view mixes with full ones in a set (in corners.vnl its unseen points' rows read
// `- - -`, docs/corners-vnl.md). The live mode finds partial boards with the grower too.
//
// Larger boards. OpenCV's detectors, given a SPEC smaller than the board in view (7x5 for a 9x6
// board), find a 7x5 block of its corners in every image. A complete detection is refused when
// the lattice goes on beyond one of its sides: most next corners predicted beyond that side's
// cells, inside the image, are X-junctions too (LatticeEvidence::continues, grower.h), where a
// board of the SPEC's size shows the L- and T-junctions of its outer squares and its margin; when
// its spacing jumps along a row or column (SpacingJumps); when it skips rows or columns of a finer
// lattice (LatticeEvidence::corners_between); and when an inner corner shows no X-junction
// although its four neighbours do (DropCornersWithoutEvidence). docs/boards.md has the counts.
#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "acquire/detect/detectors.h"
#include "acquire/detect/grid_orientation.h"
#include "acquire/detect/grower.h"

namespace raycal {
namespace {

Detection FromOpenCv(const std::vector<cv::Point2f>& corners, double scale = 1.0) {
  Detection detection;
  for (size_t i = 0; i < corners.size(); ++i) {
    // Pixel centres at integers at both scales: full = scale * (small + 0.5) - 0.5.
    detection.points.push_back(
        {static_cast<int>(i),
         Eigen::Vector2d(scale * (corners[i].x + 0.5) - 0.5, scale * (corners[i].y + 0.5) - 0.5)});
  }
  return detection;
}

// Spacing between neighbouring detected corners, median, pixels.
double MedianSpacing(const Board& board, const Detection& detection) {
  std::vector<double> lengths;
  for (size_t i = 0; i + 1 < detection.points.size(); ++i)
    if (detection.points[i + 1].point_id == detection.points[i].point_id + 1 &&
        detection.points[i].point_id % board.PointCols() + 1 < board.PointCols())
      lengths.push_back((detection.points[i + 1].pixel - detection.points[i].pixel).norm());
  if (lengths.empty()) return 0.0;
  std::nth_element(lengths.begin(), lengths.begin() + lengths.size() / 2, lengths.end());
  return lengths[lengths.size() / 2];
}

// True when `bad(a, b, c)` holds for three consecutive points a, b, c of a row or column of the
// complete `detection` (pixels); false for an incomplete one.
template <typename Bad>
bool AnyLineTriple(const Board& board, const Detection& detection, Bad bad) {
  const int cols = board.PointCols(), rows = board.PointRows();
  if (static_cast<int>(detection.points.size()) != board.NumPoints()) return false;
  auto at = [&](int row, int col) { return detection.points[row * cols + col].pixel; };
  for (int row = 0; row < rows; ++row)
    for (int col = 0; col < cols; ++col)
      if ((col + 2 < cols && bad(at(row, col), at(row, col + 1), at(row, col + 2))) ||
          (row + 2 < rows && bad(at(row, col), at(row + 1, col), at(row + 2, col))))
        return true;
  return false;
}

// True when the complete `detection` is a block of a larger checkerboard (see the top of the file).
bool IsPartOfALargerBoard(const cv::Mat& gray, const Board& board, const Detection& detection) {
  Lattice lattice;
  for (const DetectedPoint& p : detection.points)
    lattice[{p.point_id % board.PointCols(), p.point_id / board.PointCols()}] = p.pixel;
  const LatticeEvidence evidence = ExamineCheckerboardLattice(gray, lattice);
  return evidence.corners_between ||
         std::any_of(std::begin(evidence.continues), std::end(evidence.continues),
                     [](bool continues) { return continues; });
}

// True when the spacing of the complete `detection` jumps along one of its rows or columns: two
// consecutive segments of a grid line differ by more than the grower's max_spacing_ratio, more
// than a board's image does even at a fisheye's rim. The sector detector, given a SPEC smaller
// than the board in view, may fit it to rows or columns of that board one, two or three apart.
bool SpacingJumps(const Board& board, const Detection& detection) {
  const double max_ratio = GrowerOptions().max_spacing_ratio;
  return AnyLineTriple(
      board, detection,
      [&](const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c) {
        const double first = (b - a).norm(), second = (c - b).norm();
        return !(second < max_ratio * first && first < max_ratio * second);
      });
}

class CheckerboardDetector : public Detector {
 public:
  CheckerboardDetector(const Board& board, const DetectorOptions& options)
      : board_(board), options_(options), size_(board.PointCols(), board.PointRows()) {}

  bool Detect(const cv::Mat& image, Detection* detection, std::string* error) override {
    cv::Mat gray;
    if (!ToGray8(image, &gray, error)) return false;
    bool partial = false;
    *detection = options_.live ? DetectLive(gray, &partial) : DetectFull(gray, &partial);
    DropCornersWithoutEvidence(gray, partial, detection);
    if (detection->found()) OrientDetection(board_, detection);
    return true;
  }

 private:
  // A complete detection refined, or none when it is part of a larger board.
  Detection Complete(const cv::Mat& gray, Detection detection) const {
    RefineCheckerboardCorners(gray, board_, &detection);
    if (SpacingJumps(board_, detection) || IsPartOfALargerBoard(gray, board_, detection)) return {};
    return detection;
  }

  // *partial: the detection is a partial board of the grower's (set only then). A larger board
  // found by one detector is not looked for again by the next.
  Detection DetectFull(const cv::Mat& gray, bool* partial) const {
    std::vector<cv::Point2f> corners;
    if (cv::findChessboardCornersSB(
            gray, size_, corners,
            cv::CALIB_CB_EXHAUSTIVE | cv::CALIB_CB_ACCURACY | cv::CALIB_CB_NORMALIZE_IMAGE)) {
      // The sector detector finds boards robustly but places corners less precisely than the
      // gradient-orthogonality refinement (measured by `raycal eval-detect`).
      return Complete(gray, FromOpenCv(corners));
    }
    corners.clear();
    // The classic detector's adaptive thresholds take seconds on an image without a board (6.3 s
    // of CPU on 640x480 noise): it runs only where its fast check sees a checkerboard-like
    // pattern (5 ms).
    if (cv::findChessboardCorners(
            gray, size_, corners,
            cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_FAST_CHECK))
      return Complete(gray, FromOpenCv(corners));
    return DetectByGrowing(gray, partial);
  }

  // The sector detector completes a board it sees nearly whole, placing the corners it cannot see
  // (beyond a fisheye's image circle, off the image) where the grid predicts them: a corner that
  // shows no X-junction in the image is dropped, and its id stays unseen. A corner too near the
  // image border for the check keeps OpenCV's word, but not on a `partial` board: there only the
  // saddle detector vouches for it. Where the image allows, a partial board's corners are also
  // checked three quarters of the way to their nearest neighbour, beyond the reach of their
  // refinement (a third of the way, blurred): a corner refined on pixels beyond a fisheye's image
  // circle fails there. Such corners, and those at the image border, were off by 0.4 to 1.5 px
  // on `raycal eval-detect`'s renders. A complete board with an inner corner that fails while its
  // four neighbours pass is dropped whole.
  void DropCornersWithoutEvidence(const cv::Mat& gray, bool partial, Detection* detection) const {
    const double board_radius = std::max(2.5, 0.25 * MedianSpacing(board_, *detection));
    auto checkable = [&](const Eigen::Vector2d& x, double radius) {
      const double reach = std::ceil(radius) + 3.0;  // IsCheckerboardCorner's window
      return x.x() >= reach && x.y() >= reach && x.x() < gray.cols - reach &&
             x.y() < gray.rows - reach;
    };
    std::vector<DetectedPoint> seen;
    std::vector<int> failed;  // complete boards: ids checked and showing no X-junction
    for (const DetectedPoint& p : detection->points) {
      const Eigen::Vector2d& x = p.pixel;
      const bool in_image =
          x.x() >= -0.5 && x.y() >= -0.5 && x.x() < gray.cols - 0.5 && x.y() < gray.rows - 0.5;
      if (!partial) {
        // A board corner with clutter close beyond the board's margin shows its X-junction only
        // nearer (stereo chess right02.jpg, point 53); beyond an image circle there is none at
        // any radius.
        const double near_radius = std::max(2.5, 0.5 * board_radius);
        if (!checkable(x, board_radius)) {
          if (in_image) seen.push_back(p);
        } else if (IsCheckerboardCorner(gray, x, board_radius) ||
                   IsCheckerboardCorner(gray, x, near_radius)) {
          seen.push_back(p);
        } else {
          failed.push_back(p.point_id);
        }
        continue;
      }
      const double wide_radius =
          std::max(board_radius, 0.75 * NearestNeighbourDistance(*detection, p));
      if (checkable(x, board_radius) && IsCheckerboardCorner(gray, x, board_radius) &&
          (!checkable(x, wide_radius) || IsCheckerboardCorner(gray, x, wide_radius)))
        seen.push_back(p);
    }
    detection->points = std::move(seen);
    // Beyond an image circle or the image, the corners that fail come in rows: one whose four
    // neighbours all show X-junctions is inside the board seen, where every corner shows one, so
    // the detection is not that board (stereo chess left02.jpg with a 7x5 SPEC: a block of the
    // 5 px squares of a 9x6 board on a monitor in view).
    const int cols = board_.PointCols(), rows = board_.PointRows();
    std::vector<char> kept(board_.NumPoints(), 0);
    for (const DetectedPoint& p : detection->points) kept[p.point_id] = 1;
    for (const int id : failed) {
      const int row = id / cols, col = id % cols;
      if (row > 0 && row + 1 < rows && col > 0 && col + 1 < cols && kept[id - 1] && kept[id + 1] &&
          kept[id - cols] && kept[id + cols]) {
        detection->points.clear();
        return;
      }
    }
  }

  // Pixels from `p` to the nearest of its row and column neighbours in `detection`; INFINITY when
  // it has none.
  double NearestNeighbourDistance(const Detection& detection, const DetectedPoint& p) const {
    const int cols = board_.PointCols(), row = p.point_id / cols, col = p.point_id % cols;
    double nearest = INFINITY;
    for (const DetectedPoint& q : detection.points) {
      const int dr = q.point_id / cols - row, dc = q.point_id % cols - col;
      if (std::abs(dr) + std::abs(dc) == 1) nearest = std::min(nearest, (q.pixel - p.pixel).norm());
    }
    return nearest;
  }

  // The grower on the saddle points of `gray` reduced `halvings` times (pyrDown), its lattice
  // scaled back and refined on `gray`: a complete board, or a partial one whose numbering is unique
  // (*partial set then).
  Detection DetectByGrowing(const cv::Mat& gray, bool* partial, int halvings = 0,
                            int max_saddles = 3000) const {
    cv::Mat small = gray;
    for (int k = 0; k < halvings; ++k) {
      cv::Mat half;
      cv::pyrDown(small, half);
      small = half;
    }
    const double scale = std::ldexp(1.0, halvings);
    const std::vector<Eigen::Vector2d> saddles = FindSaddlePoints(small, max_saddles);
    // Room for a stray row or column beyond the board, which LatticeToDetection drops.
    Lattice lattice =
        GrowLattice(saddles, std::max(size_.width, size_.height) + 2, board_.NumPoints());
    // Pixel centres at integers at both scales: full = scale * (small + 0.5) - 0.5.
    for (auto& [ij, pixel] : lattice) pixel = scale * (pixel.array() + 0.5) - 0.5;
    Detection detection;
    if (LatticeToDetection(board_, lattice, &detection))
      return Complete(gray, std::move(detection));
    if (!PartialLatticeToDetection(board_, lattice, ExamineCheckerboardLattice(gray, lattice),
                                   &detection))
      return {};
    *partial = true;
    RefineCheckerboardCorners(gray, board_, &detection);
    return detection;
  }

  // Live: a coarse-to-fine search of one frame (tracking from frame to frame is the live
  // detector's, acquire/live_detector.h). OpenCV's classic detector on a half- or quarter-
  // resolution image, and the grower on the saddle points of an image of at most about 700 pixels
  // across (wide cameras' curved boards, boards cut by an image circle), the corners refined at
  // full resolution. The one that found the board last goes first: on a fisheye or catadioptric
  // camera the classic detector fails on most frames.
  Detection DetectLive(const cv::Mat& gray, bool* partial) {
    cv::Mat small = gray;
    double scale = 1.0;
    int halvings = 0;
    while (small.cols > 700) {
      cv::Mat half;
      cv::pyrDown(small, half);
      small = half;
      scale *= 2.0;
      ++halvings;
    }
    // The strongest saddle points only: a board's corners are among the strongest, and each
    // candidate costs two cornerSubPix runs.
    const int max_saddles = std::max(300, 8 * board_.NumPoints());
    auto grow = [&] { return DetectByGrowing(gray, partial, halvings, max_saddles); };
    if (grower_first_) {
      Detection detection = grow();
      if (detection.found()) return detection;
    }
    // The classic detector with its global threshold first, then with the adaptive threshold at
    // half that resolution: with the adaptive threshold at full resolution a board cut by the
    // image border, on noisy 640x480 renders, took up to 6.3 s to fail; these two take at most
    // 0.18 s and find 9 of the 10 boards it found (20 views of `raycal render pinhole --noise 1.5
    // --blur 0.6`).
    std::vector<cv::Point2f> corners;
    Detection detection;
    if (cv::findChessboardCorners(small, size_, corners,
                                  cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_FAST_CHECK)) {
      detection = Complete(gray, FromOpenCv(corners, scale));
    } else {
      cv::Mat half;
      cv::pyrDown(small, half);
      if (cv::findChessboardCorners(half, size_, corners,
                                    cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE |
                                        cv::CALIB_CB_FAST_CHECK))
        detection = Complete(gray, FromOpenCv(corners, 2.0 * scale));
    }
    if (detection.found()) {
      grower_first_ = false;
      return detection;
    }
    if (grower_first_) return {};
    detection = grow();
    if (detection.found()) grower_first_ = true;
    return detection;
  }

  const Board board_;
  const DetectorOptions options_;
  const cv::Size size_;
  bool grower_first_ = false;  // live: the grower found the board last
};

}  // namespace

std::unique_ptr<Detector> MakeCheckerboardDetector(const Board& board,
                                                   const DetectorOptions& options) {
  return std::make_unique<CheckerboardDetector>(board, options);
}

}  // namespace raycal
