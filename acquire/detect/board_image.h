// Images of a board with exact ground truth, for the detectors' tests, benchmarks and evaluation
// (`raycal eval-detect`): each pixel is the mean of supersamples, each supersample the board's
// colour where the pixel's ray (calib/synthetic/analytic_camera.h) meets the board plane. The board
// pattern is evaluated analytically (no texture), so edges are exact up to the supersampling.
// Checkerboards and circle grids only; the synthetic rig's own renderer (`raycal render`) covers
// the full capture set.
//
// Pattern on the board (calib/board.h frame, metres): checkerboard squares of side SQUARE with
// corners at the points, the square before point 0 black; circles of radius 0.3 * SPACING
// (symmetric) or 0.35 * SPACING (asymmetric), black on white; a white margin of one square around
// the points' outline; grey (96) beyond the board and where rays miss it.
#ifndef RAYCAL_ACQUIRE_DETECT_BOARD_IMAGE_H_
#define RAYCAL_ACQUIRE_DETECT_BOARD_IMAGE_H_

#include <cstdint>

#include <Eigen/Geometry>
#include <opencv2/core/mat.hpp>

#include "calib/board.h"
#include "calib/synthetic/analytic_camera.h"

namespace raycal {

struct BoardImageOptions {
  int supersampling = 4;     // supersamples per pixel along each axis
  double blur_sigma_px = 0;  // Gaussian blur after sampling, pixels (0: none)
  double noise_sigma = 0;    // Gaussian noise, grey levels of 255
  uint64_t seed = 1;         // for the noise
  int black = 20, white = 235;
};

// A CV_8UC1 image of `board` seen by `camera` at cam_from_board.
cv::Mat RenderBoardImage(const AnalyticCamera& camera, const Board& board, const Eigen::Isometry3d& cam_from_board,
                         const BoardImageOptions& options = {});

}  // namespace raycal

#endif  // RAYCAL_ACQUIRE_DETECT_BOARD_IMAGE_H_
