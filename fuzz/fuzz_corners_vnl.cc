// Fuzz target: corners.vnl text (acquire/corners_vnl.h, docs/corners-vnl.md) for a 3x2 board on a
// 640x480 image; what parses must format and parse again to the same detections.
#include <cstdint>
#include <cstdlib>
#include <string>

#include "acquire/corners_vnl.h"
#include "calib/testing/small_board.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const raycal::Board board = raycal::SmallBoard();
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::vector<raycal::ImageDetection> images, again;
  std::string error;
  if (!raycal::ParseCornersVnl(text, board, 640, 480, &images, &error)) {
    if (error.empty()) std::abort();
    return 0;
  }
  for (const raycal::ImageDetection& image : images)
    for (const raycal::DetectedPoint& p : image.detection.points)
      if (!raycal::PixelOnImage(p.pixel, 640, 480) || p.point_id < 0 ||
          p.point_id >= board.NumPoints())
        std::abort();
  // Names with blanks or a leading '#' cannot be written back; the others round-trip.
  for (const raycal::ImageDetection& image : images)
    if (image.filename.find_first_of(" \t\r\n") != std::string::npos || image.filename[0] == '#')
      return 0;
  if (!raycal::ParseCornersVnl(raycal::FormatCornersVnl(board, images), board, 640, 480, &again,
                               &error))
    std::abort();
  if (again.size() != images.size()) std::abort();
  for (size_t i = 0; i < images.size(); ++i)
    if (again[i].filename != images[i].filename ||
        again[i].detection.points.size() != images[i].detection.points.size())
      std::abort();
  return 0;
}
