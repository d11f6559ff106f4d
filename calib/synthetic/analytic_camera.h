// Analytic cameras with exact ground truth, for the synthetic rig (`raycal render`), the tests and
// the benchmarks. They are the truth that calibration results are measured against; none of the
// calibrator's code may use them.
//
// Frames and units: x_in_cam in metres in the camera frame (z forward for the pinhole), pixels
// (u, v) with integer values at pixel centres (OpenCV).
//
// Adding a camera: derive from AnalyticCamera, implement Project and Unproject so that they are
// exact inverses (the shared property test in analytic_camera_test.cc checks 1e-6 px round trips),
// add its name to MakeAnalyticCamera and to `raycal render --help`.
#ifndef RAYCAL_CALIB_SYNTHETIC_ANALYTIC_CAMERA_H_
#define RAYCAL_CALIB_SYNTHETIC_ANALYTIC_CAMERA_H_

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "calib/ray.h"

namespace raycal {

class AnalyticCamera {
 public:
  virtual ~AnalyticCamera() = default;

  // "pinhole", "wavy", "window", "fisheye", "hypercata", "spherecata", "rig3".
  virtual std::string Name() const = 0;
  virtual int Width() const = 0;   // pixels
  virtual int Height() const = 0;  // pixels
  // True when every ray passes through the camera frame's origin.
  virtual bool IsCentral() const = 0;

  // The pixel that sees x_in_cam. Returns false where no pixel of the image sees it (behind the
  // camera, outside the field of view or the image). For the non-central cameras the point is seen
  // by the one ray through it (found by the model's own exact solver).
  virtual bool Project(const Eigen::Vector3d& x_in_cam, Eigen::Vector2d* pixel) const = 0;
  // The ray seen by a pixel, in the camera frame. Returns false for pixels that see nothing
  // (outside the image circle of a fisheye, outside the mirror, between the cameras of a rig).
  virtual bool Unproject(const Eigen::Vector2d& pixel, Ray* ray_in_cam) const = 0;

  // Parameters as written to the ground truth (name -> value), for reports.
  virtual std::vector<std::pair<std::string, double>> Parameters() const = 0;
};

// Makes one of the named cameras with the synthetic rig's default parameters at the given image
// size (0 = the camera's default size). Returns nullptr and a sentence in *error for an unknown
// name.
std::unique_ptr<AnalyticCamera> MakeAnalyticCamera(const std::string& name, int width, int height,
                                                   std::string* error);

}  // namespace raycal

#endif  // RAYCAL_CALIB_SYNTHETIC_ANALYTIC_CAMERA_H_
