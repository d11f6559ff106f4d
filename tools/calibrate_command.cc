// raycal calibrate SET_DIR | --corners CORNERS.vnl -o MODEL: the calibration job
// (acquire/calibration_job.h) from the command line.
#include <iostream>
#include <string>

#include "acquire/calibration_job.h"
#include "tools/command.h"

namespace raycal {

int RunCalibrate(int argc, char** argv) {
  auto app = MakeApp(
      "calibrate",
      "Calibrates a generic (one ray per pixel) camera from a captured set or a folder of board "
      "images (SET_DIR), or from detections in mrcal's corners.vnl format (--corners), writes the "
      "model file and prints the statistics table. Detections stored in a captured set for the "
      "same board are reused, the other images detected; an unreadable image or one of another "
      "size is refused. Method and rules: docs/calibration.md; model file: docs/model-file.md.");
  CalibrationInput input;
  std::string output, model = "central", image_size;
  int holdout = 0;
  app->add_option("SET_DIR", input.set_dir,
                  "captured set, or a folder of grid images (then --board)");
  app->add_option("--board", input.board_spec,
                  "board SPEC, e.g. checkerboard:9x6:0.025 (default: the one SET_DIR records)");
  app->add_option("-o,--output", output,
                  "model file to write (a new or regular file, not an input; a link's target is "
                  "written)")
      ->required();
  app->add_option("--model", model,
                  "central, noncentral, axial or auto (central and noncentral are available; "
                  "auto fits central, axial is refused; docs/calibration.md)")
      ->capture_default_str();
  app->add_option("--corners", input.corners_path,
                  "detections in mrcal's corners.vnl format instead of SET_DIR");
  app->add_option("--image-size", image_size, "WxH in pixels, with --corners (e.g. 1280x1024)");
  app->add_option("--corrections", input.corrections_path,
                  "corrections by hand applied to the detections (docs/corrections.md)");
  app->add_option("--holdout", holdout,
                  "calibrate without N images spread over those showing the board, then refit "
                  "their poses with the model fixed and report their reprojection error")
      ->capture_default_str();
  app->add_flag("--redetect", input.redetect,
                "detect every image again instead of reusing the detections a captured set stores");
  if (int code = ParseCommandLine(*app, argc, argv); code >= 0) return code;

  if (model == "auto") {
    std::cerr << "raycal calibrate: --model auto: automatic model selection is not available yet, "
                 "fitting the central model (use --model noncentral for a non-central camera)\n";
    model = "central";
  }
  CameraKind kind;
  if (!ParseCameraKind(model, &kind)) {
    return Fail("calibrate",
                "--model must be central, noncentral, axial or auto, not '" + model + "'");
  }
  if (kind == CameraKind::kAxial) {
    return Fail("calibrate",
                "the axial model is not available yet; use --model central or --model noncentral");
  }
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
  options.calibrator.kind = kind;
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
