// Linear initial calibration of a central camera from several grids at once (Ramalingam, Sturm,
// Lodha 2005, section 2.1), plus the building blocks it is made of, exposed so that each step can
// be tested on its own. The derivation is in docs/central-init.md.
//
// Frames and units: the reference ("first") grid's board frame is the common frame `ref`
// (x along the board's columns, y along its rows, z = x cross y, metres). ref_from_board maps
// x_in_board (z = 0) to x_in_ref. The centre is returned on the side of the reference board that
// its points are seen from, taken as z < 0 (a board is seen from its printed face, and the board
// frame's z axis points away from the camera); the mirror image of the whole configuration explains
// the matches equally well, and this convention picks one of the two.
#ifndef RAYCAL_CALIB_CENTRAL_INIT_H_
#define RAYCAL_CALIB_CENTRAL_INIT_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <optional>
#include <string>
#include <vector>

#include "calib/board.h"
#include "calib/match.h"
#include "calib/solver_options.h"

namespace raycal {

struct CentralInit {
  int reference = -1;  // index into `grids` of the reference grid
  Eigen::Vector3d centre_in_ref = Eigen::Vector3d::Zero();  // optical centre, ref frame, metres
  // ref_from_board per input grid (identity for the reference); nullopt for grids not used, with
  // the reason in unused_reason (empty for used grids).
  std::vector<std::optional<Eigen::Isometry3d>> ref_from_board;
  std::vector<std::string> unused_reason;
  // Number of reference grid points shared with each grid (0 for the reference itself).
  std::vector<int> shared_points;
  // RMS transfer error over the shared points of every pair of used grids (see
  // CentralInitOptions::polish), metres on the boards, before and after the polish.
  double linear_rms_m = 0.0;
  double polished_rms_m = 0.0;
  // How well the grids determine the centre: the 1-sigma uncertainty of centre_in_ref along its
  // worst direction (Gauss-Newton covariance of the transfer problem, scaled by its residual
  // variance), metres; the distance from the centre to the reference grid's points shared with the
  // others, metres; and the largest angle between the planes of two used grids, radians.
  double centre_uncertainty_m = 0.0;
  double centre_distance_m = 0.0;
  double largest_tilt_rad = 0.0;
};

// Chooses the reference grid (the one that shares at least min_shared_points with the most other
// grids; ties by the total of shared points), interpolates the other grids' board coordinates at
// the reference grid's point pixels (calib/board_interpolation.h), estimates the matching tensors
// T_{134;12y} and T_{234;12y} of every sharing grid linearly, solves the coupled system (3) and the
// orthonormality constraints for the centre, recovers each grid's pose, resolves each grid's sign
// (the shared pixels see both grids on the same half-line from the centre), then polishes
// (options). Grids that cannot be used get their reason and nullopt. Returns false with a sentence
// in *error when fewer than 3 grids (the reference and two others) share enough points with any
// reference, when the grids are all parallel or the system is otherwise degenerate, or the solution
// is not real (noise too large for the geometry). When the linear centre is not real or not clearly
// determined (uncertainty above a quarter of max_centre_uncertainty), the polish restarts from a
// series of centres and keeps the lowest transfer error among the determined candidates (see
// docs/central-init.md, section 6); it fails as "too nearly parallel" when no candidate is
// determined, when two fit equally well with distinct centres, or when the planes of the used
// grids differ by less than min_tilt_rad.
[[nodiscard]] bool InitializeCentral(const Board& board, const std::vector<ImageMatches>& grids,
                                     const CentralInitOptions& options, CentralInit* init,
                                     std::string* error);

// ---- Building blocks (exposed for tests; the derivation is in docs/central-init.md)
// ----------------

// One pixel's pair of board points: on the reference grid and on grid y, metres, z = 0.
struct SharedPoint {
  Eigen::Vector2d x_in_ref_board;
  Eigen::Vector2d x_in_board;
};

// The stacked coefficients of T_{134;12y} and T_{234;12y} for one grid y, up to one common scale:
//   s = lambda_y * ( R31, R32, t3 - O3,
//                    O3 R11 - O1 R31, O3 R12 - O1 R32, O3 t1 - O1 t3,     (T_134 with Q^1_4)
//                    O3 R21 - O2 R31, O3 R22 - O2 R32, O3 t2 - O2 t3 )    (T_234 with Q^1_4)
// where R, t is ref_from_board of grid y and O the centre in ref. Each shared point gives
//   Q1 (s1 a + s2 b + s3) + (s4 a + s5 b + s6) = 0  and  Q2 (s1 a + s2 b + s3) + (s7 a + s8 b + s9)
//   = 0
// with (Q1, Q2) the reference grid point and (a, b) grid y's point.
using MatchingTensors = Eigen::Matrix<double, 9, 1>;

// The two residuals above for one shared point (zero on exact data).
Eigen::Vector2d MatchingTensorResiduals(const MatchingTensors& s, const SharedPoint& point);

// Least-squares estimate of s (unit norm) from shared points (at least 8, not collinear). Returns
// false with a sentence when the system has no unique solution; *conditioning gets the ratio of the
// second smallest to the largest singular value either way (null if not wanted).
[[nodiscard]] bool EstimateMatchingTensors(const std::vector<SharedPoint>& points,
                                           MatchingTensors* s, double* conditioning,
                                           std::string* error);

// The coupled system (3) solved for grid y's coupled variables given O1, O2:
//   X = lambda_y O3 (t1 - O1, t2 - O2, R11, R12, R21, R22).
Eigen::Matrix<double, 6, 1> CoupledVariables(const MatchingTensors& s, double o1, double o2);

// The two orthonormality equations of one grid, linear in (|O|^2, O1, O2, 1): a 2x4 block whose
// product with (|O|^2, O1, O2, 1) vanishes on exact data.
Eigen::Matrix<double, 2, 4> OrthonormalityRows(const MatchingTensors& s);

// shared[k][y]: grid y's board points at the pixels of grid k's matches (x_in_ref_board on grid k,
// x_in_board on grid y); shared[k][k] is empty.
using SharedPointTable = std::vector<std::vector<std::vector<SharedPoint>>>;

// The solve after matching. The linear steps use the reference's row shared[reference]; the polish
// uses every pair of used grids. Fills *init as InitializeCentral does (reference, poses, reasons,
// counts); grids with fewer than options.min_shared_points points shared with the reference are not
// used. The same failures.
[[nodiscard]] bool SolveCentralFromSharedPoints(int reference, const SharedPointTable& shared,
                                                const CentralInitOptions& options,
                                                CentralInit* init, std::string* error);

// Grid y's pose from its tensors and the centre (O3 != 0), with the sign that puts grid y's shared
// points on the same side of the centre as the reference grid's points seen by the same pixels.
Eigen::Isometry3d PoseFromTensors(const MatchingTensors& s, const Eigen::Vector3d& centre_in_ref,
                                  const std::vector<SharedPoint>& points);

}  // namespace raycal

#endif  // RAYCAL_CALIB_CENTRAL_INIT_H_
