// Circle grids (symmetric and asymmetric): OpenCV's findCirclesGrid for the layout, or for
// symmetric grids it gives up on (tilted boards, strong distortion) the paper's grower (grower.h)
// on the blob centres, then each centre refined on the board plane. The centre of a circle's image
// is not the image of its centre under perspective and distortion (the ellipse-centre bias, up to
// a pixel on tilted boards), so each circle is resampled through the local homography of its
// neighbours into board coordinates, where it is a circle again, its coverage-weighted centroid
// taken there and mapped back. Two passes: the second uses the homographies of the refined centres.
#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "acquire/detect/detectors.h"
#include "acquire/detect/grid_orientation.h"
#include "acquire/detect/grower.h"

namespace raycal {
namespace {

constexpr int kPatch = 48;  // samples across the rectified patch

class CircleGridDetector : public Detector {
 public:
  CircleGridDetector(const Board& board, const DetectorOptions& options) : board_(board), options_(options) {
    // Nearest board distance between two centres: the patch radius stays within half of it.
    double nearest = INFINITY;
    for (int id = 1; id < board.NumPoints(); ++id)
      nearest = std::min(nearest, (board.PointInBoard(id) - board.PointInBoard(0)).norm());
    patch_radius_m_ = 0.5 * nearest;
  }

  bool Detect(const cv::Mat& image, Detection* detection, std::string* error) override {
    cv::Mat gray;
    if (!ToGray8(image, &gray, error)) return false;
    const cv::Size size(board_.PointCols(), board_.PointRows());
    const int flags = board_.kind == BoardKind::kAsymmetricCircles ? cv::CALIB_CB_ASYMMETRIC_GRID
                                                                   : cv::CALIB_CB_SYMMETRIC_GRID;
    // Blobs are found on thresholds from dark up to near white by default. On a small, distant
    // board the anti-aliased gaps between neighbouring circles fall below the brighter thresholds,
    // four circles merge into one convex blob there and the grid is lost; a second search stops at
    // mid-grey (measured on catadioptric renders, `raycal eval-detect --boards circles:7x5:0.05`).
    bool found = false;
    for (const float max_threshold : {cv::SimpleBlobDetector::Params().maxThreshold, 120.0f}) {
      detection->points.clear();
      const cv::Ptr<cv::SimpleBlobDetector> blobs = MakeBlobDetector(gray, size, max_threshold);
      std::vector<cv::Point2f> centres;
      if (cv::findCirclesGrid(gray, size, centres, flags, blobs)) {
        for (size_t i = 0; i < centres.size(); ++i)
          detection->points.push_back({static_cast<int>(i), Eigen::Vector2d(centres[i].x, centres[i].y)});
        found = true;
      } else {
        found = GrowFromBlobs(gray, blobs, detection);
      }
      if (found) break;
    }
    if (!found) {
      detection->points.clear();
      return true;
    }
    if (!options_.live)
      for (int pass = 0; pass < 2; ++pass) RefineCentres(gray, detection);
    OrientDetection(board_, detection);
    return true;
  }

 private:
  static cv::Ptr<cv::SimpleBlobDetector> MakeBlobDetector(const cv::Mat& gray, const cv::Size& size,
                                                          float max_threshold) {
    cv::SimpleBlobDetector::Params params;
    // Small circles far away or near a fisheye's rim, large ones close up; blobs stretched by
    // perspective and distortion. A circle covers less than a third of its grid cell, and the
    // cells less than the image: larger dark blobs (the surroundings) would confuse the grid search.
    params.minArea = 8;
    params.maxArea = static_cast<float>(0.35 * gray.total() / ((size.width - 1) * (size.height - 1)));
    params.minConvexity = 0.7f;
    params.minInertiaRatio = 0.05f;
    params.minCircularity = 0.4f;
    // Blobs found at successive thresholds are one circle when their centres are this close. The
    // default (10 px) merges neighbouring circles of distant boards, whose centres can be 6 px apart.
    params.minDistBetweenBlobs = 3.0f;
    params.maxThreshold = max_threshold;
    return cv::SimpleBlobDetector::create(params);
  }

  // findCirclesGrid orders the blobs through one global model of the grid's image and gives up
  // where the board bends (fisheye, catadioptric) or recedes steeply; the grower follows the grid
  // cell by cell. Symmetric grids only: the grower's lattice is square, an asymmetric grid's
  // nearest neighbours form a lattice turned by 45 degrees whose board window is not a rectangle.
  bool GrowFromBlobs(const cv::Mat& gray, const cv::Ptr<cv::SimpleBlobDetector>& blobs,
                     Detection* detection) const {
    if (board_.kind != BoardKind::kCircles) return false;
    std::vector<cv::KeyPoint> keypoints;
    blobs->detect(gray, keypoints);
    std::vector<Eigen::Vector2d> features;
    for (const cv::KeyPoint& k : keypoints) features.emplace_back(k.pt.x, k.pt.y);
    // Room for a stray row or column of blobs beyond the board, which LatticeToDetection drops.
    const Lattice lattice =
        GrowLattice(features, std::max(board_.PointCols(), board_.PointRows()) + 2, board_.NumPoints());
    return LatticeToDetection(board_, lattice, detection);
  }

  // Coverage-weighted centroid of each circle on the board plane, mapped back to the image.
  void RefineCentres(const cv::Mat& gray, Detection* detection) const {
    const int n = static_cast<int>(detection->points.size());
    std::vector<cv::Point2f> boards(n), pixels(n);
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector2d b = board_.PointInBoard(detection->points[i].point_id);
      boards[i] = cv::Point2f(b.x(), b.y());
      pixels[i] = cv::Point2f(detection->points[i].pixel.x(), detection->points[i].pixel.y());
    }
    std::vector<Eigen::Vector2d> refined(n);
    for (int i = 0; i < n; ++i) {
      refined[i] = detection->points[i].pixel;
      // The local homography from the circles within about two grid spacings (the 3x3 block and
      // the next circle along each row and column). Under a fisheye's or a mirror's distortion a
      // wider block bends away from one homography and biases the centre: clean RMS by `raycal
      // eval-detect --supersample 4`, fisheye 0.063 px with 2.5 spacings, 0.051 with 2.05, 0.061
      // with the 3x3 block alone; catadioptric 0.051, 0.042, 0.049.
      std::vector<cv::Point2f> near_boards, near_pixels;
      for (int j = 0; j < n; ++j)
        if (cv::norm(boards[j] - boards[i]) < 4.1 * patch_radius_m_) {
          near_boards.push_back(boards[j]);
          near_pixels.push_back(pixels[j]);
        }
      if (near_boards.size() < 4) continue;
      const cv::Mat image_from_board = cv::findHomography(near_boards, near_pixels, 0);
      if (image_from_board.empty()) continue;
      // Patch coordinates (s, t) in [0, kPatch) map to the board square around the centre.
      const double step = 2.0 * patch_radius_m_ / kPatch;
      cv::Mat board_from_patch = (cv::Mat_<double>(3, 3) << step, 0, boards[i].x - patch_radius_m_ + 0.5 * step,
                                  0, step, boards[i].y - patch_radius_m_ + 0.5 * step, 0, 0, 1);
      const cv::Mat image_from_patch = image_from_board * board_from_patch;
      cv::Mat patch;
      cv::warpPerspective(gray, patch, image_from_patch, cv::Size(kPatch, kPatch),
                          cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_REPLICATE);
      Eigen::Vector2d offset;
      if (!CoverageCentroid(patch, &offset)) continue;
      const Eigen::Vector3d x_in_board(boards[i].x - patch_radius_m_ + (offset.x() + 0.5) * step,
                                       boards[i].y - patch_radius_m_ + (offset.y() + 0.5) * step, 1.0);
      Eigen::Matrix3d h;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) h(r, c) = image_from_board.at<double>(r, c);
      const Eigen::Vector3d pixel = h * x_in_board;
      const Eigen::Vector2d moved = pixel.head<2>() / pixel.z();
      // The ellipse-centre bias is a small fraction of the circle spacing; a larger move is wrong
      // (a neighbour, clutter or the dark beyond a fisheye's image circle in the patch, or a
      // homography distorted near the grid's corner): keep the blob centre. Measured with
      // `raycal eval-detect`: moves up to 3.5 px at 8 px spacing on catadioptric renders.
      double nearest = INFINITY;
      for (int j = 0; j < n; ++j)
        if (j != i) nearest = std::min(nearest, static_cast<double>(cv::norm(pixels[j] - pixels[i])));
      if ((moved - refined[i]).norm() < 0.1 * nearest) refined[i] = moved;
    }
    for (int i = 0; i < n; ++i) detection->points[i].pixel = refined[i];
  }

  // Centroid (patch pixels, centres at integers) of the dark coverage inside the inscribed disc:
  // coverage = (background - I) / (background - foreground), clamped to [0, 1], so anti-aliased
  // edges count by the fraction of dark they hold. False for a patch without contrast.
  bool CoverageCentroid(const cv::Mat& patch, Eigen::Vector2d* centroid) const {
    std::vector<uchar> values;
    const double c = 0.5 * (kPatch - 1), r2 = 0.25 * kPatch * kPatch;
    for (int t = 0; t < kPatch; ++t)
      for (int s = 0; s < kPatch; ++s)
        if ((s - c) * (s - c) + (t - c) * (t - c) <= r2) values.push_back(patch.at<uchar>(t, s));
    std::sort(values.begin(), values.end());
    const double foreground = values[values.size() / 20], background = values[values.size() * 19 / 20];
    if (background - foreground < 10) return false;
    double sum = 0, su = 0, sv = 0;
    for (int t = 0; t < kPatch; ++t)
      for (int s = 0; s < kPatch; ++s) {
        if ((s - c) * (s - c) + (t - c) * (t - c) > r2) continue;
        const double w = std::clamp((background - patch.at<uchar>(t, s)) / (background - foreground), 0.0, 1.0);
        sum += w;
        su += w * s;
        sv += w * t;
      }
    if (!(sum > 0)) return false;
    *centroid = Eigen::Vector2d(su / sum, sv / sum);
    return true;
  }

  const Board board_;
  const DetectorOptions options_;
  double patch_radius_m_ = 0.0;
};

}  // namespace

std::unique_ptr<Detector> MakeCircleGridDetector(const Board& board, const DetectorOptions& options) {
  return std::make_unique<CircleGridDetector>(board, options);
}

}  // namespace raycal
