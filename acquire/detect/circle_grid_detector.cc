// Circle grids (symmetric and asymmetric): OpenCV's findCirclesGrid for the layout, or where it
// gives up (tilted boards, strong distortion) the paper's grower (grower.h) on the blob centres, on
// the rows and columns of a symmetric grid or the diagonal lattice of an asymmetric one
// (asymmetric_grower.h), then each centre refined on the board plane. The centre of a circle's
// image is not the image of its centre under perspective and distortion (the ellipse-centre bias,
// up to a pixel on tilted boards), so each circle is resampled through the local map of its
// neighbours (LocalMap) into board coordinates, where it is a circle again, its coverage-weighted
// centroid taken there and mapped back. Two passes: the second uses the maps of the refined
// centres.
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "acquire/detect/asymmetric_grower.h"
#include "acquire/detect/detectors.h"
#include "acquire/detect/grid_orientation.h"
#include "acquire/detect/grower.h"

namespace raycal {
namespace {

constexpr int kPatch = 48;  // samples across the rectified patch
// Blobs above which an image is taken to hold no circle grid (or ten per circle of a larger board).
constexpr int kMaxBlobs = 400;
// The outer part of the patch's inscribed disc, beyond this fraction of its radius, must be free of
// dark: the circle covers at most 0.7 of the radius (its radius is at most 0.35 grid spacings, the
// disc's half the nearest distance between two centres).
constexpr double kClearRing = 0.85;
// The local map of a circle is fitted to the circles within this many nearest-centre distances.
constexpr double kNearSpacings = 2.05;

// The image of the board plane around one circle: the homography of its neighbours plus a
// quadratic polynomial fitted to what that homography leaves of the neighbours' pixels. The
// centroid of a disc seen through a map is shifted by the map's second-order terms (by about
// R^2 / 8 times its second derivatives, R the disc's radius); a homography has only projective
// ones, and a fisheye's or a mirror's image of the board bends beyond them.
class LocalMap {
 public:
  // `centre` and `scale` (metres) normalise the polynomial's board coordinates.
  LocalMap(const cv::Mat& homography, const cv::Point2f& centre, double scale,
           const std::vector<cv::Point2f>& boards, const std::vector<cv::Point2f>& pixels)
      : centre_(centre.x, centre.y), scale_(scale) {
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) homography_(r, c) = homography.at<double>(r, c);
    const int n = static_cast<int>(boards.size());
    if (n < kTerms) return;
    Eigen::MatrixXd a(n, kTerms);
    Eigen::MatrixXd residuals(n, 2);
    for (int k = 0; k < n; ++k) {
      const Eigen::Vector2d b(boards[k].x, boards[k].y);
      a.row(k) = Terms(b).transpose();
      residuals.row(k) = (Eigen::Vector2d(pixels[k].x, pixels[k].y) - Projective(b)).transpose();
    }
    correction_ = a.colPivHouseholderQr().solve(residuals);
  }

  Eigen::Vector2d operator()(const Eigen::Vector2d& x_in_board) const {
    return Projective(x_in_board) + correction_.transpose() * Terms(x_in_board);
  }

 private:
  static constexpr int kTerms = 6;  // 1, x, y, x^2, xy, y^2

  Eigen::Vector2d Projective(const Eigen::Vector2d& x_in_board) const {
    const Eigen::Vector3d p = homography_ * x_in_board.homogeneous();
    return p.head<2>() / p.z();
  }
  Eigen::Matrix<double, kTerms, 1> Terms(const Eigen::Vector2d& x_in_board) const {
    const Eigen::Vector2d d = (x_in_board - centre_) / scale_;
    Eigen::Matrix<double, kTerms, 1> terms;
    terms << 1.0, d.x(), d.y(), d.x() * d.x(), d.x() * d.y(), d.y() * d.y();
    return terms;
  }

  Eigen::Matrix3d homography_;
  Eigen::Vector2d centre_;
  double scale_;
  Eigen::Matrix<double, kTerms, 2> correction_ = Eigen::Matrix<double, kTerms, 2>::Zero();
};

class CircleGridDetector : public Detector {
 public:
  CircleGridDetector(const Board& board, const DetectorOptions& options, CircleGridLayout layout)
      : board_(board), options_(options), asymmetric_(layout == CircleGridLayout::kAsymmetric) {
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
    const int flags = asymmetric_ ? cv::CALIB_CB_ASYMMETRIC_GRID : cv::CALIB_CB_SYMMETRIC_GRID;
    // Blobs are found on thresholds from dark up to near white by default. On a small, distant
    // board the anti-aliased gaps between neighbouring circles fall below the brighter thresholds,
    // four circles merge into one convex blob there and the grid is lost; a second search stops at
    // mid-grey (measured on catadioptric renders, `raycal eval-detect --boards circles:7x5:0.05`).
    bool found = false;
    for (const float max_threshold : {cv::SimpleBlobDetector::Params().maxThreshold, 120.0f}) {
      detection->points.clear();
      const cv::Ptr<cv::SimpleBlobDetector> blobs = MakeBlobDetector(gray, size, max_threshold);
      std::vector<cv::KeyPoint> keypoints;
      blobs->detect(gray, keypoints);
      // findCirclesGrid's search grows with the blobs: on 640x480 noise it ran for minutes. An
      // image with far more blobs than the board has circles shows no circle grid to find.
      if (static_cast<int>(keypoints.size()) > std::max(kMaxBlobs, 10 * board_.NumPoints()))
        continue;
      std::vector<cv::Point2f> centres;
      if (cv::findCirclesGrid(gray, size, centres, flags, blobs)) {
        for (size_t i = 0; i < centres.size(); ++i)
          detection->points.push_back(
              {static_cast<int>(i), Eigen::Vector2d(centres[i].x, centres[i].y)});
        found = true;
      } else {
        found = GrowFromBlobs(keypoints, detection);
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
    // cells less than the image: larger dark blobs (the surroundings) would confuse the grid
    // search.
    params.minArea = 8;
    params.maxArea =
        static_cast<float>(0.35 * gray.total() / ((size.width - 1) * (size.height - 1)));
    params.minConvexity = 0.7f;
    params.minInertiaRatio = 0.05f;
    params.minCircularity = 0.4f;
    // Blobs found at successive thresholds are one circle when their centres are this close. The
    // default (10 px) merges neighbouring circles of distant boards, whose centres can be 6 px
    // apart.
    params.minDistBetweenBlobs = 3.0f;
    params.maxThreshold = max_threshold;
    return cv::SimpleBlobDetector::create(params);
  }

  // findCirclesGrid orders the blobs through one global model of the grid's image and gives up
  // where the board bends (fisheye, catadioptric) or recedes steeply; the grower follows the grid
  // cell by cell, on the square lattice of a symmetric grid's rows and columns or on the diagonal
  // one of an asymmetric grid (asymmetric_grower.h).
  bool GrowFromBlobs(const std::vector<cv::KeyPoint>& keypoints, Detection* detection) const {
    std::vector<Eigen::Vector2d> features;
    for (const cv::KeyPoint& k : keypoints) features.emplace_back(k.pt.x, k.pt.y);
    if (asymmetric_) return GrowAsymmetricGrid(board_, features, detection);
    // Room for a stray row or column of blobs beyond the board, which LatticeToDetection drops.
    const Lattice lattice = GrowLattice(
        features, std::max(board_.PointCols(), board_.PointRows()) + 2, board_.NumPoints());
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
    std::vector<char> cut(n, 0);
    for (int i = 0; i < n; ++i) {
      refined[i] = detection->points[i].pixel;
      // The local homography from the circles within about two grid spacings (the 3x3 block and
      // the next circle along each row and column), corrected by a quadratic (LocalMap). Wider
      // blocks bend away from it under a fisheye's or a mirror's distortion: clean RMS by `raycal
      // eval-detect --supersample 4`, fisheye 0.026 px with 2.05 spacings, 0.030 with 2.5, 0.042
      // with 3.1; catadioptric 0.021, 0.024, 0.028.
      std::vector<cv::Point2f> near_boards, near_pixels, other_boards, other_pixels;
      int self = -1;
      for (int j = 0; j < n; ++j) {
        const double distance = cv::norm(boards[j] - boards[i]);
        if (j != i && distance < 2 * kNearSpacings * 2.0 * patch_radius_m_) {
          other_boards.push_back(boards[j]);
          other_pixels.push_back(pixels[j]);
        }
        if (!(distance < kNearSpacings * 2.0 * patch_radius_m_)) continue;
        if (j == i) self = static_cast<int>(near_boards.size());
        near_boards.push_back(boards[j]);
        near_pixels.push_back(pixels[j]);
      }
      if (near_boards.size() < 4) continue;
      double nearest = INFINITY;
      for (int j = 0; j < n; ++j)
        if (j != i)
          nearest = std::min(nearest, static_cast<double>(cv::norm(pixels[j] - pixels[i])));
      Eigen::Vector2d centre = refined[i];
      const Refinement refinement =
          RefineCentre(gray, boards[i], near_boards, near_pixels, nearest, &centre);
      cut[i] = refinement == Refinement::kCut;
      if (refinement == Refinement::kMoved) refined[i] = centre;
      if (refinement != Refinement::kKept || other_boards.size() < 6) continue;
      // No usable patch around the blob centre. The centre may be off its circle, pulled by
      // neighbours its blob merged with at some thresholds of the blob search (3.6 px at 8 px
      // spacing on a catadioptric render): the patch is tried again where the homography of the
      // circles within twice the local map's reach puts it (the local map's own circles are
      // degenerate for a corner of an asymmetric grid: three of its four are in a line), and kept
      // only if it is clean there.
      const cv::Mat others = cv::findHomography(other_boards, other_pixels, 0);
      if (others.empty()) continue;
      std::vector<cv::Point2f> predicted;
      cv::perspectiveTransform(std::vector<cv::Point2f>{boards[i]}, predicted, others);
      near_pixels[self] = predicted[0];
      centre = Eigen::Vector2d(predicted[0].x, predicted[0].y);
      if (RefineCentre(gray, boards[i], near_boards, near_pixels, nearest, &centre) ==
          Refinement::kMoved)
        refined[i] = centre;
    }
    // A circle the image border cuts has no measurable centre (its blob's is pulled inwards, by
    // 1.2 px on a pinhole render): dropped.
    std::vector<DetectedPoint> kept;
    for (int i = 0; i < n; ++i)
      if (!cut[i]) kept.push_back({detection->points[i].point_id, refined[i]});
    detection->points = std::move(kept);
  }

  enum class Refinement {
    kMoved,  // *centre refined
    kKept,   // no clean patch around *centre, or the centroid moved too far: *centre unchanged
    kCut,    // the circle is cut by the image border
  };

  // The circle of board point `board` refined from *centre, its pixel among `near_pixels` (the
  // images of `near_boards`, which fix the local map); `nearest` is the pixel distance to the
  // nearest other centre.
  Refinement RefineCentre(const cv::Mat& gray, const cv::Point2f& board,
                          const std::vector<cv::Point2f>& near_boards,
                          const std::vector<cv::Point2f>& near_pixels, double nearest,
                          Eigen::Vector2d* centre) const {
    const cv::Mat homography = cv::findHomography(near_boards, near_pixels, 0);
    if (homography.empty()) return Refinement::kKept;
    const LocalMap image_from_board(homography, board, 2.0 * patch_radius_m_, near_boards,
                                    near_pixels);
    // Patch coordinates (s, t) in [0, kPatch) map to the board square around the centre.
    const double step = 2.0 * patch_radius_m_ / kPatch;
    auto board_of = [&](double s, double t) {
      return Eigen::Vector2d(board.x - patch_radius_m_ + (s + 0.5) * step,
                             board.y - patch_radius_m_ + (t + 0.5) * step);
    };
    cv::Mat map_u(kPatch, kPatch, CV_32FC1), map_v(kPatch, kPatch, CV_32FC1);
    cv::Mat outside(kPatch, kPatch, CV_8UC1);
    for (int t = 0; t < kPatch; ++t)
      for (int s = 0; s < kPatch; ++s) {
        const Eigen::Vector2d pixel = image_from_board(board_of(s, t));
        map_u.at<float>(t, s) = static_cast<float>(pixel.x());
        map_v.at<float>(t, s) = static_cast<float>(pixel.y());
        outside.at<uchar>(t, s) = !(pixel.x() >= 0 && pixel.y() >= 0 &&
                                    pixel.x() <= gray.cols - 1 && pixel.y() <= gray.rows - 1);
      }
    cv::Mat patch;
    cv::remap(gray, patch, map_u, map_v, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    Eigen::Vector2d offset;
    const Refinement coverage = CoverageCentroid(patch, outside, &offset);
    if (coverage != Refinement::kMoved) return coverage;
    const Eigen::Vector2d moved = image_from_board(board_of(offset.x(), offset.y()));
    // The ellipse-centre bias is a small fraction of the circle spacing; a larger move is wrong
    // (a neighbour, clutter or the dark beyond a fisheye's image circle in the patch, or a
    // homography distorted near the grid's corner). Measured with `raycal eval-detect`: moves up
    // to 3.5 px at 8 px spacing on catadioptric renders.
    if (!((moved - *centre).norm() < 0.1 * nearest)) return Refinement::kKept;
    *centre = moved;
    return Refinement::kMoved;
  }

  // True for patch samples inside the patch's inscribed disc, the part of the board the centroid
  // is taken over.
  static bool InDisc(int s, int t) {
    const double c = 0.5 * (kPatch - 1);
    return (s - c) * (s - c) + (t - c) * (t - c) <= 0.25 * kPatch * kPatch;
  }

  // Centroid (patch pixels, centres at integers) of the dark coverage inside the inscribed disc:
  // coverage = (background - I) / (background - foreground), clamped to [0, 1], so anti-aliased
  // edges count by the fraction of dark they hold. kMoved with *centroid; kKept for a patch without
  // contrast or with dark in its outer ring; kCut when dark reaches a sample that `outside`
  // (CV_8UC1, non-zero for samples beyond the image, which hold the border's replicated values)
  // marks.
  Refinement CoverageCentroid(const cv::Mat& patch, const cv::Mat& outside,
                              Eigen::Vector2d* centroid) const {
    std::vector<uchar> values;
    for (int t = 0; t < kPatch; ++t)
      for (int s = 0; s < kPatch; ++s)
        if (InDisc(s, t)) values.push_back(patch.at<uchar>(t, s));
    std::sort(values.begin(), values.end());
    const double foreground = values[values.size() / 20],
                 background = values[values.size() * 19 / 20];
    if (background - foreground < 10) return Refinement::kKept;
    const double c = 0.5 * (kPatch - 1), ring2 = kClearRing * kClearRing * 0.25 * kPatch * kPatch;
    double sum = 0, su = 0, sv = 0;
    for (int t = 0; t < kPatch; ++t)
      for (int s = 0; s < kPatch; ++s) {
        if (!InDisc(s, t)) continue;
        const double w =
            std::clamp((background - patch.at<uchar>(t, s)) / (background - foreground), 0.0, 1.0);
        // A circle that only grazes the border darkens its replicated values a little already.
        if (w > 0.25 && outside.at<uchar>(t, s)) return Refinement::kCut;
        if (w > 0.5 && (s - c) * (s - c) + (t - c) * (t - c) > ring2) return Refinement::kKept;
        sum += w;
        su += w * s;
        sv += w * t;
      }
    if (!(sum > 0)) return Refinement::kKept;
    *centroid = Eigen::Vector2d(su / sum, sv / sum);
    return Refinement::kMoved;
  }

  const Board board_;
  const DetectorOptions options_;
  const bool asymmetric_;  // the layout of acircles (calib/board.h)
  double patch_radius_m_ = 0.0;
};

}  // namespace

std::unique_ptr<Detector> MakeCircleGridDetector(const Board& board, const DetectorOptions& options,
                                                 CircleGridLayout layout) {
  return std::make_unique<CircleGridDetector>(board, options, layout);
}

}  // namespace raycal
