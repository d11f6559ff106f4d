// Internal to calib/: the seam between IncrementalCalibrator's scheduler (calib/calibrator.cc) and
// the geometry of one camera kind (calib/central_kind.h for the central model).
//
// The scheduler owns the images and the order of the work: the lattice of rays, each image's
// lattice coverage and state, which lattice nodes are calibrated, the choice of the next grid,
// locking, snapshots and undo. A CameraKindSolver owns the geometry: the grid poses, the calibrated
// rays (central: one centre and a direction per node; non-central: an origin per node too), their
// adjustments and the final model. The scheduler calls it in this order:
//   Initialize (from the grids overlapping a reference), then repeatedly PoseGrid / AddRays /
//   AdjustLocal or AdjustAll for the grid sharing the most calibrated rays, then in Finish
//   AdjustAll and BuildModel. Reset forgets everything (undo, restart).
// A solver reads the CalibrationState it was made with and never changes it: the scheduler marks
// grids used and nodes calibrated from what the solver returns.
//
// Frames: `ref` is the solver's working frame (central: the reference grid's board frame); the
// model and CalibrationReport::cam_from_board are in the camera frame (docs/calibration.md).
#ifndef RAYCAL_CALIB_CAMERA_KIND_SOLVER_H_
#define RAYCAL_CALIB_CAMERA_KIND_SOLVER_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "calib/board.h"
#include "calib/board_interpolation.h"
#include "calib/calibrator.h"
#include "calib/generic_camera.h"
#include "calib/match.h"
#include "calib/ray.h"

namespace raycal {

// The lattice of calibrated rays: node (i, j) at the centre of cell (i, j) of spacing x spacing
// pixels, cell (i, j) covering u in [i * spacing - 0.5, (i + 1) * spacing - 0.5).
struct Lattice {
  int spacing = 1;
  int cols = 0;
  int rows = 0;

  int size() const { return cols * rows; }
  Eigen::Vector2d Node(int index) const {
    return {(index % cols + 0.5) * spacing - 0.5, (index / cols + 0.5) * spacing - 0.5};
  }
  int CellOf(const Eigen::Vector2d& pixel) const {
    const int i = static_cast<int>(std::floor((pixel.x() + 0.5) / spacing));
    const int j = static_cast<int>(std::floor((pixel.y() + 0.5) / spacing));
    if (i < 0 || j < 0 || i >= cols || j >= rows) return -1;
    return j * cols + i;
  }
};

// One added image.
struct CalibrationGrid {
  ImageMatches matches;
  std::unique_ptr<BoardInterpolator> interpolator;
  // Lattice nodes inside the detected grid and the board coordinates (metres) seen there.
  std::vector<std::pair<int, Eigen::Vector2d>> coverage;
  ImageState state = ImageState::kPending;
  std::string reason;
};

// What the scheduler knows, read by the solver.
struct CalibrationState {
  Board board;
  int width = 0;   // pixels
  int height = 0;  // pixels
  CalibratorOptions options;
  Lattice lattice;
  std::vector<CalibrationGrid> grids;
  std::vector<uint8_t> ray_calibrated;  // per lattice node

  std::vector<int> UsedGrids() const;
};

inline Eigen::Vector3d OnBoard(const Eigen::Vector2d& x_in_board) {
  return {x_in_board.x(), x_in_board.y(), 0.0};
}

class CameraKindSolver {
 public:
  virtual ~CameraKindSolver() = default;

  // Forgets every pose and ray.
  virtual void Reset() = 0;

  // Initial calibration from `candidates` (indices of grids not rejected, at least three). On
  // success *used holds the grids it posed, unused_reason (one per candidate) why each other one
  // was left out, and the rays of every node the used grids cover are set; the scheduler then
  // marks those grids used and those nodes calibrated and calls AdjustAll. False with a sentence
  // in *error when no initial calibration can be made.
  [[nodiscard]] virtual bool Initialize(const std::vector<int>& candidates, std::vector<int>* used,
                                        std::vector<std::string>* unused_reason,
                                        std::string* error) = 0;

  // Pose of the pending grid from the calibrated rays it covers, and *rms_rad the RMS angle
  // (radians) between those rays and the grid's points in that pose, over the agreeing rays: how
  // well the calibration predicts an image it has not used yet. False with the reason the grid is
  // rejected (no pose, or too few of its rays agree with one).
  [[nodiscard]] virtual bool PoseGrid(int grid, double* rms_rad, std::string* reason) = 0;
  // The rays of `nodes` (covered by the just posed `grid`, not calibrated yet) from its pose.
  virtual void AddRays(int grid, const std::vector<int>& nodes) = 0;

  // The posed grid's pose and the rays of new_nodes (sorted) adjusted, the rest held fixed.
  [[nodiscard]] virtual bool AdjustLocal(int grid, const std::vector<int>& new_nodes,
                                         std::string* error) = 0;
  // Every used grid's pose and every calibrated ray adjusted.
  [[nodiscard]] virtual bool AdjustAll(BundleAdjustmentSummary* summary, std::string* error) = 0;

  // Whether the node has a ray after Initialize or AddRays covered it (a non-central ray needs two
  // grids); the scheduler marks only those nodes calibrated. Central: every covered node.
  virtual bool HasRay(int /*node*/) const { return true; }

  // RMS residual of the last adjustment: metres, radians (at the points' depths), and its
  // estimate in pixels.
  virtual double RmsMetres() const = 0;
  virtual double RmsRadians() const = 0;
  virtual double RmsPixels() const = 0;

  // The model from the used grids: camera kind, interpolant, ray samples (camera frame);
  // report->cam_from_board and the interpolant's statistics. *used gets the grids the model rests
  // on: the used ones, and pending ones the solver could pose otherwise (central: by the pose
  // anchor). The scheduler adds size and validity mask and checks the model.
  [[nodiscard]] virtual bool BuildModel(std::vector<int>* used, GenericCamera* camera,
                                        CalibrationReport* report, std::string* error) = 0;
};

// The RMS reprojection error (pixels) over the detected points of the grids `used` that the
// candidate model projects (EvaluateImage, in report.cam_from_board), its mask first set to the
// lattice cells of its ray samples as the scheduler sets it for models with origins; infinite when
// no point projects. How a kind compares candidate models of the same grids.
[[nodiscard]] double UsedGridsReprojectionRms(const CalibrationState& state, GenericCamera camera,
                                              const std::vector<int>& used,
                                              const CalibrationReport& report);

// A pending grid's pose from the calibrated rays it covers (rays[i] seeing x_in_board[i]):
// EstimatePoseFromRays (calib/ray_pose.h, RANSAC) with an inlier angle of at least 4 times the
// calibration's RMS angle rms_rad, and at least options.min_inlier_fraction of the rays agreeing;
// *inlier_rms_rad the RMS angle of the agreeing rays to their points (distance over depth from
// the ray's origin). False with the reason the grid is rejected. Shared by every camera kind's
// PoseGrid.
[[nodiscard]] bool PoseFromCalibratedRays(const std::vector<Ray>& rays,
                                          const std::vector<Eigen::Vector3d>& x_in_board,
                                          const CalibratorOptions& options, double rms_rad,
                                          Eigen::Isometry3d* ref_from_board, double* inlier_rms_rad,
                                          std::string* reason);

// The solver of options.kind for `state` (kept by reference); nullptr for a kind not implemented
// (CalibratorOptions::IsValid refuses it).
std::unique_ptr<CameraKindSolver> MakeCameraKindSolver(const CalibrationState& state);

}  // namespace raycal

#endif  // RAYCAL_CALIB_CAMERA_KIND_SOLVER_H_
