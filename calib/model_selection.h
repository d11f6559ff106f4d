// Automatic choice of the camera kind (`raycal calibrate --model auto`; docs/calibration.md,
// "Model selection"): central, axial or non-central by held-out error, never by the training
// residual, which always favours the most general model (the paper's Table 4: the hyperbolic
// camera's non-central model fits better and predicts worse).
//
// K folds over the images (image i in fold i mod K). For each kind the calibrator accepts
// (CalibratorOptions::IsValid with that kind; a kind it refuses is listed as not fitted) and each
// fold, the kind is calibrated on the other folds' images; each held-out image is posed with that
// model fixed (EvaluateHeldOutImage, as `raycal calibrate --holdout`) and its points' reprojection
// errors (pixels) and point-to-ray distances (metres) are measured. The kinds are compared on the
// common points, those every eligible kind projects (a model without a parametric base answers
// only inside its calibrated region). A kind is eligible when it calibrated every fold and
// projected at least min_predicted_fraction of the held-out points the widest kind projected
// (with fewer than min_common_points common points, the kind predicting the most is taken).
// The choice is the simplest eligible kind (central, axial, non-central) whose common held-out RMS
// is within `tolerance` (relative) or `tolerance_px` (absolute) of the lowest one.
//
// Cost: folds x kinds calibrations of (K - 1) / K of the images, plus the final calibration of
// the chosen kind by the caller.
#ifndef RAYCAL_CALIB_MODEL_SELECTION_H_
#define RAYCAL_CALIB_MODEL_SELECTION_H_

#include <string>
#include <vector>

#include "calib/board.h"
#include "calib/calibrator.h"
#include "calib/match.h"
#include "calib/statistics.h"

namespace raycal {

struct ModelSelectionOptions {
  int folds = 3;  // 2 or more
  // The simplest kind whose common held-out RMS is at most (1 + tolerance) times the lowest, or
  // at most tolerance_px above it: differences far below a detector's precision say nothing (on
  // an exact pinhole the axial model predicted 0.0001 px where the central one gave 0.0002 px).
  double tolerance = 0.1;
  double tolerance_px = 0.005;
  // A kind predicting fewer than this fraction of the held-out points the widest kind predicts is
  // not eligible. Low: a non-central model answers only where two boards overlapped (the rendered
  // rig3, 10 images: 23 of 182 points, at 0.18 px where the central model gives 0.40 px).
  double min_predicted_fraction = 0.05;
  // Fewer common points than this cannot compare the kinds: the kind predicting the most points.
  int min_common_points = 20;
};

// The fewest images a selection takes with `folds` folds: every fold's training set keeps three.
int MinSelectionImages(int folds);

// The calibrator's batch run on `images`: `options` with defer_to_finish, every image added,
// Finish; an exception from the solver becomes a false return with a sentence.
[[nodiscard]] bool CalibrateBatch(const Board& board, int width, int height,
                                  const std::vector<ImageMatches>& images,
                                  const CalibratorOptions& options, GenericCamera* camera,
                                  CalibrationReport* report, std::string* error);

// Chooses the kind for `images` (width x height pixels) with `calibrator` (its kind is ignored;
// its progress gets one line per fold and kind). *evidence gets the choice and each kind's errors.
// False with a sentence when there are fewer than MinSelectionImages(folds) images, the options
// are invalid, or no kind calibrated every fold (then the central kind's error).
[[nodiscard]] bool SelectCameraKind(const Board& board, int width, int height,
                                    const std::vector<ImageMatches>& images,
                                    const CalibratorOptions& calibrator,
                                    const ModelSelectionOptions& options,
                                    ModelSelectionEvidence* evidence, std::string* error);

}  // namespace raycal

#endif  // RAYCAL_CALIB_MODEL_SELECTION_H_
