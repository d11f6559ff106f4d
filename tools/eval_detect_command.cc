// raycal eval-detect: measures the detectors against ground truth (synthetic images of the rig's
// analytic cameras, acquire/detect/board_image.h) and against OpenCV's findChessboardCornersSB on
// real image sets. Prints one table per part; the numbers quoted in the detection issue come from it.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <optional>
#include <sstream>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "acquire/detect/board_image.h"
#include "acquire/detector.h"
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
  std::vector<double> errors;  // pixels
  int images = 0, full_view_images = 0, found_full_view = 0, points = 0;
  double seconds = 0;
  void Print(const std::string& label) const {
    std::vector<double> sorted = errors;
    std::sort(sorted.begin(), sorted.end());
    double sum = 0;
    for (double e : sorted) sum += e * e;
    const double rms = sorted.empty() ? NAN : std::sqrt(sum / sorted.size());
    const double p95 = sorted.empty() ? NAN : sorted[std::min(sorted.size() - 1, sorted.size() * 95 / 100)];
    const double max = sorted.empty() ? NAN : sorted.back();
    std::printf("%-52s %5d %5.1f%% %6d %8.4f %8.4f %8.4f %8.1f\n", label.c_str(), images,
                full_view_images > 0 ? 100.0 * found_full_view / full_view_images : NAN, points, rms, p95, max,
                images > 0 ? 1000.0 * seconds / images : NAN);
  }
};

double Seconds(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Error of each detected point: distance to the nearest exact projection of a board point (the
// detector's numbering may be any symmetry of the board; ordering is checked on the real sets).
void Score(const Detection& detection, const ImageMatches& truth, ErrorStats* stats) {
  for (const DetectedPoint& p : detection.points) {
    double nearest = INFINITY;
    for (const Match& m : truth.matches) nearest = std::min(nearest, (m.pixel - p.pixel).norm());
    stats->errors.push_back(nearest);
    ++stats->points;
  }
}

int EvaluateSynthetic(const std::vector<std::string>& cameras, const std::vector<std::string>& boards, int num_images,
                      int supersampling) {
  std::printf("# synthetic: error of detected points vs ground truth, pixels; rate = boards found among images "
              "with the whole board in view; ms = detection time per image\n");
  std::printf("%-52s %5s %6s %6s %8s %8s %8s %8s\n", "camera board condition mode", "imgs", "rate", "points", "rms",
              "p95", "max", "ms");
  for (const std::string& camera_name : cameras) {
    std::string error;
    std::unique_ptr<AnalyticCamera> camera = MakeAnalyticCamera(camera_name, 0, 0, &error);
    if (!camera) return Fail("eval-detect", error);
    for (const std::string& spec : boards) {
      Board board;
      if (!ParseBoardSpec(spec, &board, &error)) return Fail("eval-detect", error);
      SyntheticRigOptions rig;
      rig.num_images = num_images;
      rig.min_visible_fraction = 1.0;
      std::vector<SyntheticView> views;
      if (!MakeSyntheticViews(*camera, board, rig, &views, &error)) return Fail("eval-detect", error);
      for (const bool noisy : {false, true}) {
        ErrorStats full, live;
        std::unique_ptr<Detector> full_detector = MakeDetector(board, {}, &error);
        DetectorOptions live_options;
        live_options.live = true;
        std::unique_ptr<Detector> live_detector = MakeDetector(board, live_options, &error);
        if (!full_detector || !live_detector) return Fail("eval-detect", error);
        for (size_t i = 0; i < views.size(); ++i) {
          BoardImageOptions image_options;
          image_options.supersampling = supersampling;
          image_options.seed = i + 1;
          if (noisy) {
            image_options.noise_sigma = 1.5;
            image_options.blur_sigma_px = 0.6;
          }
          const cv::Mat image = RenderBoardImage(*camera, board, views[i].cam_from_board, image_options);
          const bool full_view = static_cast<int>(views[i].matches.matches.size()) == board.NumPoints();
          for (auto [detector, stats] : {std::pair{full_detector.get(), &full}, std::pair{live_detector.get(), &live}}) {
            Detection detection;
            const auto start = std::chrono::steady_clock::now();
            if (!detector->Detect(image, &detection, &error)) return Fail("eval-detect", error);
            stats->seconds += Seconds(start);
            ++stats->images;
            stats->full_view_images += full_view;
            stats->found_full_view += full_view && detection.found();
            Score(detection, views[i].matches, stats);
          }
        }
        const std::string label = camera_name + " " + spec + (noisy ? " noisy" : " clean");
        full.Print(label + " full");
        live.Print(label + " live");
        std::fflush(stdout);
      }
    }
  }
  return 0;
}

struct RealSet {
  std::string folder, prefix, spec;
};

// Board x and y axes in the image, unit vectors, from a complete detection.
std::pair<Eigen::Vector2d, Eigen::Vector2d> Axes(const Board& board, const Detection& detection) {
  const int cols = board.PointCols(), rows = board.PointRows();
  auto at = [&](int id) { return detection.points[id].pixel; };
  const Eigen::Vector2d x = at(cols - 1) - at(0) + at(board.NumPoints() - 1) - at((rows - 1) * cols);
  const Eigen::Vector2d y = at((rows - 1) * cols) - at(0) + at(board.NumPoints() - 1) - at(cols - 1);
  return {x.normalized(), y.normalized()};
}

int EvaluateReal(const std::string& datasets) {
  const RealSet sets[] = {{"opencv_stereo_chess", "left", "checkerboard:9x6:0.025"},
                          {"opencv_stereo_chess", "right", "checkerboard:9x6:0.025"},
                          {"ros_fisheye_mono", "left", "checkerboard:8x6:0.03"},
                          {"opencv_charuco_tutorial", "img", "charuco:5x7:0.04:0.02:DICT_6X6_250"}};
  std::printf("# real sets: images with the board found and points, raycal vs OpenCV findChessboardCornersSB; "
              "pairs = stereo pairs (leftNN, rightNN) whose numbering agrees (board axes within 90 degrees in both "
              "images), for raycal and for OpenCV's own numbering\n");
  std::printf("%-40s %6s %8s %8s %8s %8s %9s %8s\n", "set", "images", "found", "points", "sb_found", "sb_points",
              "pairs", "sb_pairs");
  using Axes2 = std::pair<Eigen::Vector2d, Eigen::Vector2d>;
  std::map<std::string, Axes2> left_axes, left_sb_axes;  // by image number
  for (const RealSet& set : sets) {
    const std::string dir = datasets + "/" + set.folder;
    std::vector<std::string> files;
    if (!ListImageFiles(dir, &files).ok()) {
      std::printf("%-40s skipped: %s not found\n", (set.folder + "/" + set.prefix).c_str(), dir.c_str());
      continue;
    }
    std::string error;
    Board board;
    ParseBoardSpec(set.spec, &board, &error);
    std::unique_ptr<Detector> detector = MakeDetector(board, {}, &error);
    if (!detector) return Fail("eval-detect", error);
    int images = 0, found = 0, points = 0, sb_found = 0, sb_points = 0, pairs = 0, sb_pairs = 0;
    const bool is_left = set.folder == "opencv_stereo_chess" && set.prefix == "left";
    const bool is_right = set.folder == "opencv_stereo_chess" && set.prefix == "right";
    auto agrees = [](const auto& a, const auto& b) { return a.first.dot(b.first) > 0 && a.second.dot(b.second) > 0; };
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
        if (cv::findChessboardCornersSB(grey, cv::Size(board.PointCols(), board.PointRows()), corners,
                                        cv::CALIB_CB_EXHAUSTIVE | cv::CALIB_CB_ACCURACY)) {
          ++sb_found;
          sb_points += static_cast<int>(corners.size());
          Detection sb;
          for (size_t k = 0; k < corners.size(); ++k)
            sb.points.push_back({static_cast<int>(k), Eigen::Vector2d(corners[k].x, corners[k].y)});
          const Axes2 axes = Axes(board, sb);
          if (is_left) left_sb_axes[number] = axes;
          if (is_right && left_sb_axes.count(number)) sb_pairs += agrees(left_sb_axes[number], axes);
        }
      }
    }
    const std::string pair_text = is_right ? std::to_string(pairs) : "-";
    const std::string sb_pair_text = is_right ? std::to_string(sb_pairs) : "-";
    std::printf("%-40s %6d %8d %8d %8d %8d %9s %8s\n", (set.folder + "/" + set.prefix).c_str(), images, found, points,
                sb_found, sb_points, pair_text.c_str(), sb_pair_text.c_str());
  }
  return 0;
}

}  // namespace

int RunEvalDetect(int argc, char** argv) {
  auto app = MakeApp("eval-detect",
                     "Measures the board detectors: point error against ground truth on synthetic images of the "
                     "analytic cameras (clean, and with noise 1.5 grey levels + blur 0.6 px), detection rates, full "
                     "and live modes; and, on real image sets, images and points found against OpenCV's "
                     "findChessboardCornersSB with the ordering across images.");
  std::string cameras = "pinhole,fisheye,hypercata", boards = "checkerboard:9x6:0.04,circles:7x5:0.05,acircles:4x11:0.03";
  std::string datasets = "/work/shared/datasets";
  int images = 10, supersampling = 4;
  bool skip_synthetic = false, skip_real = false;
  app->add_option("--cameras", cameras, "analytic cameras, comma separated")->capture_default_str();
  app->add_option("--boards", boards, "board SPECs, comma separated (checkerboards and circle grids)")->capture_default_str();
  app->add_option("--images", images, "synthetic views per camera and board")->capture_default_str();
  app->add_option("--supersampling", supersampling, "supersamples per pixel and axis when rendering")->capture_default_str();
  app->add_option("--datasets", datasets, "folder of the real sets (datasets README)")->capture_default_str();
  app->add_flag("--no-synthetic", skip_synthetic, "skip the synthetic part");
  app->add_flag("--no-real", skip_real, "skip the real sets");
  if (int code = ParseCommandLine(*app, argc, argv); code >= 0) return code;
  if (!skip_synthetic) {
    if (int code = EvaluateSynthetic(Split(cameras), Split(boards), images, supersampling); code != 0) return code;
  }
  if (!skip_real) return EvaluateReal(datasets);
  return 0;
}

}  // namespace raycal
