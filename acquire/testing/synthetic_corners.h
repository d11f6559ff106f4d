// Test helper: a corners.vnl (docs/corners-vnl.md) of synthetic pinhole views with exact pixels,
// for the tests of the calibration job and of `raycal calibrate`. Header only (gtest assertions).
#ifndef RAYCAL_ACQUIRE_TESTING_SYNTHETIC_CORNERS_H_
#define RAYCAL_ACQUIRE_TESTING_SYNTHETIC_CORNERS_H_

#include <gtest/gtest.h>

#include <algorithm>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "acquire/corners_vnl.h"
#include "calib/synthetic/analytic_camera.h"
#include "calib/synthetic/synthetic_rig.h"

namespace raycal {

// Writes DIR/corners.vnl with `num_views` views of `board` (frames 0000.png, 0001.png, ...); the
// views in `without_board` are written as not found. Returns the file's path.
inline std::string WriteSyntheticCornersVnl(const std::string& dir, const Board& board,
                                            int num_views, const std::vector<int>& without_board) {
  std::string error;
  auto camera = MakeAnalyticCamera("pinhole", 0, 0, &error);
  EXPECT_TRUE(camera) << error;
  SyntheticRigOptions rig;
  rig.num_images = num_views;
  std::vector<SyntheticView> views;
  EXPECT_TRUE(MakeSyntheticViews(*camera, board, rig, &views, &error)) << error;
  std::vector<ImageDetection> images;
  for (size_t i = 0; i < views.size(); ++i) {
    ImageDetection image;
    image.filename = cv::format("%04zu.png", i);
    if (std::find(without_board.begin(), without_board.end(), static_cast<int>(i)) ==
        without_board.end()) {
      for (const Match& m : views[i].matches.matches)
        image.detection.points.push_back({m.point_id, m.pixel});
    }
    images.push_back(image);
  }
  const std::string path = dir + "/corners.vnl";
  EXPECT_TRUE(WriteCornersVnl(path, board, images, &error)) << error;
  return path;
}

}  // namespace raycal

#endif  // RAYCAL_ACQUIRE_TESTING_SYNTHETIC_CORNERS_H_
