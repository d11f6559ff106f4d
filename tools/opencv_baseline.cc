#include "tools/opencv_baseline.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <opencv2/calib3d.hpp>
#include <opencv2/ccalib/omnidir.hpp>
#include <opencv2/core/eigen.hpp>

#include "calib/anchor_camera.h"

namespace raycal {
namespace {

using Points3 = std::vector<cv::Point3d>;
using Points2 = std::vector<cv::Point2d>;

void ToCv(const ImageMatches& image, Points3* object, Points2* pixels) {
  object->clear();
  pixels->clear();
  for (const Match& m : image.matches) {
    object->emplace_back(m.x_in_board.x(), m.x_in_board.y(), 0.0);
    pixels->emplace_back(m.pixel.x(), m.pixel.y());
  }
}

// The fisheye and omnidirectional models are calib/'s anchor families (calib/anchor_camera.h) with
// a skew term; `pixel` with the skew removed, for AnchorCamera::Unproject.
Eigen::Vector2d WithoutSkew(const cv::Mat& k, const Eigen::Vector2d& pixel) {
  const double s = k.at<double>(0, 1), fy = k.at<double>(1, 1), cy = k.at<double>(1, 2);
  return {pixel.x() - s * (pixel.y() - cy) / fy, pixel.y()};
}

AnchorCamera AsAnchorCamera(OpenCvModel model, const cv::Mat& k, const cv::Mat& d, double xi) {
  AnchorCamera camera;
  camera.family =
      model == OpenCvModel::kFisheye ? AnchorFamily::kKannalaBrandt : AnchorFamily::kUnified;
  camera.params = {k.at<double>(0, 0), k.at<double>(1, 1), k.at<double>(0, 2), k.at<double>(1, 2)};
  // kKannalaBrandt: k1..k4; kUnified: xi, then k1, k2, p1, p2 (omnidir has no k3: it stays 0).
  const int first = model == OpenCvModel::kFisheye ? 4 : 5;
  if (model == OpenCvModel::kOmnidir) camera.params[4] = xi;
  for (int i = 0; i < 4; ++i) camera.params[first + i] = d.at<double>(i);
  return camera;
}

// Reprojection residuals of one image for a pose (angle-axis, translation); numeric derivatives
// because the projection is OpenCV's own.
struct PoseReprojection {
  const OpenCvCamera* camera;
  const ImageMatches* image;

  bool operator()(const double* pose, double* residuals) const {
    std::vector<Eigen::Vector3d> x_in_cam;
    x_in_cam.reserve(image->matches.size());
    for (const Match& m : image->matches) {
      const double x_in_board[3] = {m.x_in_board.x(), m.x_in_board.y(), 0.0};
      double x[3];
      ceres::AngleAxisRotatePoint(pose, x_in_board, x);
      x_in_cam.emplace_back(x[0] + pose[3], x[1] + pose[4], x[2] + pose[5]);
    }
    const std::vector<Eigen::Vector2d> pixels = camera->Project(x_in_cam);
    for (size_t i = 0; i < pixels.size(); ++i) {
      residuals[2 * i] = pixels[i].x() - image->matches[i].pixel.x();
      residuals[2 * i + 1] = pixels[i].y() - image->matches[i].pixel.y();
    }
    return true;
  }
};

}  // namespace

std::string OpenCvModelName(OpenCvModel model) {
  switch (model) {
    case OpenCvModel::kPinhole:
      return "pinhole";
    case OpenCvModel::kRational:
      return "rational";
    case OpenCvModel::kFisheye:
      return "fisheye";
    case OpenCvModel::kOmnidir:
      return "omnidir";
  }
  return "";
}

bool ParseOpenCvModel(const std::string& name, OpenCvModel* model) {
  for (OpenCvModel m : {OpenCvModel::kPinhole, OpenCvModel::kRational, OpenCvModel::kFisheye,
                        OpenCvModel::kOmnidir}) {
    if (OpenCvModelName(m) == name) {
      *model = m;
      return true;
    }
  }
  return false;
}

bool OpenCvCamera::Unproject(const Eigen::Vector2d& pixel, Eigen::Vector3d* direction) const {
  switch (model) {
    case OpenCvModel::kPinhole:
    case OpenCvModel::kRational: {
      Points2 in = {cv::Point2d(pixel.x(), pixel.y())}, out;
      cv::undistortPoints(
          in, out, camera_matrix, distortion, cv::noArray(), cv::noArray(),
          cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-14));
      if (!std::isfinite(out[0].x) || !std::isfinite(out[0].y)) return false;
      *direction = Eigen::Vector3d(out[0].x, out[0].y, 1.0).normalized();
      return true;
    }
    case OpenCvModel::kFisheye:
    case OpenCvModel::kOmnidir:
      return AsAnchorCamera(model, camera_matrix, distortion, xi)
          .Unproject(WithoutSkew(camera_matrix, pixel), direction);
  }
  return false;
}

std::vector<Eigen::Vector2d> OpenCvCamera::Project(
    const std::vector<Eigen::Vector3d>& x_in_cam) const {
  Points3 object;
  for (const Eigen::Vector3d& x : x_in_cam) object.emplace_back(x.x(), x.y(), x.z());
  Points2 image;
  const cv::Vec3d zero(0, 0, 0);
  switch (model) {
    case OpenCvModel::kPinhole:
    case OpenCvModel::kRational:
      cv::projectPoints(object, zero, zero, camera_matrix, distortion, image);
      break;
    case OpenCvModel::kFisheye:
      cv::fisheye::projectPoints(object, image, zero, zero, camera_matrix, distortion);
      break;
    case OpenCvModel::kOmnidir: {
      cv::Mat object_mat(1, static_cast<int>(object.size()), CV_64FC3, object.data());
      cv::Mat image_mat;
      cv::omnidir::projectPoints(object_mat, image_mat, zero, zero, camera_matrix, xi, distortion);
      image.assign(image_mat.begin<cv::Point2d>(), image_mat.end<cv::Point2d>());
      break;
    }
  }
  std::vector<Eigen::Vector2d> pixels;
  pixels.reserve(image.size());
  for (const cv::Point2d& p : image) pixels.emplace_back(p.x, p.y);
  return pixels;
}

namespace {

constexpr int kFisheyeFlags = cv::fisheye::CALIB_USE_INTRINSIC_GUESS |
                              cv::fisheye::CALIB_RECOMPUTE_EXTRINSIC | cv::fisheye::CALIB_FIX_SKEW;

// The guess cv::fisheye starts from: `focal` pixels, the principal point at the image centre, no
// distortion.
void FisheyeGuess(double focal, int width, int height, cv::Mat* k, cv::Mat* d) {
  *k = (cv::Mat_<double>(3, 3) << focal, 0, (width - 1) / 2.0, 0, focal, (height - 1) / 2.0, 0, 0,
        1);
  *d = cv::Mat::zeros(1, 4, CV_64F);
}

// The index N of "... for input array N" in a CALIB_CHECK_COND message, or -1.
int CheckCondIndex(const std::string& message) {
  const std::string key = "input array ";
  const size_t at = message.find(key);
  if (at == std::string::npos) return -1;
  int index = -1;
  return std::sscanf(message.c_str() + at + key.size(), "%d", &index) == 1 ? index : -1;
}

// One cv::fisheye::calibrate of the views `use` (indices into object and pixels) from the guess.
struct FisheyeTry {
  bool converged = false;
  int check_cond_index = -1;  // when not converged: the view CALIB_CHECK_COND names, or -1
  std::string error;          // when not converged: OpenCV's message
  double rms = 0.0;
  std::vector<double> view_rms;  // per view of `use`, pixels
  cv::Mat k, d;
};

FisheyeTry TryFisheye(const std::vector<Points3>& object, const std::vector<Points2>& pixels,
                      const std::vector<size_t>& use, double focal, const cv::Size& size,
                      const cv::TermCriteria& criteria, int extra_flags) {
  FisheyeTry t;
  std::vector<Points3> o;
  std::vector<Points2> p;
  for (size_t i : use) o.push_back(object[i]), p.push_back(pixels[i]);
  FisheyeGuess(focal, size.width, size.height, &t.k, &t.d);
  std::vector<cv::Mat> rvecs, tvecs;
  try {
    t.rms = cv::fisheye::calibrate(o, p, size, t.k, t.d, rvecs, tvecs, kFisheyeFlags | extra_flags,
                                   criteria);
  } catch (const cv::Exception& e) {
    t.error = e.msg;
    const int index = CheckCondIndex(e.msg);
    if (index >= 0 && index < static_cast<int>(use.size())) t.check_cond_index = index;
    return t;
  }
  t.converged = std::isfinite(t.rms);
  for (size_t i = 0; i < o.size(); ++i) {
    Points2 projected;
    cv::fisheye::projectPoints(o[i], projected, rvecs[i], tvecs[i], t.k, t.d);
    double sum_sq = 0.0;
    for (size_t j = 0; j < projected.size(); ++j) {
      const cv::Point2d diff = projected[j] - p[i][j];
      sum_sq += diff.dot(diff);
    }
    t.view_rms.push_back(std::sqrt(sum_sq / projected.size()));
  }
  return t;
}

// The outlier view of a converged try: the worst, when its RMS is over 3 times the median view's
// and over 0.5 px; -1 when there is none.
int OutlierView(const FisheyeTry& t) {
  std::vector<double> sorted = t.view_rms;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  const double median = sorted[sorted.size() / 2];
  const size_t worst = std::max_element(t.view_rms.begin(), t.view_rms.end()) - t.view_rms.begin();
  return t.view_rms[worst] > std::max(0.5, 3.0 * median) ? static_cast<int>(worst) : -1;
}

// cv::fisheye::calibrate with the views it cannot use left out (FitOpenCvCamera's comment): the
// indices of the views kept in *kept, the reasons of the others in result->left_out, the fit in
// result. Returns the training RMS, NaN when fewer than 3 views remain; throws OpenCV's exception
// when it fails without naming a view.
double FitFisheye(const std::vector<Points3>& object, const std::vector<Points2>& pixels,
                  const std::vector<std::string>& names, double focal, const cv::Size& size,
                  const cv::TermCriteria& criteria, std::vector<size_t>* kept,
                  OpenCvCamera* result) {
  std::vector<size_t> use;
  for (size_t i = 0; i < object.size(); ++i) {
    // The view alone, its extrinsics initialised from the guess, one iteration.
    const FisheyeTry alone = TryFisheye(object, pixels, {i}, focal, size,
                                        cv::TermCriteria(cv::TermCriteria::COUNT, 1, 0), 0);
    if (alone.error.empty()) {
      use.push_back(i);
    } else {
      result->left_out.push_back(names[i] + ": cv::fisheye cannot initialise its extrinsics");
    }
  }
  std::vector<std::pair<size_t, std::string>> dropped;  // view, reason
  FisheyeTry fit;
  while (use.size() >= 3) {
    fit = TryFisheye(object, pixels, use, focal, size, criteria, 0);
    int drop = -1;
    std::string reason;
    if (!fit.converged) {
      const FisheyeTry named =
          TryFisheye(object, pixels, use, focal, size, criteria, cv::fisheye::CALIB_CHECK_COND);
      if (named.check_cond_index < 0) {
        if (!fit.error.empty()) throw cv::Exception(cv::Error::StsError, fit.error, "", "", 0);
        break;
      }
      drop = named.check_cond_index;
      reason = "ill-conditioned for cv::fisheye (CALIB_CHECK_COND)";
    } else if (use.size() > 3 && (drop = OutlierView(fit)) >= 0) {
      char text[128];
      std::snprintf(text, sizeof(text), "reprojection RMS %.3g px, an outlier among the views",
                    fit.view_rms[drop]);
      reason = text;
    } else {
      break;
    }
    dropped.emplace_back(use[drop], reason);
    use.erase(use.begin() + drop);
  }
  if (use.size() < 3 || !fit.converged) {
    for (const auto& [view, reason] : dropped)
      result->left_out.push_back(names[view] + ": " + reason);
    *kept = use;
    return std::numeric_limits<double>::quiet_NaN();
  }
  // A view dropped while others spoilt the fit comes back when the fit with it converges without
  // an outlier.
  for (const auto& [view, reason] : dropped) {
    std::vector<size_t> with = use;
    with.push_back(view);
    const FisheyeTry t = TryFisheye(object, pixels, with, focal, size, criteria, 0);
    if (t.converged && OutlierView(t) < 0) {
      use = std::move(with);
      fit = t;
    } else {
      result->left_out.push_back(names[view] + ": " + reason);
    }
  }
  result->camera_matrix = fit.k;
  result->distortion = fit.d;
  *kept = use;
  return fit.rms;
}

}  // namespace

bool FitOpenCvCamera(OpenCvModel model, const std::vector<ImageMatches>& images, int width,
                     int height, const OpenCvFitOptions& options, OpenCvCamera* camera,
                     std::string* error) {
  OpenCvCamera result;
  std::vector<Points3> object;
  std::vector<Points2> pixels;
  std::vector<std::string> names;
  for (const ImageMatches& image : images) {
    if (image.matches.size() < 6) {
      result.left_out.push_back(image.name + ": fewer than 6 points");
      continue;
    }
    object.emplace_back();
    pixels.emplace_back();
    names.push_back(image.name);
    ToCv(image, &object.back(), &pixels.back());
  }
  if (object.size() < 3) {
    *error = "OpenCV's " + OpenCvModelName(model) +
             " calibration needs at least 3 images with 6 "
             "or more points; got " +
             std::to_string(object.size()) + ".";
    return false;
  }
  result.model = model;
  result.width = width;
  result.height = height;
  result.num_train_images = static_cast<int>(object.size());
  const cv::Size size(width, height);
  const double focal = options.focal_guess_px > 0 ? options.focal_guess_px
                                                  : std::max(width, height) / std::numbers::pi;
  std::vector<cv::Mat> rvecs, tvecs;
  const cv::TermCriteria criteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 200, 1e-12);
  try {
    switch (model) {
      case OpenCvModel::kPinhole:
      case OpenCvModel::kRational: {
        // calibrateCamera accepts single-precision points only.
        std::vector<std::vector<cv::Point3f>> object_f(object.size());
        std::vector<std::vector<cv::Point2f>> pixels_f(pixels.size());
        for (size_t i = 0; i < object.size(); ++i) {
          object_f[i].assign(object[i].begin(), object[i].end());
          pixels_f[i].assign(pixels[i].begin(), pixels[i].end());
        }
        result.train_rms_px = cv::calibrateCamera(
            object_f, pixels_f, size, result.camera_matrix, result.distortion, rvecs, tvecs,
            model == OpenCvModel::kRational ? cv::CALIB_RATIONAL_MODEL : 0, criteria);
        break;
      }
      case OpenCvModel::kFisheye: {
        std::vector<size_t> kept;
        result.train_rms_px =
            FitFisheye(object, pixels, names, focal, size, criteria, &kept, &result);
        result.num_train_images = static_cast<int>(kept.size());
        if (kept.size() < 3) {
          *error = "OpenCV's fisheye calibration failed: it can use " +
                   std::to_string(kept.size()) + " images only, at least 3 are needed.";
          return false;
        }
        break;
      }
      case OpenCvModel::kOmnidir: {
        std::vector<cv::Mat> object_mats, pixel_mats;
        for (size_t i = 0; i < object.size(); ++i) {
          object_mats.push_back(cv::Mat(object[i]).reshape(3, 1));
          pixel_mats.push_back(cv::Mat(pixels[i]).reshape(2, 1));
        }
        cv::Mat xi, used;
        result.train_rms_px = cv::omnidir::calibrate(
            object_mats, pixel_mats, size, result.camera_matrix, xi, result.distortion, rvecs,
            tvecs, cv::omnidir::CALIB_FIX_SKEW, criteria, used);
        result.xi = xi.at<double>(0);
        result.num_train_images = static_cast<int>(used.total());
        used.convertTo(used, CV_32S);
        std::vector<bool> was_used(names.size(), false);
        for (size_t i = 0; i < used.total(); ++i) {
          const int index = used.at<int>(static_cast<int>(i));
          if (index >= 0 && index < static_cast<int>(names.size())) was_used[index] = true;
        }
        for (size_t i = 0; i < names.size(); ++i) {
          if (!was_used[i]) result.left_out.push_back(names[i] + ": dropped by cv::omnidir");
        }
        break;
      }
    }
  } catch (const cv::Exception& e) {
    *error = "OpenCV's " + OpenCvModelName(model) + " calibration failed: " + e.msg;
    while (!error->empty() && std::isspace(static_cast<unsigned char>(error->back()))) {
      error->pop_back();  // OpenCV's exception texts end with a newline
    }
    return false;
  }
  result.camera_matrix.convertTo(result.camera_matrix, CV_64F);
  result.distortion = result.distortion.reshape(1, 1);
  result.distortion.convertTo(result.distortion, CV_64F);
  if (!std::isfinite(result.train_rms_px)) {
    *error = "OpenCV's " + OpenCvModelName(model) + " calibration did not converge.";
    return false;
  }
  *camera = std::move(result);
  return true;
}

bool EvaluateOpenCvHeldOut(const OpenCvCamera& camera, const ImageMatches& image,
                           std::vector<double>* errors_px, std::string* error) {
  // Initial pose: solvePnP on the model's rays in front of the camera, as an ideal pinhole.
  Points3 object;
  Points2 normalised;
  for (const Match& m : image.matches) {
    Eigen::Vector3d direction;
    if (!camera.Unproject(m.pixel, &direction) || direction.z() < 0.1) continue;
    object.emplace_back(m.x_in_board.x(), m.x_in_board.y(), 0.0);
    normalised.emplace_back(direction.x() / direction.z(), direction.y() / direction.z());
  }
  if (object.size() < 6) {
    *error = "image " + image.name + " has " + std::to_string(object.size()) +
             " points with a ray in front of the camera; at least 6 are needed for its pose.";
    return false;
  }
  cv::Vec3d rvec, tvec;
  if (!cv::solvePnP(object, normalised, cv::Matx33d::eye(), cv::noArray(), rvec, tvec)) {
    *error = "no pose found for image " + image.name + ".";
    return false;
  }
  double pose[6] = {rvec[0], rvec[1], rvec[2], tvec[0], tvec[1], tvec[2]};
  ceres::Problem problem;
  auto* cost =
      new ceres::NumericDiffCostFunction<PoseReprojection, ceres::CENTRAL, ceres::DYNAMIC, 6>(
          new PoseReprojection{&camera, &image}, ceres::TAKE_OWNERSHIP,
          2 * static_cast<int>(image.matches.size()));
  problem.AddResidualBlock(cost, nullptr, pose);
  ceres::Solver::Options options;
  options.max_num_iterations = 50;
  options.linear_solver_type = ceres::DENSE_QR;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  if (!summary.IsSolutionUsable()) {
    *error = "the pose refinement of image " + image.name + " failed: " + summary.message;
    return false;
  }
  std::vector<double> residuals(2 * image.matches.size());
  PoseReprojection{&camera, &image}(pose, residuals.data());
  errors_px->clear();
  for (size_t i = 0; i < image.matches.size(); ++i) {
    errors_px->push_back(std::hypot(residuals[2 * i], residuals[2 * i + 1]));
  }
  return true;
}

}  // namespace raycal
