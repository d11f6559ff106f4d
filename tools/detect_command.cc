// raycal detect SET_DIR [--board SPEC] -o CORNERS [--corrections FILE] [--live]
#include <filesystem>
#include <iostream>

#include "acquire/captured_set.h"
#include "acquire/corners_vnl.h"
#include "acquire/detection_corrections.h"
#include "acquire/detector.h"
#include "drivers/replay/image_folder.h"
#include "tools/command.h"

namespace raycal {

int RunDetect(int argc, char** argv) {
  auto app = MakeApp("detect",
                     "Detects the board in every image of SET_DIR (a captured set, or a folder of PNG, JPEG or PGM "
                     "images) and writes the detections in mrcal's corners.vnl format (docs/corners-vnl.md). "
                     "Unreadable images are reported on stderr and skipped.");
  std::string set_dir, board_spec, output, corrections_path;
  bool live = false;
  app->add_option("SET_DIR", set_dir, "captured set or folder of images")->required();
  app->add_option("--board", board_spec,
                  "board SPEC, e.g. checkerboard:9x6:0.025 (default: the one recorded in SET_DIR/session.json)");
  app->add_option("-o,--output", output, "corners.vnl file to write")->required();
  app->add_option("--corrections", corrections_path, "corrections by hand to apply (docs/corrections.md)");
  app->add_flag("--live", live, "use the fast live-preview detector instead of the accurate one");
  if (int code = ParseCommandLine(*app, argc, argv); code >= 0) return code;

  std::string error;
  std::vector<std::string> files;
  const bool has_manifest = std::filesystem::exists(set_dir + "/session.json");
  if (has_manifest) {
    CapturedSet set;
    if (!ReadCapturedSet(set_dir, &set, &error)) return Fail("detect", error);
    if (board_spec.empty()) board_spec = set.board_spec;
    for (const FrameRecord& frame : set.frames) files.push_back(frame.file);
  } else if (Status status = ListImageFiles(set_dir, &files); !status.ok()) {
    return Fail("detect", status.message());
  }
  if (files.empty()) return Fail("detect", "'" + set_dir + "' holds no images");
  if (board_spec.empty())
    return Fail("detect", "no board is recorded for '" + set_dir + "': give one with --board SPEC");
  Board board;
  if (!ParseBoardSpec(board_spec, &board, &error)) return Fail("detect", error);
  DetectionCorrections corrections;
  if (!corrections_path.empty() && !ReadDetectionCorrections(corrections_path, &corrections, &error))
    return Fail("detect", error);
  DetectorOptions options;
  options.live = live;
  std::unique_ptr<Detector> detector = MakeDetector(board, options, &error);
  if (!detector) return Fail("detect", error);

  std::vector<ImageDetection> images;
  int found = 0, skipped = 0;
  for (size_t i = 0; i < files.size(); ++i) {
    const std::string path = set_dir + "/" + files[i];
    cv::Mat image;
    ImageDetection result;
    result.filename = files[i];
    if (Status status = ReadFrameImage(path, &image); !status.ok()) {
      std::cerr << "raycal detect: skipping '" << path << "': " << status.message() << "\n";
      ++skipped;
      continue;
    }
    if (!detector->Detect(image, &result.detection, &error)) {
      std::cerr << "raycal detect: skipping '" << path << "': " << error << "\n";
      ++skipped;
      continue;
    }
    if (!ApplyDetectionCorrections(corrections, board, files[i], image.cols, image.rows, &result.detection, &error))
      return Fail("detect", error);
    if (result.detection.found()) ++found;
    std::cerr << "raycal detect: " << files[i] << ": " << result.detection.points.size() << " of "
              << board.NumPoints() << " points (" << i + 1 << "/" << files.size() << ")\n";
    images.push_back(std::move(result));
  }
  if (!WriteCornersVnl(output, board, images, &error)) return Fail("detect", error);
  std::cerr << "raycal detect: board found in " << found << " of " << images.size() << " images";
  if (skipped > 0) std::cerr << " (" << skipped << " unreadable images skipped)";
  std::cerr << "; wrote " << output << "\n";
  return 0;
}

}  // namespace raycal
