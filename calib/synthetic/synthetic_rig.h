// Synthetic calibration data with exact ground truth: board pose plans and the exact image
// positions of board points, without images (images are rendered by acquire/render).
#ifndef RAYCAL_CALIB_SYNTHETIC_SYNTHETIC_RIG_H_
#define RAYCAL_CALIB_SYNTHETIC_SYNTHETIC_RIG_H_

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "calib/board.h"
#include "calib/match.h"
#include "calib/synthetic/analytic_camera.h"

namespace raycal {

enum class PosePlan {
  // Random poses that together cover the field of view, in overlapping chains: each new board
  // overlaps an earlier one, but the boards do not all overlap one another.
  kOverlappingChains,
  // The board on a turntable: one rotation axis, evenly spaced angles (the paper's Table 4).
  kTurntable,
};

struct SyntheticRigOptions {
  int num_images = 20;
  uint64_t seed = 1;
  PosePlan plan = PosePlan::kOverlappingChains;
  // Fraction of a board's points that must be seen for an image to be kept by the plan.
  double min_visible_fraction = 0.9;
};

struct SyntheticView {
  Eigen::Isometry3d cam_from_board = Eigen::Isometry3d::Identity();
  // Exact projections of the visible board points (point_id set); noise-free.
  ImageMatches matches;
};

// Makes a pose plan for `camera` and `board` and projects the board points exactly. Returns false
// and a sentence in *error when no plan satisfying the options can be found.
bool MakeSyntheticViews(const AnalyticCamera& camera, const Board& board,
                        const SyntheticRigOptions& options, std::vector<SyntheticView>* views,
                        std::string* error);

}  // namespace raycal

#endif  // RAYCAL_CALIB_SYNTHETIC_SYNTHETIC_RIG_H_
