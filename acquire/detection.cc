#include "acquire/detection.h"

namespace raycal {

ImageMatches ToImageMatches(const Board& board, const Detection& detection,
                            const std::string& name) {
  ImageMatches image;
  image.name = name;
  image.matches.reserve(detection.points.size());
  for (const DetectedPoint& point : detection.points)
    image.matches.push_back({point.pixel, board.PointInBoard(point.point_id), point.point_id});
  return image;
}

}  // namespace raycal
