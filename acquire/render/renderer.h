// The image renderer of the synthetic rig (`raycal render`): images of a board seen by an analytic
// camera (calib/synthetic/analytic_camera.h) by ray casting, and whole captured sets with their
// ground truth (format: docs/ground-truth.md).
//
// Image model, in this order:
//   1. each pixel is the mean of K x K supersample rays at offsets ((i + 0.5) / K - 0.5,
//      (j + 0.5) / K - 0.5) px from its centre; a supersample is the board's shade where its ray
//      meets the board plane from the front, the background where it misses the board, and
//      black (0) where the camera has no ray there (outside a fisheye's image circle, ...);
//   2. Gaussian blur of blur_sigma_px (optics);
//   3. vignetting: brightness times 1 - vignetting * (d / d_corner)^2, d the distance from the
//      image centre;
//   4. Gaussian noise of noise_sigma grey levels, seeded by (seed, image index);
//   5. rounding to 8-bit grey. Pixels none of whose supersamples has a ray stay exactly 0.
// Shades (grey levels): black 25, white 230, background 128 (mid grey).
//
// Board patterns: acquire/render/board_pattern.h, chosen per board kind by acquire/board_kinds.h.
#ifndef RAYCAL_ACQUIRE_RENDER_RENDERER_H_
#define RAYCAL_ACQUIRE_RENDER_RENDERER_H_

#include <Eigen/Geometry>
#include <cstdint>
#include <functional>
#include <memory>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "calib/board.h"
#include "calib/synthetic/analytic_camera.h"
#include "calib/synthetic/synthetic_rig.h"

namespace raycal {

struct RenderOptions {
  int supersample = 3;         // K: K x K rays per pixel, 1..8
  double blur_sigma_px = 0.5;  // 0: none
  double noise_sigma = 0.5;    // grey levels of 255; 0: none
  double vignetting = 0.0;     // brightness lost at the image corners, 0..1
  uint64_t seed = 1;           // for the noise

  [[nodiscard]] bool IsValid(std::string* error) const;
};

// Renders images of one board for one camera. The constructor unprojects the K x K supersample
// rays of every pixel once (float precision, ~1e-7 rad) and every Render reuses them.
class BoardRenderer {
 public:
  // Returns nullptr and a sentence in *error for invalid options or a ChArUco dictionary OpenCV
  // does not know.
  static std::unique_ptr<BoardRenderer> Create(const AnalyticCamera& camera, const Board& board,
                                               const RenderOptions& options, std::string* error);
  ~BoardRenderer();

  // A CV_8UC1 image of the board at cam_from_board; `image_index` seeds the noise.
  cv::Mat Render(const Eigen::Isometry3d& cam_from_board, int image_index) const;

 private:
  struct Impl;
  explicit BoardRenderer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

struct RenderSetOptions {
  RenderOptions render;
  bool write_rays = true;  // gt/rays.npy (W x H x 48 bytes); the rest of gt/ is always written
  // Called after each image is on disk with (images done, images in all), e.g. for progress.
  std::function<void(int, int)> progress;
};

// Writes a captured set in `dir` (acquire/captured_set.h: must not exist or be empty) of the views'
// images, board spec recorded, accept_reason "rendered", no detections; the ground truth under
// dir/gt/ first (camera.json, poses.json, points.json, rays.npy). Returns false and a sentence
// naming the file in *error; what was written before the failure stays valid.
[[nodiscard]] bool RenderCapturedSet(const AnalyticCamera& camera, const Board& board,
                                     const std::vector<SyntheticView>& views,
                                     const RenderSetOptions& options, const std::string& dir,
                                     std::string* error);

// The numpy .npy (format version 1.0) serialisation of a C-order little-endian float64 array.
std::string NpyFloat64(const std::vector<double>& values, const std::vector<size_t>& shape);

}  // namespace raycal

#endif  // RAYCAL_ACQUIRE_RENDER_RENDERER_H_
