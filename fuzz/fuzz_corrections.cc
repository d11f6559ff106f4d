// Fuzz target: detection corrections (acquire/detection_corrections.h, docs/corrections.md),
// parsed and applied to a full detection of a 3x2 board in a 40x30 image.
#include <cstdint>
#include <cstdlib>
#include <string>

#include "acquire/detection_corrections.h"
#include "calib/testing/small_board.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const raycal::Board board = raycal::SmallBoard();
  const std::string text(reinterpret_cast<const char*>(data), size);
  raycal::DetectionCorrections corrections;
  std::string error;
  if (!raycal::ParseDetectionCorrections(text, &corrections, &error)) {
    if (error.empty()) std::abort();
    return 0;
  }
  for (const auto& [name, correction] : corrections.images) {
    raycal::Detection detection;
    for (int id = 0; id < board.NumPoints(); ++id)
      detection.points.push_back({id, Eigen::Vector2d(id, id)});
    if (!raycal::ApplyDetectionCorrections(corrections, board, name, 40, 30, &detection, &error))
      continue;
    int previous = -1;
    for (const raycal::DetectedPoint& p : detection.points) {
      if (p.point_id <= previous || p.point_id >= board.NumPoints() ||
          !raycal::PixelOnImage(p.pixel, 40, 30))
        std::abort();
      previous = p.point_id;
    }
  }
  return 0;
}
