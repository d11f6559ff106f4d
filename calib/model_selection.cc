#include "calib/model_selection.h"

#include <algorithm>
#include <cmath>
#include <ctime>
#include <exception>
#include <limits>

namespace raycal {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Sums of squares for one RMS.
struct Rms {
  double sum_sq = 0.0;
  int count = 0;
  void Add(double value, int weight = 1) {
    sum_sq += value * value * weight;
    count += weight;
  }
  double Value() const { return count > 0 ? std::sqrt(sum_sq / count) : kNaN; }
};

// One kind's held-out errors: per held-out point (image index, point index), the reprojection
// error (NaN where not projected) and the point-to-ray distance (NaN without a ray).
struct KindRun {
  KindEvidence evidence;
  std::vector<std::vector<double>> px;  // per image, per point
  std::vector<std::vector<double>> m;
};

}  // namespace

int MinSelectionImages(int folds) {
  int n = 3;
  while (folds >= 2 && n - (n + folds - 1) / folds < 3) ++n;
  return n;
}

bool CalibrateBatch(const Board& board, int width, int height,
                    const std::vector<ImageMatches>& images, const CalibratorOptions& options,
                    GenericCamera* camera, CalibrationReport* report, std::string* error) {
  CalibratorOptions batch = options;
  batch.defer_to_finish = true;
  IncrementalCalibrator calibrator(board, width, height, batch);
  for (const ImageMatches& image : images) calibrator.AddImage(image);
  try {
    return calibrator.Finish(camera, report, error);
  } catch (const std::exception& e) {
    *error = std::string("the calibration failed unexpectedly: ") + e.what();
    return false;
  }
}

bool SelectCameraKind(const Board& board, int width, int height,
                      const std::vector<ImageMatches>& images, const CalibratorOptions& calibrator,
                      const ModelSelectionOptions& options, ModelSelectionEvidence* evidence,
                      std::string* error) {
  const std::clock_t start = std::clock();
  const int n = static_cast<int>(images.size());
  const int folds = options.folds;
  if (folds < 2 || !(options.tolerance >= 0.0) || !(options.tolerance_px >= 0.0) ||
      !(options.min_predicted_fraction >= 0.0) || !(options.min_predicted_fraction <= 1.0) ||
      options.min_common_points < 1) {
    *error =
        "the model selection options are out of range (folds >= 2, tolerances >= 0, "
        "min_predicted_fraction 0 to 1)";
    return false;
  }
  if (n < MinSelectionImages(folds)) {
    *error = "choosing the model by " + std::to_string(folds) +
             "-fold held-out error needs at "
             "least " +
             std::to_string(MinSelectionImages(folds)) + " images showing the board, " + "not " +
             std::to_string(n) + "; give --model central or noncentral";
    return false;
  }
  *evidence = ModelSelectionEvidence();
  evidence->selected = true;
  evidence->folds = folds;
  evidence->images = n;

  std::vector<KindRun> runs;
  for (CameraKind kind : {CameraKind::kCentral, CameraKind::kAxial, CameraKind::kNonCentral}) {
    KindRun run;
    run.evidence.kind = kind;
    CalibratorOptions kind_options = calibrator;
    kind_options.kind = kind;
    if (!kind_options.IsValid(&run.evidence.reason)) {
      // A kind the calibrator does not take (axial until it is built) is listed, not fitted.
      if (kind != CameraKind::kCentral) {
        runs.push_back(std::move(run));
        continue;
      }
      *error = run.evidence.reason;
      return false;
    }
    run.px.resize(n);
    run.m.resize(n);
    Rms train_px, train_m, held_px, held_m;
    run.evidence.fitted = true;
    for (int fold = 0; fold < folds && run.evidence.fitted; ++fold) {
      std::vector<ImageMatches> train;
      std::vector<int> held;
      for (int i = 0; i < n; ++i) {
        if (i % folds == fold) {
          held.push_back(i);
        } else {
          train.push_back(images[i]);
        }
      }
      if (calibrator.progress) {
        calibrator.progress("model selection: " + CameraKindName(kind) + ", fold " +
                            std::to_string(fold + 1) + " of " + std::to_string(folds) + " (" +
                            std::to_string(train.size()) + " images, " +
                            std::to_string(held.size()) + " held out)");
      }
      CalibratorOptions quiet = kind_options;
      quiet.progress = nullptr;
      GenericCamera model;
      CalibrationReport report;
      std::string fold_error;
      if (!CalibrateBatch(board, width, height, train, quiet, &model, &report, &fold_error)) {
        run.evidence.fitted = false;
        run.evidence.reason = "fold " + std::to_string(fold + 1) + ": " + fold_error;
        break;
      }
      const CalibrationStatistics& s = report.statistics;
      run.evidence.fold_training_px.push_back(s.rms_reprojection_px);
      for (const ImageStatistics& image : s.images) {
        if (image.role != "used") continue;
        const int rays = image.num_points - image.num_not_projected;
        if (std::isfinite(image.rms_reprojection_px)) train_px.Add(image.rms_reprojection_px, rays);
        train_m.Add(image.rms_distance_m, rays);
      }
      Rms fold_px;
      for (int i : held) {
        run.px[i].assign(images[i].matches.size(), kNaN);
        run.m[i].assign(images[i].matches.size(), kNaN);
        run.evidence.held_out_points += static_cast<int>(images[i].matches.size());
        ImageStatistics stats;
        Eigen::Isometry3d cam_from_board;
        std::string held_error;
        if (!EvaluateHeldOutImage(model, images[i], &stats, &cam_from_board, &held_error)) continue;
        const std::vector<PointError> points = EvaluatePoints(model, images[i], cam_from_board);
        for (size_t p = 0; p < points.size(); ++p) {
          if (points[p].has_ray) {
            run.m[i][p] = points[p].distance_m;
            held_m.Add(points[p].distance_m);
          }
          if (points[p].projected) {
            run.px[i][p] = points[p].reprojection_px;
            held_px.Add(points[p].reprojection_px);
            fold_px.Add(points[p].reprojection_px);
            ++run.evidence.predicted_points;
          }
        }
      }
      run.evidence.fold_held_out_px.push_back(fold_px.Value());
    }
    if (run.evidence.fitted) {
      run.evidence.held_out_rms_px = held_px.Value();
      run.evidence.held_out_rms_m = held_m.Value();
      run.evidence.training_rms_px = train_px.Value();
      run.evidence.training_rms_m = train_m.Value();
    } else {
      run.evidence.fold_held_out_px.clear();
      run.evidence.fold_training_px.clear();
      run.evidence.held_out_points = 0;
      run.evidence.predicted_points = 0;
    }
    runs.push_back(std::move(run));
  }

  int widest = 0;
  for (const KindRun& run : runs) {
    if (run.evidence.fitted) widest = std::max(widest, run.evidence.predicted_points);
  }
  if (widest == 0) {
    *error = "no camera kind calibrated every fold and predicted a held-out point (central: " +
             runs[0].evidence.reason + ")";
    return false;
  }
  std::vector<KindRun*> eligible;
  for (KindRun& run : runs) {
    KindEvidence& e = run.evidence;
    if (!e.fitted) continue;
    if (e.predicted_points < options.min_predicted_fraction * widest) {
      e.reason = "predicts " + std::to_string(e.predicted_points) + " held-out points, under " +
                 std::to_string(static_cast<int>(100 * options.min_predicted_fraction)) +
                 "% of the " + std::to_string(widest) + " the widest kind predicts";
      continue;
    }
    e.eligible = true;
    eligible.push_back(&run);
  }
  // The common points: projected by every eligible kind.
  std::vector<Rms> common(eligible.size());
  for (int i = 0; i < n; ++i) {
    for (size_t p = 0; p < images[i].matches.size(); ++p) {
      bool all = true;
      for (const KindRun* run : eligible) all = all && std::isfinite(run->px[i][p]);
      if (!all) continue;
      ++evidence->common_points;
      for (size_t k = 0; k < eligible.size(); ++k) common[k].Add(eligible[k]->px[i][p]);
    }
  }
  double lowest = std::numeric_limits<double>::infinity();
  for (size_t k = 0; k < eligible.size(); ++k) {
    eligible[k]->evidence.common_rms_px = common[k].Value();
    if (common[k].count > 0) lowest = std::min(lowest, common[k].Value());
  }
  const KindRun* chosen = nullptr;
  if (evidence->common_points < options.min_common_points) {
    chosen = eligible.front();
    for (const KindRun* run : eligible) {
      if (run->evidence.predicted_points == widest) {
        chosen = run;
        break;
      }
    }
    evidence->reason =
        "no held-out point is projected by every kind; the kind predicting the "
        "most held-out points";
  } else {
    for (const KindRun* run : eligible) {
      if (run->evidence.common_rms_px <=
          std::max((1.0 + options.tolerance) * lowest, lowest + options.tolerance_px)) {
        chosen = run;
        break;
      }
    }
    char text[200];
    std::snprintf(text, sizeof(text),
                  "the simplest kind within %.0f%% (or %g px) of the lowest held-out RMS on the "
                  "common points (%.4f px)",
                  100.0 * options.tolerance, options.tolerance_px, lowest);
    evidence->reason = text;
  }
  evidence->chosen = chosen->evidence.kind;
  for (KindRun& run : runs) evidence->kinds.push_back(run.evidence);
  evidence->cpu_seconds = static_cast<double>(std::clock() - start) / CLOCKS_PER_SEC;
  return true;
}

}  // namespace raycal
