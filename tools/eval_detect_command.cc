// raycal eval-detect: measures the detectors against ground truth (images rendered by the synthetic
// rig's renderer, acquire/render/renderer.h, or a set written by `raycal render`) and against
// OpenCV's findChessboardCornersSB on real image sets. Prints one markdown table per part; the
// numbers of docs/evaluation.md's "Detection" section come from it.
#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "acquire/detector.h"
#include "acquire/render/ground_truth.h"
#include "acquire/render/renderer.h"
#include "calib/synthetic/analytic_camera.h"
#include "calib/synthetic/synthetic_rig.h"
#include "drivers/replay/image_folder.h"
#include "tools/command.h"

namespace raycal {
namespace {

std::vector<std::string> Split(const std::string& text) {
  std::vector<std::string> parts;
  std::stringstream stream(text);
  for (std::string part; std::getline(stream, part, ',');)
    if (!part.empty()) parts.push_back(part);
  return parts;
}

struct ErrorStats {
  std::vector<double> errors_px;
  int images = 0, full_view_images = 0, found_full_view = 0, complete_full_view = 0, unseen = 0;
  double seconds = 0;
};

void PrintSyntheticHeader() {
  std::printf(
      "\n# synthetic: detected points against the exact projections of the same board points (by "
      "id, up to the board's lattice symmetries); full view = images whose truth sees every board "
      "point; found / complete = those with the board found / with every point found; unseen = "
      "detected points the truth does not see; CPU s/image = detection's CPU time on one "
      "thread\n\n");
  std::printf(
      "| camera | board | condition | mode | images | full view | found | complete | points "
      "| unseen | RMS px | p95 px | max px | CPU s/image |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
}

void PrintSyntheticRow(const std::string& label, const ErrorStats& stats) {
  std::vector<double> sorted = stats.errors_px;
  std::sort(sorted.begin(), sorted.end());
  double sum = 0;
  for (double e : sorted) sum += e * e;
  const size_t n = sorted.size();
  const double rms = n == 0 ? NAN : std::sqrt(sum / n);
  const double p95 =
      n == 0 ? NAN : sorted[static_cast<size_t>(std::ceil(0.95 * n)) - 1];  // nearest rank
  const double max = n == 0 ? NAN : sorted.back();
  auto percent = [&](int count) {
    return stats.full_view_images > 0 ? 100.0 * count / stats.full_view_images : NAN;
  };
  std::printf("| %s | %d | %d | %.1f%% | %.1f%% | %zu | %d | %.4f | %.4f | %.4f | %.3f |\n",
              label.c_str(), stats.images, stats.full_view_images, percent(stats.found_full_view),
              percent(stats.complete_full_view), n, stats.unseen, rms, p95, max,
              stats.images > 0 ? stats.seconds / stats.images : NAN);
  std::fflush(stdout);
}

// CPU time of the calling thread, seconds: detection times that do not depend on the machine's
// other load (the detectors run on this thread alone, OpenCV's thread pool being set to one).
double ThreadCpuSeconds() {
  timespec now{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &now);
  return now.tv_sec + 1e-9 * now.tv_nsec;
}

// Detects the board in every frame (image_of(i) gives frame i's image) with the full and the live
// detector and prints one row for each. Returns the exit code.
int EvaluateFrames(const std::string& label, const Board& board,
                   const std::vector<GroundTruthFrame>& frames,
                   const std::function<bool(size_t, cv::Mat*, std::string*)>& image_of) {
  std::string error;
  DetectorOptions live_options;
  live_options.live = true;
  std::unique_ptr<Detector> full_detector = MakeDetector(board, {}, &error);
  std::unique_ptr<Detector> live_detector =
      full_detector ? MakeDetector(board, live_options, &error) : nullptr;
  if (!full_detector || !live_detector) return Fail("eval-detect", error);
  ErrorStats full, live;
  for (size_t i = 0; i < frames.size(); ++i) {
    cv::Mat image;
    if (!image_of(i, &image, &error)) return Fail("eval-detect", error);
    const bool full_view = std::all_of(frames[i].points.begin(), frames[i].points.end(),
                                       [](const GroundTruthPoint& p) { return p.visible; });
    for (auto [detector, stats] :
         {std::pair{full_detector.get(), &full}, std::pair{live_detector.get(), &live}}) {
      Detection detection;
      const double start = ThreadCpuSeconds();
      if (!detector->Detect(image, &detection, &error))
        return Fail("eval-detect", frames[i].file + ": " + error);
      stats->seconds += ThreadCpuSeconds() - start;
      ++stats->images;
      stats->full_view_images += full_view;
      stats->found_full_view += full_view && detection.found();
      stats->complete_full_view +=
          full_view && static_cast<int>(detection.points.size()) == board.NumPoints();
      const DetectionScore score = ScoreDetection(board, frames[i], detection);
      stats->errors_px.insert(stats->errors_px.end(), score.errors_px.begin(),
                              score.errors_px.end());
      stats->unseen += score.unseen;
    }
  }
  PrintSyntheticRow(label + " | full", full);
  PrintSyntheticRow(label + " | live", live);
  return 0;
}

struct Condition {
  const char* name;
  double noise_sigma;    // grey levels
  double blur_sigma_px;  // pixels
};
constexpr Condition kConditions[] = {{"clean", 0.0, 0.0}, {"noisy", 1.5, 0.6}};

// Renders the views `raycal render CAMERA --board SPEC --images N --seed S` makes, in memory, under
// each condition, and evaluates them.
int EvaluateSynthetic(const std::vector<std::string>& cameras,
                      const std::vector<std::string>& boards, int num_images, uint64_t seed,
                      int supersample) {
  std::string error;
  Board board;
  for (const std::string& camera_name : cameras) {
    if (!MakeAnalyticCamera(camera_name, 0, 0, &error))
      return Fail("eval-detect", "--cameras: " + error);
  }
  for (const std::string& spec : boards) {
    if (!ParseBoardSpec(spec, &board, &error)) return Fail("eval-detect", "--boards: " + error);
  }
  PrintSyntheticHeader();
  for (const std::string& camera_name : cameras) {
    const std::unique_ptr<AnalyticCamera> camera = MakeAnalyticCamera(camera_name, 0, 0, &error);
    for (const std::string& spec : boards) {
      if (!ParseBoardSpec(spec, &board, &error)) return Fail("eval-detect", "--boards: " + error);
      SyntheticRigOptions rig;
      rig.num_images = num_images;
      rig.seed = seed;
      std::vector<SyntheticView> views;
      if (!MakeSyntheticViews(*camera, board, rig, &views, &error)) {
        return Fail("eval-detect", camera_name + " " + spec + ": " + error);
      }
      std::vector<GroundTruthFrame> frames;
      for (const SyntheticView& view : views)
        frames.push_back(MakeGroundTruthFrame(*camera, board, view));
      for (const Condition& condition : kConditions) {
        RenderOptions options;
        options.supersample = supersample;
        options.noise_sigma = condition.noise_sigma;
        options.blur_sigma_px = condition.blur_sigma_px;
        options.seed = seed;
        const std::unique_ptr<BoardRenderer> renderer =
            BoardRenderer::Create(*camera, board, options, &error);
        if (!renderer) return Fail("eval-detect", error);
        auto render = [&](size_t i, cv::Mat* image, std::string*) {
          *image = renderer->Render(views[i].cam_from_board, static_cast<int>(i));
          return true;
        };
        const std::string label = camera_name + " | " + spec + " | " + condition.name;
        if (int code = EvaluateFrames(label, board, frames, render); code != 0) return code;
      }
    }
  }
  return 0;
}

// Evaluates a set written by `raycal render` against its gt/ folder.
int EvaluateRenderedSet(const std::string& dir) {
  std::string error;
  GroundTruth truth;
  if (!ReadGroundTruth(dir, &truth, &error)) {
    return Fail("eval-detect",
                "--set " + dir + " is not a set written by `raycal render`: " + error);
  }
  Board board;
  if (!ParseBoardSpec(truth.board_spec, &board, &error)) {
    return Fail("eval-detect", dir + "/gt/poses.json: " + error);
  }
  auto read = [&](size_t i, cv::Mat* image, std::string* error) {
    const std::string path = dir + "/" + truth.frames[i].file;
    if (const Status status = ReadFrameImage(path, image); !status.ok()) {
      *error = status.message() + "; re-render the set with `raycal render`";
      return false;
    }
    return true;
  };
  PrintSyntheticHeader();
  return EvaluateFrames(truth.camera_name + " | " + truth.board_spec + " | set " + dir, board,
                        truth.frames, read);
}

struct RealSet {
  std::string folder, prefix, spec;
};

// Board x and y axes in the image, unit vectors, from a complete detection.
std::pair<Eigen::Vector2d, Eigen::Vector2d> Axes(const Board& board, const Detection& detection) {
  const int cols = board.PointCols(), rows = board.PointRows();
  auto at = [&](int id) { return detection.points[id].pixel; };
  const Eigen::Vector2d x =
      at(cols - 1) - at(0) + at(board.NumPoints() - 1) - at((rows - 1) * cols);
  const Eigen::Vector2d y =
      at((rows - 1) * cols) - at(0) + at(board.NumPoints() - 1) - at(cols - 1);
  return {x.normalized(), y.normalized()};
}

int EvaluateReal(const std::string& datasets) {
  const RealSet sets[] = {{"opencv_stereo_chess", "left", "checkerboard:9x6:0.025"},
                          {"opencv_stereo_chess", "right", "checkerboard:9x6:0.025"},
                          {"ros_fisheye_mono", "left", "checkerboard:8x6:0.03"},
                          {"opencv_charuco_tutorial", "img", "charuco:5x7:0.04:0.02:DICT_6X6_250"}};
  // Every set is looked for before anything is printed.
  for (const RealSet& set : sets) {
    if (std::error_code ec; !std::filesystem::is_directory(datasets + "/" + set.folder, ec))
      return Fail("eval-detect",
                  "the real set " + set.folder + " is missing from --datasets " + datasets +
                      "; give the folder of the real sets (docs/evaluation.md) or --no-real");
  }
  std::printf(
      "\n# real sets: images with the board found and points, raycal (full mode) vs OpenCV "
      "findChessboardCornersSB (CALIB_CB_EXHAUSTIVE | CALIB_CB_ACCURACY); pairs = stereo pairs "
      "(leftNN, rightNN) whose numbering agrees (board axes within 90 degrees in both images), "
      "for raycal and for OpenCV's own numbering\n\n");
  std::printf("| set | images | found | points | SB found | SB points | pairs | SB pairs |\n");
  std::printf("|---|---|---|---|---|---|---|---|\n");
  using Axes2 = std::pair<Eigen::Vector2d, Eigen::Vector2d>;
  std::map<std::string, Axes2> left_axes, left_sb_axes;  // by image number
  for (const RealSet& set : sets) {
    const std::string dir = datasets + "/" + set.folder;
    std::vector<std::string> files;
    if (Status status = ListImageFiles(dir, &files); !status.ok())
      return Fail("eval-detect", status.message());
    std::string error;
    Board board;
    std::unique_ptr<Detector> detector =
        ParseBoardSpec(set.spec, &board, &error) ? MakeDetector(board, {}, &error) : nullptr;
    if (!detector) return Fail("eval-detect", error);
    int images = 0, found = 0, points = 0, sb_found = 0, sb_points = 0, pairs = 0, sb_pairs = 0;
    const bool is_left = set.folder == "opencv_stereo_chess" && set.prefix == "left";
    const bool is_right = set.folder == "opencv_stereo_chess" && set.prefix == "right";
    auto agrees = [](const auto& a, const auto& b) {
      return a.first.dot(b.first) > 0 && a.second.dot(b.second) > 0;
    };
    for (const std::string& file : files) {
      if (file.rfind(set.prefix, 0) != 0) continue;
      cv::Mat image;
      if (!ReadFrameImage(dir + "/" + file, &image).ok()) continue;
      ++images;
      Detection detection;
      if (!detector->Detect(image, &detection, &error)) return Fail("eval-detect", error);
      found += detection.found();
      points += static_cast<int>(detection.points.size());
      const bool complete = static_cast<int>(detection.points.size()) == board.NumPoints();
      const std::string number = file.substr(set.prefix.size());
      if (complete) {
        const Axes2 axes = Axes(board, detection);
        if (is_left) left_axes[number] = axes;
        if (is_right && left_axes.count(number)) pairs += agrees(left_axes[number], axes);
      }
      if (board.kind == BoardKind::kCheckerboard) {
        std::vector<cv::Point2f> corners;
        cv::Mat grey;
        if (image.channels() == 3) {
          cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
        } else {
          grey = image;
        }
        if (cv::findChessboardCornersSB(grey, cv::Size(board.PointCols(), board.PointRows()),
                                        corners, cv::CALIB_CB_EXHAUSTIVE | cv::CALIB_CB_ACCURACY)) {
          ++sb_found;
          sb_points += static_cast<int>(corners.size());
          Detection sb;
          for (size_t k = 0; k < corners.size(); ++k)
            sb.points.push_back({static_cast<int>(k), Eigen::Vector2d(corners[k].x, corners[k].y)});
          const Axes2 axes = Axes(board, sb);
          if (is_left) left_sb_axes[number] = axes;
          if (is_right && left_sb_axes.count(number))
            sb_pairs += agrees(left_sb_axes[number], axes);
        }
      }
    }
    // "-" where a column does not apply: OpenCV's SB detector finds checkerboards only.
    const bool sb = board.kind == BoardKind::kCheckerboard;
    auto cell = [](bool applies, int value) {
      return applies ? std::to_string(value) : std::string("-");
    };
    std::printf("| %s | %d | %d | %d | %s | %s | %s | %s |\n",
                (set.folder + "/" + set.prefix).c_str(), images, found, points,
                cell(sb, sb_found).c_str(), cell(sb, sb_points).c_str(),
                cell(is_right, pairs).c_str(), cell(is_right && sb, sb_pairs).c_str());
  }
  return 0;
}

}  // namespace

int RunEvalDetect(int argc, char** argv) {
  auto app = MakeApp(
      "eval-detect",
      "Measures the board detectors (full and live modes). Synthetic part: images rendered by "
      "the synthetic rig (`raycal render`'s renderer and pose plan) of each camera and board, "
      "clean (no noise, no blur) and noisy (Gaussian noise sigma 1.5 grey levels, blur sigma "
      "0.6 px), or a set written by `raycal render` (--set); per camera, board, condition and "
      "mode: images, boards fully in view found (%), points, RMS / p95 / max distance in pixels "
      "to the exact projections of the same board points, detection CPU seconds per image on "
      "one thread. Real part: on the real sets, images and points found against OpenCV's "
      "findChessboardCornersSB and the numbering across the two images of stereo pairs.");
  std::string cameras = "pinhole,fisheye,hypercata",
              boards = "checkerboard:9x6:0.04,circles:7x5:0.05";
  std::string datasets, set_dir;
  int images = 20, supersample = RenderOptions().supersample;
  uint64_t seed = 1;
  bool skip_synthetic = false, skip_real = false;
  app->add_option("--cameras", cameras,
                  "analytic cameras (calib/synthetic/analytic_camera.h), comma separated")
      ->capture_default_str();
  app->add_option("--boards", boards,
                  "board SPECs, comma separated (checkerboards and circle grids)")
      ->capture_default_str();
  app->add_option("--images", images, "rendered views per camera and board")->capture_default_str();
  app->add_option("--seed", seed, "seed of the pose plan and the noise (as `raycal render --seed`)")
      ->capture_default_str();
  app->add_option("--supersample", supersample, "K: K x K rays per pixel when rendering")
      ->capture_default_str();
  app->add_option(
      "--set", set_dir,
      "a set written by `raycal render`: evaluate its images against its gt/ folder instead of "
      "rendering (--cameras, --boards, --images, --seed, --supersample are then unused)");
  app->add_option("--datasets", datasets,
                  "folder of the real sets (opencv_stereo_chess, ros_fisheye_mono, "
                  "opencv_charuco_tutorial; docs/evaluation.md); required unless --no-real");
  app->add_flag("--no-synthetic", skip_synthetic,
                "skip the synthetic part (rendered images or --set)");
  app->add_flag("--no-real", skip_real, "skip the real sets");
  if (int code = ParseCommandLine(*app, argc, argv); code >= 0) return code;
  if (images < 1) return Fail("eval-detect", "--images must be at least 1");
  // Checked before the synthetic part, which takes minutes.
  if (!skip_real && datasets.empty())
    return Fail("eval-detect",
                "the real part needs --datasets DIR (the folder of the real sets, "
                "docs/evaluation.md), or --no-real to skip it");
  if (std::error_code ec; !skip_real && !std::filesystem::is_directory(datasets, ec))
    return Fail("eval-detect", "--datasets '" + datasets + "' is not a folder");
  cv::setNumThreads(1);  // one core, as the live mode's 30 frames/s target is stated
  if (!skip_synthetic) {
    const int code = set_dir.empty() ? EvaluateSynthetic(Split(cameras), Split(boards), images,
                                                         seed, supersample)
                                     : EvaluateRenderedSet(set_dir);
    if (code != 0) return code;
  }
  if (!skip_real) return EvaluateReal(datasets);
  return 0;
}

}  // namespace raycal
