#include "acquire/board_kinds.h"

#include <iterator>

#include "acquire/detect/detectors.h"

namespace raycal {
namespace {

constexpr double kCircleRadius = 0.3, kAsymmetricCircleRadius = 0.35;

// One entry per BoardKind, in enum order.
const BoardKindSupport kSupport[] = {
    {BoardKind::kCheckerboard,
     [](const Board& board, std::string*) { return MakeCheckerboardPattern(board); },
     [](const Board& board, const DetectorOptions& options, std::string*) {
       return MakeCheckerboardDetector(board, options);
     },
     0.0},
    {BoardKind::kCircles,
     [](const Board& board, std::string*) { return MakeCirclePattern(board, kCircleRadius); },
     [](const Board& board, const DetectorOptions& options, std::string*) {
       return MakeCircleGridDetector(board, options, CircleGridLayout::kSymmetric);
     },
     kCircleRadius},
    {BoardKind::kAsymmetricCircles,
     [](const Board& board, std::string*) {
       return MakeCirclePattern(board, kAsymmetricCircleRadius);
     },
     [](const Board& board, const DetectorOptions& options, std::string*) {
       return MakeCircleGridDetector(board, options, CircleGridLayout::kAsymmetric);
     },
     kAsymmetricCircleRadius},
    {BoardKind::kCharuco, MakeCharucoPattern, MakeCharucoDetector, 0.0},
};
static_assert(std::size(kSupport) == kNumBoardKinds, "one entry per BoardKind");

}  // namespace

const BoardKindSupport& KindSupport(BoardKind kind) { return kSupport[static_cast<int>(kind)]; }

}  // namespace raycal
