// `raycal evaluate`: raycal's accuracy against OpenCV's parametric calibrations.
// Method and measured tables: docs/evaluation.md.
#include <Eigen/SVD>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "acquire/calibration_job.h"
#include "acquire/detection.h"
#include "calib/board.h"
#include "calib/board_interpolation.h"
#include "calib/calibrator.h"
#include "calib/ground_truth_error.h"
#include "calib/statistics.h"
#include "calib/synthetic/analytic_camera.h"
#include "calib/synthetic/synthetic_rig.h"
#include "tools/command.h"
#include "tools/opencv_baseline.h"

namespace raycal {
namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;
constexpr char kName[] = "evaluate";

// ---- synthetic ---------------------------------------------------------------------------------

struct RayError {
  double rms_angle_rad = std::numeric_limits<double>::quiet_NaN();
  double rms_px = std::numeric_limits<double>::quiet_NaN();  // angle / the truth's angle per pixel
  int num_pixels = 0;
};

// RMS angle between `model` rays and the truth's after the best rotation truth_from_model (Kabsch
// over directions); pairs are (model, truth) unit directions, rad_per_px the truth's mean angle
// between neighbouring pixels over the same pixels.
RayError RayErrorOf(const std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>& pairs,
                    double rad_per_px) {
  RayError result;
  result.num_pixels = static_cast<int>(pairs.size());
  result.rms_angle_rad = AlignedAngularError(pairs).rms_rad;
  result.rms_px = result.rms_angle_rad / rad_per_px;
  return result;
}

struct SyntheticResult {
  std::string camera;
  std::string opencv_model;
  double union_fraction = 0.0;  // of the union of board regions, calibrated by raycal
  RayError raycal, opencv;
  int opencv_failed_pixels = 0;  // pixels of the set where OpenCV's model has no ray
  std::string opencv_error;
  double knot_spacing_px = 0.0, curvature_penalty = 0.0, lifting_xi = 0.0;  // raycal's interpolant
  std::string poses;                       // how raycal fixed the grid poses
  std::vector<std::string> unused_images;  // "name: reason" of the images raycal did not use
};

OpenCvModel TrueFamily(const std::string& camera) {
  if (camera == "fisheye") return OpenCvModel::kFisheye;
  if (camera == "hypercata") return OpenCvModel::kOmnidir;
  return OpenCvModel::kRational;
}

bool EvaluateSynthetic(const CalibratorOptions& calibrator, const std::string& camera_name,
                       int num_images, double noise_px, uint64_t seed, double step_px,
                       SyntheticResult* result, std::string* error) {
  std::unique_ptr<AnalyticCamera> truth = MakeAnalyticCamera(camera_name, 0, 0, error);
  if (!truth) return false;
  Board board;
  if (!ParseBoardSpec("checkerboard:9x6:0.03", &board, error)) return false;
  SyntheticRigOptions rig;
  rig.num_images = num_images;
  rig.seed = seed;
  std::vector<SyntheticView> views;
  if (!MakeSyntheticViews(*truth, board, rig, &views, error)) return false;
  std::mt19937_64 random(seed);
  std::normal_distribution<double> noise(0.0, noise_px);
  std::vector<ImageMatches> images;
  for (SyntheticView& view : views) {
    for (Match& m : view.matches.matches) m.pixel += Eigen::Vector2d(noise(random), noise(random));
    images.push_back(view.matches);
  }
  const int width = truth->Width(), height = truth->Height();

  GenericCamera model;
  CalibrationReport report;
  if (!CalibrateMatches(board, width, height, images, calibrator, &model, &report, error)) {
    *error = "raycal failed on the synthetic " + camera_name + " camera: " + *error;
    return false;
  }
  result->camera = camera_name;
  result->knot_spacing_px = report.statistics.knot_spacing_px;
  result->curvature_penalty = report.statistics.curvature_penalty;
  result->lifting_xi = report.statistics.lifting_xi;
  result->poses = report.statistics.pose_anchor.empty()
                      ? "refined with the interpolant"
                      : "fixed by the " + report.statistics.pose_anchor + " model";
  for (const ImageStatistics& image : report.statistics.images) {
    if (image.role != "used") result->unused_images.push_back(image.name + ": " + image.reason);
  }
  const OpenCvModel family = TrueFamily(camera_name);
  result->opencv_model = OpenCvModelName(family);
  OpenCvCamera opencv;
  bool opencv_ok =
      FitOpenCvCamera(family, images, width, height, {}, &opencv, &result->opencv_error);
  // cv::fisheye cannot represent the 190-degree fisheye's boards beyond 90 degrees; OpenCV's
  // omnidirectional (Mei) model can, so it stands in as OpenCV's best model there.
  if (!opencv_ok && family != OpenCvModel::kOmnidir) {
    while (!result->opencv_error.empty() &&
           std::isspace(static_cast<unsigned char>(result->opencv_error.back()))) {
      result->opencv_error.pop_back();  // OpenCV's exception texts end with a newline
    }
    std::string omnidir_error;
    opencv_ok =
        FitOpenCvCamera(OpenCvModel::kOmnidir, images, width, height, {}, &opencv, &omnidir_error);
    result->opencv_error += opencv_ok ? "; omnidir fitted instead" : "; omnidir: " + omnidir_error;
    if (opencv_ok) result->opencv_model = OpenCvModelName(OpenCvModel::kOmnidir);
  }

  // The pixel set: lattice pixels inside the union of board regions that raycal calibrated and
  // the truth sees. Both models are measured on exactly these pixels.
  std::vector<BoardInterpolator> boards;
  for (const ImageMatches& image : images) boards.emplace_back(board, image);
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> raycal_pairs, opencv_pairs;
  double sum_rad_per_px = 0.0;
  for (double v = 0.0; v < height; v += step_px) {
    for (double u = 0.0; u < width; u += step_px) {
      const Eigen::Vector2d pixel(u, v);
      Eigen::Vector2d x;
      if (std::none_of(boards.begin(), boards.end(),
                       [&](const BoardInterpolator& b) { return b.Interpolate(pixel, &x); })) {
        continue;
      }
      Ray ray, true_ray, true_next;
      if (!model.Unproject(pixel, &ray) || !truth->Unproject(pixel, &true_ray) ||
          !truth->Unproject(pixel + Eigen::Vector2d(0.5, 0.0), &true_next)) {
        continue;
      }
      raycal_pairs.emplace_back(ray.direction, true_ray.direction);
      sum_rad_per_px +=
          2.0 * std::acos(std::clamp(true_ray.direction.dot(true_next.direction), -1.0, 1.0));
      Eigen::Vector3d direction;
      if (!opencv_ok) continue;
      if (opencv.Unproject(pixel, &direction)) {
        opencv_pairs.emplace_back(direction, true_ray.direction);
      } else {
        ++result->opencv_failed_pixels;
      }
    }
  }
  if (raycal_pairs.empty()) {
    *error =
        "raycal calibrated no pixel inside the boards of the synthetic " + camera_name + " camera.";
    return false;
  }
  const double rad_per_px = sum_rad_per_px / raycal_pairs.size();
  result->raycal = RayErrorOf(raycal_pairs, rad_per_px);
  result->opencv = RayErrorOf(opencv_pairs, rad_per_px);
  result->union_fraction =
      CompareWithTruth(model, *truth, board, images, step_px).union_calibrated_fraction;
  return true;
}

int RunSynthetic(const CalibratorOptions& calibrator, const std::string& camera, int num_images,
                 double noise_px, uint64_t seed, double step_px) {
  std::vector<std::string> cameras = {camera};
  if (camera == "all") cameras = {"pinhole", "fisheye", "hypercata"};
  std::printf("synthetic rig, %d images, noise %.3g px, seed %llu, lattice %.3g px\n", num_images,
              noise_px, static_cast<unsigned long long>(seed), step_px);
  std::printf("%-10s %-9s %9s %12s %10s %12s %10s %7s %8s\n", "camera", "opencv", "calibr.",
              "raycal deg", "raycal px", "opencv deg", "opencv px", "ratio", "target");
  bool all_met = true;
  for (const std::string& name : cameras) {
    SyntheticResult r;
    std::string error;
    if (!EvaluateSynthetic(calibrator, name, num_images, noise_px, seed, step_px, &r, &error)) {
      return Fail(kName, error);
    }
    // No OpenCV model fitted: not comparable, and not counted against the target.
    const bool comparable = r.opencv.num_pixels > 0;
    const double ratio = r.raycal.rms_angle_rad / r.opencv.rms_angle_rad;
    const bool met = ratio <= 1.5;
    all_met = all_met && (met || !comparable);
    std::printf("%-10s %-9s %8.1f%% %12.5f %10.4f %12.5f %10.4f %7.2f %8s\n", name.c_str(),
                r.opencv_model.c_str(), 100.0 * r.union_fraction, r.raycal.rms_angle_rad * kDeg,
                r.raycal.rms_px, r.opencv.rms_angle_rad * kDeg, r.opencv.rms_px, ratio,
                !comparable ? "n/a"
                : met       ? "met"
                            : "MISSED");
    std::printf(
        "  raycal interpolant: knot spacing %.0f px, curvature penalty %g, lifting xi %g; "
        "grid poses %s\n",
        r.knot_spacing_px, r.curvature_penalty, r.lifting_xi, r.poses.c_str());
    for (const std::string& unused : r.unused_images) {
      std::printf("  raycal did not use %s\n", unused.c_str());
    }
    if (!r.opencv_error.empty()) std::printf("  opencv: %s\n", r.opencv_error.c_str());
    if (r.opencv_failed_pixels > 0) {
      std::printf("  opencv has no ray at %d of %d pixels\n", r.opencv_failed_pixels,
                  r.raycal.num_pixels);
    }
  }
  std::printf("target raycal RMS <= 1.5 x OpenCV RMS: %s\n", all_met ? "met" : "missed");
  return 0;
}

// ---- real --------------------------------------------------------------------------------------

// The images of `dir` matching `pattern` that show the board, through the calibration job's
// input and detection rules (acquire/calibration_job.h).
bool DetectSet(const std::string& dir, const std::string& pattern, const Board& board,
               std::vector<ImageMatches>* images, int* width, int* height, std::string* error) {
  CalibrationInput input;
  input.set_dir = dir;
  input.glob = pattern;
  input.board_spec = board.ToSpec();
  CalibrationJob job;
  if (!job.Open(input, error) || !job.Detect(nullptr, error)) return false;
  for (size_t i = 0; i < job.detections().size(); ++i) {
    std::string reason;
    if (!job.Usable(i, &reason))
      std::printf("  %s: %s, left out\n", job.detections()[i].filename.c_str(), reason.c_str());
  }
  *images = job.UsableMatches();
  *width = job.width();
  *height = job.height();
  if (images->size() < 4) {
    *error = "only " + std::to_string(images->size()) + " images of " + dir + " matching '" +
             pattern + "' show the board " + board.ToSpec() +
             "; at least 4 are needed to train and hold out.";
    return false;
  }
  return true;
}

// Accumulates per-point errors into one RMS over points.
struct RmsSum {
  double sum_sq = 0.0;
  int count = 0;
  // The finite errors, those with keep[i] only when keep is given.
  void Add(const std::vector<double>& errors, const std::vector<bool>* keep = nullptr) {
    for (size_t i = 0; i < errors.size(); ++i) {
      if (!std::isfinite(errors[i]) || (keep != nullptr && !(*keep)[i])) continue;
      sum_sq += errors[i] * errors[i];
      ++count;
    }
  }
  void Add(const RmsSum& other) {
    sum_sq += other.sum_sq;
    count += other.count;
  }
  double Rms() const {
    return count > 0 ? std::sqrt(sum_sq / count) : std::numeric_limits<double>::quiet_NaN();
  }
};

struct MethodRow {
  std::string method;
  std::vector<double> train_rms, held_out_rms;  // per fold
  std::vector<std::string> notes;
  RmsSum all_held_out;
  RmsSum common_held_out;  // over the held-out points raycal projects
};

// The reprojection error in pixels of each of image's points with the model fixed and the pose
// cam_from_board; NaN where the model does not project the point (with the model's extended reach,
// as `raycal project` answers by default: calib/generic_camera.h).
std::vector<double> ReprojectionErrors(const GenericCamera& model, const ImageMatches& image,
                                       const Eigen::Isometry3d& cam_from_board) {
  std::vector<double> errors;
  GenericCamera::ProjectOptions extended;
  extended.reach = Reach::kExtended;
  for (const Match& m : image.matches) {
    Eigen::Vector2d pixel;
    const Eigen::Vector3d x(m.x_in_board.x(), m.x_in_board.y(), 0.0);
    errors.push_back(model.Project(cam_from_board * x, extended, &pixel)
                         ? (pixel - m.pixel).norm()
                         : std::numeric_limits<double>::quiet_NaN());
  }
  return errors;
}

int RunReal(const CalibratorOptions& calibrator, const std::string& dir, const std::string& pattern,
            const std::string& board_spec, int holdout, int folds, const std::string& model_opencv,
            double focal_guess_px) {
  Board board;
  std::string error;
  if (!ParseBoardSpec(board_spec, &board, &error)) return Fail(kName, error);
  std::vector<OpenCvModel> models;
  if (model_opencv == "best" || model_opencv == "all") {
    models = {OpenCvModel::kPinhole, OpenCvModel::kRational, OpenCvModel::kFisheye,
              OpenCvModel::kOmnidir};
  } else {
    OpenCvModel m;
    if (!ParseOpenCvModel(model_opencv, &m)) {
      return Fail(kName, "unknown --model-opencv '" + model_opencv +
                             "'; use pinhole, rational, fisheye, omnidir or best.");
    }
    models = {m};
  }
  std::vector<ImageMatches> images;
  int width = 0, height = 0;
  if (!DetectSet(dir, pattern, board, &images, &width, &height, &error)) return Fail(kName, error);
  const int n = static_cast<int>(images.size());
  // Fold of each image: K interleaved folds, or one split holding out `holdout` spread images.
  std::vector<int> fold_of(n, -1);
  int num_folds = folds;
  if (holdout > 0) {
    if (holdout >= n - 2) {
      return Fail(kName, "--holdout " + std::to_string(holdout) + " leaves fewer than 3 of " +
                             std::to_string(n) + " images to train on.");
    }
    num_folds = 1;
    for (int j = 0; j < holdout; ++j) fold_of[static_cast<int>((j + 0.5) * n / holdout)] = 0;
  } else {
    if (folds < 2 || folds > n) {
      return Fail(
          kName, "--folds must be between 2 and the number of images (" + std::to_string(n) + ").");
    }
    for (int i = 0; i < n; ++i) fold_of[i] = i % folds;
  }
  std::printf("%s (%s): %d images with the board, %dx%d, %d fold(s)\n", dir.c_str(),
              pattern.c_str(), n, width, height, num_folds);

  std::vector<MethodRow> rows(1 + models.size());
  rows[0].method = "raycal";
  for (size_t k = 0; k < models.size(); ++k)
    rows[k + 1].method = "opencv " + OpenCvModelName(models[k]);
  OpenCvFitOptions fit_options;
  fit_options.focal_guess_px = focal_guess_px;
  for (int fold = 0; fold < num_folds; ++fold) {
    std::vector<ImageMatches> train, held_out;
    for (int i = 0; i < n; ++i) (fold_of[i] == fold ? held_out : train).push_back(images[i]);
    // Per held-out image, the points raycal projects: the common points of the comparison.
    std::vector<std::vector<bool>> raycal_projects(held_out.size());
    for (size_t i = 0; i < held_out.size(); ++i) {
      raycal_projects[i].assign(held_out[i].matches.size(), false);
    }
    // raycal.
    {
      MethodRow& row = rows[0];
      GenericCamera model;
      CalibrationReport report;
      RmsSum held;
      if (CalibrateMatches(board, width, height, train, calibrator, &model, &report, &error)) {
        for (size_t i = 0; i < held_out.size(); ++i) {
          const ImageMatches& image = held_out[i];
          ImageStatistics stats;
          Eigen::Isometry3d pose;
          if (EvaluateHeldOutImage(model, image, &stats, &pose, &error)) {
            const std::vector<double> errors = ReprojectionErrors(model, image, pose);
            held.Add(errors);
            for (size_t p = 0; p < errors.size(); ++p) {
              raycal_projects[i][p] = std::isfinite(errors[p]);
            }
            if (stats.num_not_projected > 0) {
              row.notes.push_back(image.name + ": " + std::to_string(stats.num_not_projected) +
                                  " points outside the calibrated region");
            }
          } else {
            row.notes.push_back(error);
          }
        }
        row.train_rms.push_back(report.statistics.rms_reprojection_px);
      } else {
        row.train_rms.push_back(std::numeric_limits<double>::quiet_NaN());
        row.notes.push_back("fold " + std::to_string(fold) + ": " + error);
      }
      row.held_out_rms.push_back(held.Rms());
      row.all_held_out.Add(held);
      row.common_held_out.Add(held);
    }
    for (size_t k = 0; k < models.size(); ++k) {
      MethodRow& row = rows[k + 1];
      OpenCvCamera camera;
      RmsSum held, common;
      if (FitOpenCvCamera(models[k], train, width, height, fit_options, &camera, &error)) {
        for (size_t i = 0; i < held_out.size(); ++i) {
          std::vector<double> errors;
          if (EvaluateOpenCvHeldOut(camera, held_out[i], &errors, &error)) {
            held.Add(errors);
            common.Add(errors, &raycal_projects[i]);
          } else {
            row.notes.push_back(error);
          }
        }
        row.train_rms.push_back(camera.train_rms_px);
      } else {
        row.train_rms.push_back(std::numeric_limits<double>::quiet_NaN());
        row.notes.push_back("fold " + std::to_string(fold) + ": " + error);
      }
      row.held_out_rms.push_back(held.Rms());
      row.all_held_out.Add(held);
      row.common_held_out.Add(common);
    }
  }

  std::printf("%-18s %5s %12s %15s\n", "method", "fold", "train px", "held-out px");
  for (const MethodRow& row : rows) {
    for (int fold = 0; fold < num_folds; ++fold) {
      std::printf("%-18s %5d %12.4f %15.4f\n", row.method.c_str(), fold, row.train_rms[fold],
                  row.held_out_rms[fold]);
    }
  }
  // "common": the held-out points raycal projects (OpenCV's models extrapolate beyond the
  // training boards' union; raycal's calibrated region ends there), the fair comparison.
  std::printf("\n%-18s %15s %10s %15s %10s\n", "method", "held-out px", "points", "common px",
              "points");
  const MethodRow* best = nullptr;
  for (size_t k = 0; k < rows.size(); ++k) {
    const MethodRow& row = rows[k];
    std::printf("%-18s %15.4f %10d %15.4f %10d\n", row.method.c_str(), row.all_held_out.Rms(),
                row.all_held_out.count, row.common_held_out.Rms(), row.common_held_out.count);
    if (k > 0 && row.common_held_out.count > 0 &&
        (best == nullptr || row.common_held_out.Rms() < best->common_held_out.Rms())) {
      best = &row;
    }
  }
  if (best != nullptr) {
    std::printf(
        "best OpenCV model: %s; raycal / best = %.2f on the common points (%.2f against "
        "its error on all points)\n",
        best->method.c_str(), rows[0].common_held_out.Rms() / best->common_held_out.Rms(),
        rows[0].all_held_out.Rms() / best->all_held_out.Rms());
  }
  for (const MethodRow& row : rows) {
    for (const std::string& note : row.notes) {
      std::printf("  note (%s): %s\n", row.method.c_str(), note.c_str());
    }
  }
  return 0;
}

}  // namespace

int RunEvaluate(int argc, char** argv) {
  auto app = MakeApp(kName,
                     "Measure raycal against OpenCV's parametric calibrations: on the synthetic "
                     "rig against ground truth rays, on real image sets by held-out reprojection "
                     "error (docs/evaluation.md).");
  app->require_subcommand(1);
  CLI::App* synthetic = app->add_subcommand(
      "synthetic",
      "angular ray error against the truth, raycal vs the true family fitted by OpenCV");
  std::string camera = "pinhole";
  int num_images = 20;
  double noise_px = 0.3;
  uint64_t seed = 1;
  double step_px = 4.0;
  synthetic->add_option("--camera", camera, "pinhole, fisheye, hypercata or all")
      ->check(CLI::IsMember({"pinhole", "fisheye", "hypercata", "all"}))
      ->capture_default_str();
  synthetic->add_option("--images", num_images, "number of synthetic views")
      ->check(CLI::Range(4, 1000))
      ->capture_default_str();
  synthetic
      ->add_option("--noise-px,--noise", noise_px,
                   "Gaussian noise sigma added to the exact board point positions, pixels "
                   "(--noise: the same, kept for scripts)")
      ->check(CLI::Range(0.0, 10.0))
      ->capture_default_str();
  synthetic->add_option("--seed", seed, "seed of the poses and the noise")->capture_default_str();
  synthetic->add_option("--step", step_px, "pixel lattice step of the error, pixels")
      ->check(CLI::Range(1.0, 64.0))
      ->capture_default_str();

  CLI::App* real = app->add_subcommand(
      "real", "held-out reprojection error on a folder of real images, raycal vs OpenCV");
  std::string dir, pattern = "*", board_spec, model_opencv = "best";
  int holdout = 0, folds = 4;
  double focal_guess_px = 0.0;
  real->add_option("SET_DIR", dir, "folder of images of one camera")->required();
  real->add_option("--board", board_spec, "board SPEC, e.g. checkerboard:9x6:0.025")->required();
  real->add_option("--glob", pattern, "only image files whose name matches this pattern")
      ->capture_default_str();
  real->add_option("--holdout", holdout, "one split: hold out N images spread over the set")
      ->check(CLI::PositiveNumber);
  real->add_option("--folds", folds, "K interleaved folds (ignored with --holdout)")
      ->capture_default_str();
  real->add_option("--model-opencv", model_opencv,
                   "pinhole (5 terms), rational, fisheye, omnidir, or best (all of them)")
      ->capture_default_str();
  real->add_option("--focal-guess", focal_guess_px,
                   "initial focal length for OpenCV's fisheye, pixels (0 = max(W, H) / pi)")
      ->capture_default_str();
  // The interpolant's candidates (calib/calibrator.h), for studies of its selection.
  CalibratorOptions calibrator;
  for (CLI::App* sub : {synthetic, real}) {
    sub->add_option("--knot-spacing-fractions", calibrator.knot_spacing_fractions,
                    "candidate knot spacings of the interpolant, fractions of max(W, H)")
        ->check(CLI::Range(1e-3, 1.0))
        ->capture_default_str();
    sub->add_option("--curvature-penalties", calibrator.curvature_penalties,
                    "candidate curvature penalties of the interpolant (dimensionless)")
        ->check(CLI::PositiveNumber)
        ->capture_default_str();
    sub->add_option(
           "--lifting-xis", calibrator.lifting_xis,
           "liftings xi of the interpolant's scale: the first one the directions admit is used "
           "(calib/calibrator.h)")
        ->check(CLI::NonNegativeNumber)
        ->capture_default_str();
  }
  if (const int code = ParseCommandLine(*app, argc, argv); code >= 0) return code;
  if (synthetic->parsed()) {
    return RunSynthetic(calibrator, camera, num_images, noise_px, seed, step_px);
  }
  return RunReal(calibrator, dir, pattern, board_spec, holdout, folds, model_opencv,
                 focal_guess_px);
}

}  // namespace raycal
