// OpenCV's parametric calibrations as the baseline that `raycal evaluate` measures raycal against:
// the pinhole with 5 distortion terms, the rational model (8 terms), the Kannala-Brandt fisheye
// (cv::fisheye) and Mei's unified omnidirectional model (cv::omnidir, opencv_contrib ccalib).
//
// Frames and units: the camera frame of the fitted model (z along its optical axis), metres;
// pixels (u, v) with integer values at pixel centres, as OpenCV uses them.
//
// Rays: OpenCV's undistortPoints functions return points on the plane z = 1 and so cannot express
// rays at or beyond 90 degrees off the axis. The fisheye and omnidirectional models are the
// Kannala-Brandt and unified families of calib/anchor_camera.h (plus a skew term), so Unproject
// inverts them with AnchorCamera::Unproject (Newton's method, valid beyond 90 degrees while the
// distortion stays monotonic, checked by projecting back); the pinhole models by
// cv::undistortPoints (they only see the front half-space).
#ifndef RAYCAL_TOOLS_OPENCV_BASELINE_H_
#define RAYCAL_TOOLS_OPENCV_BASELINE_H_

#include <Eigen/Geometry>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "calib/board.h"
#include "calib/match.h"

namespace raycal {

enum class OpenCvModel { kPinhole, kRational, kFisheye, kOmnidir };

// "pinhole", "rational", "fisheye", "omnidir".
std::string OpenCvModelName(OpenCvModel model);
bool ParseOpenCvModel(const std::string& name, OpenCvModel* model);

struct OpenCvCamera {
  OpenCvModel model = OpenCvModel::kPinhole;
  int width = 0;              // pixels
  int height = 0;             // pixels
  cv::Mat camera_matrix;      // 3x3 CV_64F
  cv::Mat distortion;         // CV_64F row: 5, 8 or 4 terms (fisheye), 4 terms (omnidir)
  double xi = 0.0;            // omnidir only
  double train_rms_px = 0.0;  // the RMS reprojection error the calibration function returned
  int num_train_images = 0;   // images OpenCV kept (omnidir drops images it cannot initialise)
  // "name: reason" of the images the fit left out (fewer than 6 points; cv::fisheye: extrinsics
  // that cannot be initialised; cv::omnidir: images it dropped).
  std::vector<std::string> left_out;

  // The unit ray direction of `pixel` in the camera frame. False where the model has no ray there
  // (the inversion does not converge or leaves the model's monotonic range).
  bool Unproject(const Eigen::Vector2d& pixel, Eigen::Vector3d* direction) const;
  // Projections of camera-frame points (metres) by OpenCV's own projectPoints functions.
  std::vector<Eigen::Vector2d> Project(const std::vector<Eigen::Vector3d>& x_in_cam) const;
};

struct OpenCvFitOptions {
  // Initial focal length for cv::fisheye and cv::omnidir, pixels; 0 = max(width, height) / pi
  // (an equidistant lens whose 180 degrees span the image's long side). cv::fisheye::calibrate
  // fails without a guess.
  double focal_guess_px = 0.0;
};

// Calibrates `model` on `images` (detected points, point ids set) of `board`. Returns false with a
// sentence when OpenCV throws or fails (too few images, no convergence).
//
// cv::fisheye::calibrate stops with an exception at the first image whose extrinsics it cannot
// initialise (InitExtrinsics: a board reaching 90 degrees off the axis under the focal guess, or an
// ill-conditioned homography, CALIB_CHECK_COND). As OpenCV's samples do, such images are left out:
// each image is first tried alone (its extrinsics initialised from the guess, one iteration), the
// failing ones dropped; the rest are calibrated, and while that fails, the first image that
// CALIB_CHECK_COND names is dropped and the rest calibrated again (without the flag). Once it
// converges, the worst view is dropped and the rest calibrated again while its reprojection RMS is
// over 3 times the median view's and over 0.5 px (as users drop outlier views: cv::fisheye cannot
// represent points 90 degrees or more off the axis, and a board reaching there pulls the whole
// fit), keeping at least 3 views.
[[nodiscard]] bool FitOpenCvCamera(OpenCvModel model, const std::vector<ImageMatches>& images,
                                   int width, int height, const OpenCvFitOptions& options,
                                   OpenCvCamera* camera, std::string* error);

// Held-out evaluation with the model fixed: the pose from the model's rays (cv::solvePnP on the
// rays in front of the camera), refined by Levenberg-Marquardt (Ceres) on the reprojection error,
// then each point's reprojection error in pixels (*errors_px, one per match, in order). False with
// a sentence when fewer than 6 points have a ray or the pose cannot be found.
[[nodiscard]] bool EvaluateOpenCvHeldOut(const OpenCvCamera& camera, const ImageMatches& image,
                                         std::vector<double>* errors_px, std::string* error);

}  // namespace raycal

#endif  // RAYCAL_TOOLS_OPENCV_BASELINE_H_
