// `raycal evaluate noncentral`: the paper's experiments on central and non-central models
// (Ramalingam, Sturm, Lodha 2005, section 4: Tables 3 and 4) on rendered images of the synthetic
// spherical mirror, fisheye and central catadioptric cameras. Method and measured tables:
// docs/evaluation.md, "Central and non-central models".
#include <Eigen/SVD>
#include <cstdio>
#include <map>
#include <memory>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "acquire/calibration_job.h"
#include "calib/calibrator.h"
#include "calib/ground_truth_error.h"
#include "calib/model_selection.h"
#include "tools/command.h"
#include "tools/evaluate_synthetic.h"

namespace raycal {
namespace {

constexpr char kName[] = "evaluate noncentral";
constexpr double kDeg = 180.0 / std::numbers::pi;

struct NoncentralOptions {
  std::vector<std::string> cameras = {"spherecata", "fisheye", "hypercata"};
  std::string board_spec = "checkerboard:7x5:0.04";
  int images = 16;            // views of the chains plan
  int turntable_images = 14;  // views of the turntable plan (the paper's fisheye: 14)
  uint64_t seed = 1;
  int folds = 3;
  RenderOptions render;
};

// One kind's calibration of one image set.
struct KindFit {
  bool ok = false;
  std::string error;
  CalibrationStatistics statistics;
  GroundTruthError truth;
  double circle_rms_m = std::numeric_limits<double>::quiet_NaN();  // turntable sets
  int circle_points = 0;  // board points with a circle (seen in 4 poses or more)
  int grids = 0;          // used grids
};

// The least-squares circle through 3D points (metres): the plane by SVD, then the circle in it
// (algebraic fit refined by Gauss-Newton on the geometric distance). Adds each point's distance to
// the circle (out of the plane and radially) to *sum_sq; returns the number of points added.
int CircleFitResiduals(const std::vector<Eigen::Vector3d>& x, double* sum_sq) {
  const int n = static_cast<int>(x.size());
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : x) centroid += p;
  centroid /= n;
  Eigen::MatrixXd centred(n, 3);
  for (int i = 0; i < n; ++i) centred.row(i) = (x[i] - centroid).transpose();
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(centred, Eigen::ComputeThinV);
  const Eigen::Vector3d e1 = svd.matrixV().col(0), e2 = svd.matrixV().col(1),
                        normal = svd.matrixV().col(2);
  std::vector<Eigen::Vector2d> q(n);
  std::vector<double> height(n);
  Eigen::MatrixXd a(n, 3);
  Eigen::VectorXd b(n);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d d = x[i] - centroid;
    q[i] = {d.dot(e1), d.dot(e2)};
    height[i] = d.dot(normal);
    a.row(i) << 2.0 * q[i].x(), 2.0 * q[i].y(), 1.0;
    b[i] = q[i].squaredNorm();
  }
  const Eigen::Vector3d kasa = a.colPivHouseholderQr().solve(b);
  Eigen::Vector2d centre = kasa.head<2>();
  double radius = std::sqrt(std::max(0.0, kasa[2] + centre.squaredNorm()));
  for (int iteration = 0; iteration < 20; ++iteration) {
    Eigen::MatrixXd j(n, 3);
    Eigen::VectorXd r(n);
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector2d d = q[i] - centre;
      const double rho = std::max(d.norm(), 1e-12);
      r[i] = rho - radius;
      j.row(i) << -d.x() / rho, -d.y() / rho, -1.0;
    }
    const Eigen::Vector3d step = (j.transpose() * j).ldlt().solve(-j.transpose() * r);
    if (!step.allFinite()) break;
    centre += step.head<2>();
    radius += step[2];
    if (step.norm() < 1e-12) break;
  }
  for (int i = 0; i < n; ++i) {
    const double radial = (q[i] - centre).norm() - radius;
    *sum_sq += radial * radial + height[i] * height[i];
  }
  return n;
}

// The paper's Table 4 measure: every board point's positions over the used turntable grids
// (cam_from_board * point) fitted by a circle; the RMS distance to the circles, metres.
void TurntableCircles(const std::vector<ImageMatches>& images, const CalibrationReport& report,
                      KindFit* fit) {
  std::map<int, Eigen::Vector2d> points;  // point id -> board coordinates, metres
  std::vector<Eigen::Isometry3d> poses;
  for (size_t i = 0; i < images.size() && i < report.state.size(); ++i) {
    if (report.state[i] != ImageState::kUsed) continue;
    poses.push_back(report.cam_from_board[i]);
    for (const Match& m : images[i].matches) points[m.point_id] = m.x_in_board;
  }
  fit->grids = static_cast<int>(poses.size());
  if (poses.size() < 4) return;
  double sum_sq = 0.0;
  int count = 0;
  for (const auto& [id, x_in_board] : points) {
    std::vector<Eigen::Vector3d> x;
    for (const Eigen::Isometry3d& pose : poses) x.push_back(BoardPointInCam(pose, x_in_board));
    count += CircleFitResiduals(x, &sum_sq);
    ++fit->circle_points;
  }
  if (count > 0) fit->circle_rms_m = std::sqrt(sum_sq / count);
}

KindFit FitKind(CameraKind kind, const AnalyticCamera& truth, const Board& board,
                const std::vector<ImageMatches>& images, bool turntable) {
  KindFit fit;
  CalibratorOptions options;
  options.kind = kind;
  GenericCamera model;
  CalibrationReport report;
  fit.ok = CalibrateMatches(board, truth.Width(), truth.Height(), images, options, &model, &report,
                            &fit.error);
  if (!fit.ok) return fit;
  fit.statistics = report.statistics;
  fit.truth = CompareWithTruth(model, truth, board, images);
  if (turntable) TurntableCircles(images, report, &fit);
  return fit;
}

std::string Number(double value, const char* format) {
  if (!std::isfinite(value)) return "-";
  char text[32];
  std::snprintf(text, sizeof(text), format, value);
  return text;
}

int Run(const NoncentralOptions& options) {
  std::string error;
  Board board;
  if (!ParseBoardSpec(options.board_spec, &board, &error)) return Fail(kName, error);
  std::printf(
      "renders (supersample %d, blur %.3g px, noise %.3g grey levels) of %s, raycal's detector; "
      "chains plan of %d views, turntable plan of %d views, seed %llu; model selection %d-fold\n",
      options.render.supersample, options.render.blur_sigma_px, options.render.noise_sigma,
      board.ToSpec().c_str(), options.images, options.turntable_images,
      static_cast<unsigned long long>(options.seed), options.folds);
  std::ostringstream table3, table4, selection, notes;
  table3 << "Table 3 (chains plan; RMS of the bundle adjustment's ray-to-point distances; truth: "
            "rays against the true camera over the calibrated part of the boards' union)\n";
  table3 << "camera      model       images  rays    points  RMS %scene  RMS mm    RMS px    "
            "truth deg   truth mm   calibrated of union\n";
  table4 << "Table 4 (turntable plan; RMS distance of the grid points' recovered positions to "
            "their least-squares circles)\n";
  table4 << "camera      model       grids  points  circle RMS %scene  circle RMS mm\n";
  selection << "--model auto (" << options.folds << "-fold held-out reprojection error, chains "
            << "plan)\n";
  selection << "camera      chosen      central px (common, predicted)  axial px (common, "
               "predicted)    noncentral px (common, predicted)\n";
  for (const std::string& name : options.cameras) {
    const std::unique_ptr<AnalyticCamera> truth = MakeAnalyticCamera(name, 0, 0, &error);
    if (!truth) return Fail(kName, error);
    const std::unique_ptr<BoardRenderer> renderer =
        BoardRenderer::Create(*truth, board, options.render, &error);
    if (!renderer) return Fail(kName, error);
    for (const bool turntable : {false, true}) {
      SyntheticOptions synthetic;
      synthetic.board_spec = options.board_spec;
      synthetic.num_images = turntable ? options.turntable_images : options.images;
      synthetic.plan = turntable ? PosePlan::kTurntable : PosePlan::kOverlappingChains;
      synthetic.input = SyntheticInput::kRender;
      synthetic.render = options.render;
      SyntheticImages images;
      std::fprintf(stderr, "raycal %s: %s, %s plan: rendering and detecting %d views\n", kName,
                   name.c_str(), turntable ? "turntable" : "chains", synthetic.num_images);
      if (!MakeSyntheticImages(*truth, board, synthetic, options.seed, renderer.get(), &images,
                               &error))
        return Fail(kName, name + ": " + error);
      for (const std::string& missed : images.missed) {
        notes << "  " << name << (turntable ? ", turntable" : ", chains") << ": " << missed
              << ", left out\n";
      }
      for (const CameraKind kind :
           {CameraKind::kCentral, CameraKind::kAxial, CameraKind::kNonCentral}) {
        std::fprintf(stderr, "raycal %s: %s, %s plan: calibrating the %s model on %zu images\n",
                     kName, name.c_str(), turntable ? "turntable" : "chains",
                     CameraKindName(kind).c_str(), images.images.size());
        const KindFit fit = FitKind(kind, *truth, board, images.images, turntable);
        char line[320];
        if (!fit.ok) {
          std::snprintf(line, sizeof(line), "%-11s %-11s failed: %s\n", name.c_str(),
                        CameraKindName(kind).c_str(), fit.error.c_str());
          (turntable ? table4 : table3) << line;
          continue;
        }
        const CalibrationStatistics& s = fit.statistics;
        if (turntable) {
          std::snprintf(line, sizeof(line), "%-11s %-11s %-6d %-7d %-18s %s\n", name.c_str(),
                        CameraKindName(kind).c_str(), fit.grids, fit.circle_points,
                        Number(100.0 * fit.circle_rms_m / s.scene_size_m, "%.4f").c_str(),
                        Number(1e3 * fit.circle_rms_m, "%.4f").c_str());
          table4 << line;
        } else {
          std::snprintf(line, sizeof(line),
                        "%-11s %-11s %2d/%-4d %-7d %-7d %-11.5f %-9.4f %-9.4f %-11.4f %-10.3f "
                        "%.1f%%\n",
                        name.c_str(), CameraKindName(kind).c_str(), s.num_images_used,
                        static_cast<int>(images.images.size()), s.num_rays, s.num_points,
                        s.RmsDistancePercent(), 1e3 * s.rms_distance_m, s.rms_reprojection_px,
                        fit.truth.rms_angle_rad * kDeg, 1e3 * fit.truth.rms_distance_m,
                        100.0 * fit.truth.union_calibrated_fraction);
          table3 << line;
        }
      }
      if (turntable) continue;
      CalibratorOptions calibrator;
      calibrator.progress = [&name](const std::string& line) {
        std::fprintf(stderr, "raycal %s: %s: %s\n", kName, name.c_str(), line.c_str());
      };
      ModelSelectionOptions select;
      select.folds = options.folds;
      ModelSelectionEvidence evidence;
      if (!SelectCameraKind(board, truth->Width(), truth->Height(), images.images, calibrator,
                            select, &evidence, &error)) {
        selection << name << ": no choice: " << error << "\n";
        continue;
      }
      std::string row = name + std::string(12 - std::min<size_t>(11, name.size()), ' ');
      row += CameraKindName(evidence.chosen);
      row.resize(24, ' ');
      for (const KindEvidence& k : evidence.kinds) {
        std::string cell = !k.fitted ? "not fitted"
                                     : Number(k.held_out_rms_px, "%.4f") + " (" +
                                           Number(k.common_rms_px, "%.4f") + ", " +
                                           std::to_string(k.predicted_points) + "/" +
                                           std::to_string(k.held_out_points) + ")";
        cell.resize(32, ' ');
        row += cell;
      }
      selection << row << "  " << evidence.cpu_seconds << " s CPU\n";
    }
  }
  std::printf("\n%s\n%s\n%s", table3.str().c_str(), table4.str().c_str(), selection.str().c_str());
  return 0;
}

}  // namespace

EvaluateSubcommand AddEvaluateNoncentral(CLI::App* evaluate) {
  auto options = std::make_shared<NoncentralOptions>();
  CLI::App* app = evaluate->add_subcommand(
      "noncentral",
      "the paper's Tables 3 and 4 on renders of the spherical mirror, fisheye and central "
      "catadioptric cameras: the central, axial and non-central models' bundle adjustment residual "
      "(% of the scene size), their rays against the truth, the turntable sequence's circle fits, "
      "and the kind --model auto picks (docs/evaluation.md)");
  app->add_option("--cameras", options->cameras,
                  "comma-separated: spherecata, fisheye, hypercata (or any camera of `raycal "
                  "render` but rig)")
      ->delimiter(',')
      ->check(CLI::IsMember(
          {"pinhole", "wavy", "window", "fisheye", "hypercata", "spherecata", "rig3"}))
      ->capture_default_str();
  app->add_option("--board", options->board_spec, "board SPEC")->capture_default_str();
  app->add_option("--images", options->images, "views of the chains plan (Table 3, auto)")
      ->check(CLI::Range(5, 200))
      ->capture_default_str();
  app->add_option("--turntable-images", options->turntable_images,
                  "views of the turntable plan (Table 4)")
      ->check(CLI::Range(4, 200))
      ->capture_default_str();
  app->add_option("--seed", options->seed, "seed of the pose plans and the image noise")
      ->capture_default_str();
  app->add_option("--folds", options->folds, "folds of the model selection")
      ->check(CLI::Range(2, 20))
      ->capture_default_str();
  app->add_option("--supersample", options->render.supersample, "K x K rays per pixel")
      ->check(CLI::Range(1, 8))
      ->capture_default_str();
  app->add_option("--noise-grey", options->render.noise_sigma,
                  "Gaussian image noise sigma, grey levels of 0..255")
      ->check(CLI::Range(0.0, 50.0))
      ->capture_default_str();
  app->add_option("--blur", options->render.blur_sigma_px, "Gaussian blur sigma, pixels")
      ->check(CLI::Range(0.0, 10.0))
      ->capture_default_str();
  return {app, [options] { return Run(*options); }};
}

}  // namespace raycal
