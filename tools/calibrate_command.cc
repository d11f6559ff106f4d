#include <cmath>
#include <iostream>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "acquire/captured_set.h"
#include "acquire/corners_vnl.h"
#include "acquire/detector.h"
#include "calib/calibrator.h"
#include "calib/model_io.h"
#include "tools/command.h"

namespace raycal {

namespace {

bool ParseImageSize(const std::string& text, int* width, int* height) {
  char x = 0;
  std::istringstream in(text);
  return static_cast<bool>(in >> *width >> x >> *height) && x == 'x' && in.peek() == EOF &&
         *width > 0 && *height > 0;
}

// The set's detections: stored in session.json where present, otherwise detected now.
bool LoadSetMatches(const std::string& dir, std::string* board_spec, Board* board,
                    std::vector<ImageMatches>* images, int* width, int* height, std::string* error) {
  CapturedSet set;
  if (!ReadCapturedSet(dir, &set, error)) return false;
  if (board_spec->empty()) *board_spec = set.board_spec;
  if (board_spec->empty()) {
    *error = dir + " records no board: give it with --board SPEC";
    return false;
  }
  if (!ParseBoardSpec(*board_spec, board, error)) return false;
  *width = set.width;
  *height = set.height;
  std::unique_ptr<Detector> detector;
  for (size_t i = 0; i < set.frames.size(); ++i) {
    const FrameRecord& frame = set.frames[i];
    Detection detection;
    if (frame.detection.has_value() && set.board_spec == *board_spec) {
      detection = *frame.detection;
    } else {
      if (detector == nullptr) {
        detector = MakeDetector(*board, DetectorOptions{}, error);
        if (detector == nullptr) return false;
      }
      cv::Mat image;
      if (!LoadFrame(set, i, &image, error) || !detector->Detect(image, &detection, error)) {
        return false;
      }
      std::cerr << "raycal calibrate: " << frame.file << ": " << detection.points.size()
                << " points detected\n";
    }
    images->push_back(ToImageMatches(*board, detection, frame.file));
  }
  return true;
}

}  // namespace

int RunCalibrate(int argc, char** argv) {
  auto app = MakeApp(
      "calibrate",
      "Calibrates a generic (one ray per pixel) camera from a captured set or a folder of board "
      "images (SET_DIR), or from detections in mrcal's corners.vnl format (--corners), writes the "
      "model file and prints the statistics table. Method: docs/calibration.md; model file: "
      "docs/model-file.md.");
  std::string set_dir, board_spec, output, model = "central", corners, image_size;
  int holdout = 0;
  app->add_option("SET_DIR", set_dir, "captured set, or a folder of grid images (then --board)");
  app->add_option("--board", board_spec, "board SPEC, e.g. checkerboard:9x6:0.025");
  app->add_option("-o,--output", output, "model file to write")->required();
  app->add_option("--model", model, "central, noncentral, axial or auto (only central is available)");
  app->add_option("--corners", corners, "detections in mrcal's corners.vnl format instead of SET_DIR");
  app->add_option("--image-size", image_size, "WxH, with --corners");
  app->add_option("--holdout", holdout,
                  "calibrate without N images spread over the set, then refit their poses with the "
                  "model fixed and report their reprojection error");
  if (int code = ParseCommandLine(*app, argc, argv); code >= 0) return code;

  if (model == "auto") {
    std::cerr << "raycal calibrate: --model auto: only the central model is available, fitting it\n";
    model = "central";
  }
  CameraKind kind;
  if (!ParseCameraKind(model, &kind)) {
    return Fail("calibrate", "--model must be central, noncentral, axial or auto, not '" + model + "'");
  }
  if (kind != CameraKind::kCentral) {
    return Fail("calibrate", "the " + model + " model is not available yet; use --model central");
  }
  if (corners.empty() == set_dir.empty()) {
    return Fail("calibrate", "give either SET_DIR or --corners CORNERS.vnl");
  }
  Board board;
  std::vector<ImageMatches> images;
  int width = 0, height = 0;
  std::string error;
  if (!corners.empty()) {
    if (board_spec.empty() || !ParseImageSize(image_size, &width, &height)) {
      return Fail("calibrate", "--corners needs --board SPEC and --image-size WxH (e.g. 1280x1024)");
    }
    if (!ParseBoardSpec(board_spec, &board, &error)) return Fail("calibrate", error);
    std::vector<ImageDetection> detections;
    if (!ReadCornersVnl(corners, board, width, height, &detections, &error)) return Fail("calibrate", error);
    for (const ImageDetection& d : detections) {
      images.push_back(ToImageMatches(board, d.detection, d.filename));
    }
  } else if (!LoadSetMatches(set_dir, &board_spec, &board, &images, &width, &height, &error)) {
    return Fail("calibrate", error);
  }
  const int n = static_cast<int>(images.size());
  if (holdout < 0 || holdout > n - 3) {
    return Fail("calibrate", "--holdout must leave at least three images to calibrate from (" +
                                 std::to_string(n) + " images)");
  }
  std::set<int> held_out;
  for (int k = 0; k < holdout; ++k) held_out.insert(static_cast<int>((k + 0.5) * n / holdout));

  CalibratorOptions options;
  options.defer_to_finish = true;
  IncrementalCalibrator calibrator(board, width, height, options);
  std::vector<int> calibrated_index;
  for (int i = 0; i < n; ++i) {
    if (held_out.count(i)) continue;
    calibrator.AddImage(images[i]);
    calibrated_index.push_back(i);
  }
  std::cerr << "raycal calibrate: calibrating from " << calibrated_index.size() << " images\n";
  GenericCamera camera;
  CalibrationReport report;
  if (!calibrator.Finish(&camera, &report, &error)) return Fail("calibrate", error);

  // Per-image statistics in input order, held-out images evaluated with the model fixed.
  CalibrationStatistics& stats = report.statistics;
  std::vector<ImageStatistics> ordered(n);
  for (size_t k = 0; k < calibrated_index.size(); ++k) ordered[calibrated_index[k]] = stats.images[k];
  for (int i : held_out) {
    Eigen::Isometry3d cam_from_board;
    ImageStatistics image;
    if (!EvaluateHeldOutImage(camera, images[i], &image, &cam_from_board, &error)) {
      image.name = images[i].name;
      image.role = "unused";
      image.reason = "held out, not evaluated: " + error;
    }
    ordered[i] = image;
  }
  stats.images = ordered;
  SummariseImages(&stats);
  std::cout << stats.Table();

  ModelProvenance provenance;
  provenance.set_dir = corners.empty() ? set_dir : corners;
  provenance.board_spec = board.ToSpec();
  for (const ImageMatches& image : images) provenance.images.push_back(image.name);
  provenance.raycal_version = RAYCAL_VERSION;
  if (!WriteModel(output, camera, stats, provenance, &error)) return Fail("calibrate", error);
  std::cerr << "raycal calibrate: wrote " << output << "\n";
  return 0;
}

}  // namespace raycal
