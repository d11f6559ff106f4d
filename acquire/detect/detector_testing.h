// Helpers shared by acquire/detect/'s tests (GoogleTest only): boards and analytic cameras by name,
// failing the calling test with the parser's sentence when the name is wrong.
#ifndef RAYCAL_ACQUIRE_DETECT_DETECTOR_TESTING_H_
#define RAYCAL_ACQUIRE_DETECT_DETECTOR_TESTING_H_

#include <gtest/gtest.h>

#include <memory>
#include <string>

#include "calib/board.h"
#include "calib/synthetic/analytic_camera.h"

namespace raycal {

inline Board MakeBoard(const std::string& spec) {
  Board board;
  std::string error;
  EXPECT_TRUE(ParseBoardSpec(spec, &board, &error)) << error;
  return board;
}

// The synthetic rig's camera `name` at its default size.
inline std::unique_ptr<AnalyticCamera> Camera(const std::string& name) {
  std::string error;
  auto camera = MakeAnalyticCamera(name, 0, 0, &error);
  EXPECT_TRUE(camera) << error;
  return camera;
}

}  // namespace raycal

#endif  // RAYCAL_ACQUIRE_DETECT_DETECTOR_TESTING_H_
