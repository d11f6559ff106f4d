// Pixel-to-board matches: everything calib/ learns from images.
//
// Pixel convention (whole project): (u, v) in pixels, u to the right, v down, integer values at
// pixel centres (OpenCV). Board points are in the board frame of calib/board.h, metres, z = 0.
#ifndef RAYCAL_CALIB_MATCH_H_
#define RAYCAL_CALIB_MATCH_H_

#include <Eigen/Core>
#include <string>
#include <vector>

namespace raycal {

// One pixel that sees one point of a board.
struct Match {
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();       // (u, v), pixels
  Eigen::Vector2d x_in_board = Eigen::Vector2d::Zero();  // metres, on the plane z = 0
  // Index of the detected board point (row-major, calib/board.h), or -1 for a point whose board
  // coordinates were interpolated at a chosen pixel (dense matching).
  int point_id = -1;
};

// The matches of one image of a board.
struct ImageMatches {
  std::string name;  // where they came from (an image file name), for messages and reports
  std::vector<Match> matches;
};

}  // namespace raycal

#endif  // RAYCAL_CALIB_MATCH_H_
