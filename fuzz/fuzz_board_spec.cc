// Fuzz target: board SPEC strings (calib/board.h). A spec that parses must give its points and a
// ToSpec() that parses to the same board.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "calib/board.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string spec(reinterpret_cast<const char*>(data), size);
  raycal::Board board, again;
  std::string error;
  if (!raycal::ParseBoardSpec(spec, &board, &error)) {
    if (error.empty()) std::abort();
    return 0;
  }
  if (board.NumPoints() <= 0) {
    std::fprintf(stderr, "'%s' parses to a board without points\n", spec.c_str());
    std::abort();
  }
  if (!raycal::ParseBoardSpec(board.ToSpec(), &again, &error) || again.ToSpec() != board.ToSpec()) {
    std::fprintf(stderr, "'%s' gives ToSpec '%s', which does not parse back: %s\n", spec.c_str(),
                 board.ToSpec().c_str(), error.c_str());
    std::abort();
  }
  if (board.NumPoints() <= 100000) {
    const auto points = board.PointsInBoard();
    if (static_cast<int>(points.size()) != board.NumPoints()) std::abort();
  }
  // Diameter() compares every pair of points: 6 s for the 8,240 points of charuco:825x11 under the
  // sanitizers, so only small boards (the finding is reported, not a parser fault).
  if (board.NumPoints() <= 1000) (void)board.Diameter();
  return 0;
}
