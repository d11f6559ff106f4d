// The paper's grid grower (section 4, "dense image-to-grid matching"): start from four features at
// the corners of one square and extend the matching in every direction, predicting each next
// feature by the local 4-point homography of a neighbouring grid cell and accepting the feature
// found there only if the grid lines through it stay locally straight (collinearity) and cross at
// a plausible angle (orthogonality). Unlike OpenCV's detectors it needs no global model of the
// board's image, so it follows strongly distorted boards (fisheye near the image circle,
// catadioptric views) cell by cell.
//
// Features are pixels (u, v), integer values at pixel centres. The result is a lattice indexed by
// the grower's own (i, j) coordinates; grid_orientation.h turns it into board numbering.
#ifndef RAYCAL_ACQUIRE_DETECT_GROWER_H_
#define RAYCAL_ACQUIRE_DETECT_GROWER_H_

#include <Eigen/Core>
#include <array>
#include <map>
#include <opencv2/core/mat.hpp>
#include <utility>
#include <vector>

namespace raycal {

struct GrowerOptions {
  // A predicted feature is searched within this fraction of the local grid spacing.
  double search_radius = 0.3;
  // Collinearity: largest turn between consecutive segments of one grid line, radians.
  double max_turn_rad = 0.35;
  // Largest ratio between consecutive segment lengths along one grid line.
  double max_spacing_ratio = 1.8;
  // Orthogonality: grid lines must cross at an angle in [min, pi - min], radians.
  double min_crossing_rad = 0.35;
  // Seed squares grown at most, from the features nearest their centroid first.
  int max_seeds = 40;
};

using Lattice = std::map<std::pair<int, int>, Eigen::Vector2d>;

// The smallest and largest i and j of a non-empty lattice: {i_min, i_max, j_min, j_max}.
std::array<int, 4> LatticeExtent(const Lattice& lattice);

// Grows lattices from seeds and returns the largest one whose extent fits within
// max_extent x max_extent (the board's larger side); an empty lattice when no seed square exists.
// Returns early with the first lattice of exactly `target` points.
Lattice GrowLattice(const std::vector<Eigen::Vector2d>& features, int max_extent, int target,
                    const GrowerOptions& options = {});

// Checkerboard corner candidates: saddle points of the smoothed image (negative Hessian
// determinant, local maxima of its magnitude), refined to sub-pixel with cornerSubPix. `gray` is
// CV_8UC1; at most `max_points` strongest are returned.
std::vector<Eigen::Vector2d> FindSaddlePoints(const cv::Mat& gray, int max_points = 3000);

// What the image shows around a checkerboard lattice, the evidence grid_orientation.h numbers a
// partly visible board by.
struct LatticeEvidence {
  // Per side of the lattice (0: beyond its smallest i, 1: beyond its largest i, 2 and 3: the same
  // for j): the grid ends there at a board edge although the image continues. Tested cell by cell
  // along the side, extrapolating each cell's 4-point homography outwards: the next corners lie
  // inside the image at least a cell from its border and show no X-junction
  // (IsCheckerboardCorner), the square beyond the cell has the other colour, and the square beyond
  // that is white like the board's margin. True when at least two cells and half of the side's
  // cells could be tested and every tested cell passes.
  bool board_edge[4] = {false, false, false, false};
  // Per side, in the same order: the lattice goes on beyond it, so it is part of a larger
  // checkerboard (a board SPEC smaller than the board seen). Tested cell by cell along the side
  // like board_edge: both next corners inside the image at least a cell from its border show an
  // X-junction, where they are predicted or where cornerSubPix moves them by less than a quarter
  // of a cell (on a fisheye's or a mirror's curved grid the prediction is a pixel or two off).
  // True when at least two cells could be tested and more than half of those tested pass. Found
  // even where the squares' colours are unclear.
  bool continues[4] = {false, false, false, false};
  // X-junctions lie between the lattice's points: at the middle of most of its cells' edges along
  // i, or along j, or of most cells. The lattice skips rows or columns of a finer checkerboard
  // (OpenCV's sector detector fits a SPEC smaller than the board seen so). Tested where a cell's
  // sides are at least 10 px, at a radius of a quarter of the shorter (on smaller squares the
  // circle reaches the square's edges, and a hypercatadioptric render's board was refused), and
  // the point lies inside the image; true when at least two points of one kind could be tested
  // and more than half of those show an X-junction.
  bool corners_between = false;
  // Parity of i + j of the lattice's black cells (a cell named by its corner of smallest i and j),
  // or -1 when the cells do not show two clearly different shades in a checkerboard pattern.
  int black_parity = -1;
};

// The evidence in `gray` (CV_8UC1, the image the lattice was grown on) around `lattice`.
LatticeEvidence ExamineCheckerboardLattice(const cv::Mat& gray, const Lattice& lattice);

// True when `gray` (CV_8UC1) shows a checkerboard X-junction at `pixel`: on the circle of `radius`
// pixels around it the intensity crosses its mean four times, point-symmetrically, with contrast.
bool IsCheckerboardCorner(const cv::Mat& gray, const Eigen::Vector2d& pixel, double radius);

}  // namespace raycal

#endif  // RAYCAL_ACQUIRE_DETECT_GROWER_H_
