// raycal detect SET_DIR [--board SPEC] -o CORNERS [--corrections FILE] [--live]: the detection
// stage of the calibration job (acquire/calibration_job.h).
#include <iostream>

#include "acquire/calibration_job.h"
#include "tools/command.h"

namespace raycal {

int RunDetect(int argc, char** argv) {
  auto app = MakeApp(
      "detect",
      "Detects the board in every image of SET_DIR (a captured set, or a folder of PNG, JPEG or "
      "PGM "
      "images of one size) and writes the detections in mrcal's corners.vnl format "
      "(docs/corners-vnl.md). Detections a captured set stores for the same board are reused. An "
      "unreadable image or one of another size is refused, naming it (docs/calibration.md).");
  CalibrationInput input;
  std::string output;
  app->add_option("SET_DIR", input.set_dir, "captured set or folder of images")->required();
  app->add_option("--board", input.board_spec,
                  "board SPEC, e.g. checkerboard:9x6:0.025 (default: the one recorded in "
                  "SET_DIR/session.json)");
  app->add_option("-o,--output", output,
                  "corners.vnl file to write, or - for standard output (not an input; a link's "
                  "target is written)")
      ->required();
  app->add_option("--corrections", input.corrections_path,
                  "corrections by hand to apply (docs/corrections.md)");
  app->add_flag("--live", input.live_detector,
                "use the fast live-preview detector instead of the accurate one");
  app->add_flag("--redetect", input.redetect,
                "detect every image again instead of reusing the detections a captured set stores");
  if (int code = ParseCommandLine(*app, argc, argv); code >= 0) return code;

  std::string error, corners_path;
  CalibrationJob job;
  if (!job.OpenAndDetect(
          input, output, true,
          [](const std::string& line) { std::cerr << "raycal detect: " << line << "\n"; },
          &corners_path, &error))
    return Fail("detect", error);
  int found = 0;
  for (const ImageDetection& image : job.detections()) found += image.detection.found() ? 1 : 0;
  if (!WriteCornersFile(corners_path, job.board(), job.detections(), &error))
    return Fail("detect", error);
  std::cerr << "raycal detect: board found in " << found << " of " << job.detections().size()
            << " images; wrote "
            << (corners_path == "-" ? std::string("standard output") : corners_path) << "\n";
  return 0;
}

}  // namespace raycal
