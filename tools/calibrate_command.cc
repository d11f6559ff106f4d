// raycal calibrate SET_DIR | --corners CORNERS.vnl -o MODEL: the calibration job
// (acquire/calibration_job.h) from the command line.
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include "acquire/calibration_job.h"
#include "acquire/rig_calibration_job.h"
#include "acquire/rig_set.h"
#include "acquire/rig_video.h"
#include "tools/command.h"

namespace raycal {
namespace {

void Log(const std::string& line) { std::cerr << "raycal calibrate: " << line << "\n"; }

// A rig set or one corners file per camera (docs/rig-set.md): the rig model file.
int CalibrateRigInput(RigCalibrationInput input, const std::vector<std::string>& corners,
                      int holdout, const std::string& output) {
  std::string error;
  for (const std::string& value : corners) {
    std::string name, file;
    if (!ParseNamedCorners(value, &name, &file, &error)) return Fail("calibrate", error);
    input.corners.emplace_back(name, file);
  }
  RigCalibrationJob job;
  std::string model_path;
  if (!job.Open(input, &error) ||
      !CheckOutputPath("-o", output, false, job.input_files(), &model_path, &error) ||
      !job.Detect(Log, &error)) {
    return Fail("calibrate", error);
  }
  Log("calibrating a rig of " + std::to_string(job.camera_names().size()) + " cameras with " +
      job.board().ToSpec());
  RigModel model;
  if (!job.Calibrate(RigCalibratorOptions{}, &model, nullptr, &error, holdout))
    return Fail("calibrate", error);
  std::cout << RigTable(model);
  if (!WriteRigModel(model_path, model, &error)) return Fail("calibrate", error);
  Log("wrote " + model_path);
  return 0;
}

}  // namespace

int RunCalibrate(int argc, char** argv) {
  auto app = MakeApp(
      "calibrate",
      "Calibrates a generic (one ray per pixel) camera from a captured set or a folder of board "
      "images (SET_DIR), or from detections in mrcal's corners.vnl format (--corners), writes the "
      "model file and prints the statistics table. Detections stored in a captured set for the "
      "same board are reused, the other images detected; an unreadable image or one of another "
      "size is refused. A rig set (a folder of camera folders, docs/rig-set.md) or --corners "
      "NAME=FILE for each camera calibrates a rig into one rig model. Method and rules: "
      "docs/calibration.md; model file: docs/model-file.md.");
  CalibrationInput input;
  std::string output, model = "auto", image_size;
  std::vector<std::string> corners;
  std::string frames_to;
  int holdout = 0;
  app->add_option("SET_DIR", input.set_dir,
                  "captured set, or a folder of grid images (then --board), or a rig set (one "
                  "sub-folder per camera)");
  app->add_option("--board", input.board_spec,
                  "board SPEC, e.g. checkerboard:9x6:0.025 (default: the one SET_DIR records)");
  app->add_option("-o,--output", output,
                  "model file to write (a new or regular file, not an input; a link's target is "
                  "written)")
      ->required();
  int folds = ModelSelectionOptions{}.folds;
  app->add_option("--model", model,
                  "central, noncentral, axial or auto: the kind with the lowest held-out "
                  "reprojection error over --folds folds of the images (it fits every kind once "
                  "per fold, then the chosen one: several times the time of one kind). Axial: "
                  "every ray cuts one line, the axis (a spherical mirror seen on its axis, two "
                  "cameras on their baseline): the non-central calibration, then the axis fitted "
                  "and the rays' origins put on it (docs/calibration.md, \"Axial model\", "
                  "\"Model selection\")")
      ->capture_default_str();
  CLI::Option* folds_option =
      app->add_option("--folds", folds, "with --model auto: folds over the images, 2 or more")
          ->check(CLI::Range(2, 100))
          ->capture_default_str();
  app->add_option("--corners", corners,
                  "detections in mrcal's corners.vnl format instead of SET_DIR; for a rig, "
                  "NAME=FILE once per camera (the first defines the rig frame)");
  app->add_option("--frames-to", frames_to,
                  "with a video rig as SET_DIR (cam_N.mp4 and timestamps.csv, docs/rig-set.md): "
                  "the new folder where its paired frames are written as a rig set, then "
                  "calibrated");
  app->add_option("--image-size", image_size, "WxH in pixels, with --corners (e.g. 1280x1024)");
  app->add_option("--corrections", input.corrections_path,
                  "corrections by hand applied to the detections (docs/corrections.md)");
  app->add_option("--holdout", holdout,
                  "calibrate without N images spread over those showing the board, then refit "
                  "their poses with the model fixed and report their reprojection error (a rig: "
                  "N instants, each posed with the rig fixed; docs/rig-set.md)")
      ->capture_default_str();
  app->add_flag("--redetect", input.redetect,
                "detect every image again instead of reusing the detections a captured set stores");
  if (int code = ParseCommandLine(*app, argc, argv); code >= 0) return code;

  const bool select_kind = model == "auto";
  CameraKind kind = CameraKind::kCentral;
  if (!select_kind && !ParseCameraKind(model, &kind)) {
    return Fail("calibrate",
                "--model must be central, noncentral, axial or auto, not '" + model + "'");
  }
  if (!select_kind && folds_option->count() > 0)
    return Fail("calibrate", "--folds goes with --model auto, not --model " + model);
  if (CalibratorOptions kind_options; !select_kind) {
    kind_options.kind = kind;
    std::string kind_error;
    if (!kind_options.IsValid(&kind_error))
      return Fail("calibrate", "--model " + model + ": " + kind_error);
  }
  if (!input.set_dir.empty() && IsVideoRigFolder(input.set_dir)) {
    if (frames_to.empty()) {
      return Fail("calibrate", "'" + input.set_dir +
                                   "' is a video rig: give --frames-to DIR, a new folder for its "
                                   "paired frames");
    }
    std::string error;
    if (!WriteRigSetFromVideos(input.set_dir, frames_to, Log, &error))
      return Fail("calibrate", error);
    input.set_dir = frames_to;
  } else if (!frames_to.empty()) {
    return Fail("calibrate", "--frames-to goes with a video rig (cam_N.mp4 and timestamps.csv)");
  }
  const bool rig_corners =
      corners.size() > 1 || (corners.size() == 1 && corners[0].find('=') != std::string::npos &&
                             !std::filesystem::exists(corners[0]));
  if (rig_corners || (corners.empty() && IsRigSetFolder(input.set_dir))) {
    if (!corners.empty() && !input.set_dir.empty())
      return Fail("calibrate", "give either RIG_DIR or --corners NAME=FILE per camera, not both");
    if (!input.corrections_path.empty())
      return Fail("calibrate", "--corrections is not available for rigs yet");
    if (holdout < 0)
      return Fail("calibrate", "--holdout must be 0 or more, not " + std::to_string(holdout));
    RigCalibrationInput rig;
    rig.rig_dir = input.set_dir;
    rig.board_spec = input.board_spec;
    rig.redetect = input.redetect;
    std::string error;
    if (!image_size.empty() &&
        !ParseImageSize("--image-size", image_size, &rig.width, &rig.height, &error))
      return Fail("calibrate", error);
    return CalibrateRigInput(rig, rig_corners ? corners : std::vector<std::string>{}, holdout,
                             output);
  }
  if (!corners.empty()) input.corners_path = corners[0];
  if (input.corners_path.empty() == input.set_dir.empty()) {
    return Fail("calibrate", "give either SET_DIR or --corners CORNERS.vnl");
  }
  if (holdout < 0)
    return Fail("calibrate", "--holdout must be 0 or more, not " + std::to_string(holdout));
  std::string error;
  if (!image_size.empty()) {
    if (input.corners_path.empty())
      return Fail("calibrate", "--image-size goes with --corners (a set knows its size)");
    if (!ParseImageSize("--image-size", image_size, &input.width, &input.height, &error))
      return Fail("calibrate", error);
  }
  CalibrationJob job;
  std::string model_path;
  if (!job.OpenAndDetect(
          input, output, false,
          [](const std::string& line) { std::cerr << "raycal calibrate: " << line << "\n"; },
          &model_path, &error))
    return Fail("calibrate", error);

  CalibrationJobOptions options;
  options.holdout = holdout;
  options.calibrator.progress = [](const std::string& line) {
    std::cerr << "raycal calibrate: " << line << "\n";
  };
  options.calibrator.kind = kind;
  options.select_kind = select_kind;
  options.selection.folds = folds;
  std::cerr << "raycal calibrate: calibrating " << job.board().ToSpec() << " from " << job.source()
            << "\n";
  CalibrationOutcome outcome;
  if (!job.Calibrate(options, &outcome, &error)) return Fail("calibrate", error);
  std::cout << outcome.statistics.Table();
  if (!WriteModelFile(model_path, outcome, &error)) return Fail("calibrate", error);
  std::cerr << "raycal calibrate: wrote " << model_path << "\n";
  return 0;
}

}  // namespace raycal
