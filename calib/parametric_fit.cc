#include "calib/parametric_fit.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

#include "calib/anchor_camera.h"
#include "calib/parametric_camera.h"

namespace raycal {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
constexpr int kNumParams = 19;  // ParametricModel::params
constexpr int kFirstCoefficient = 5;

constexpr ParametricKind kAllKinds[] = {ParametricKind::kOpenCV4,  ParametricKind::kOpenCV5,
                                        ParametricKind::kOpenCV8,  ParametricKind::kOpenCV12,
                                        ParametricKind::kOpenCV14, ParametricKind::kKannalaBrandt,
                                        ParametricKind::kOmnidir};

bool IsPinhole(ParametricKind kind) {
  return kind != ParametricKind::kKannalaBrandt && kind != ParametricKind::kOmnidir;
}

// The kind's projection of x_in_cam for any scalar type; p as ParametricModel::params. The
// fisheye and omnidir kinds are calib/parametric_camera.h's families with their parameter layout.
template <typename T>
bool ProjectKind(ParametricKind kind, const T* p, const Eigen::Matrix<T, 3, 1>& x, T* pixel) {
  if (kind == ParametricKind::kKannalaBrandt) {
    if (!(x.z() > T(0.0))) return false;
    const T anchor[10] = {p[0], p[1], p[2], p[3], p[5], p[6], p[7], p[8], T(0.0), T(0.0)};
    return parametric::ProjectWith(AnchorFamily::kKannalaBrandt, anchor, x, pixel);
  }
  if (kind == ParametricKind::kOmnidir) {
    const T anchor[10] = {p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], T(0.0)};
    return parametric::ProjectWith(AnchorFamily::kUnified, anchor, x, pixel);
  }
  if (!(x.z() > T(0.0))) return false;
  T xd, yd;
  parametric::DistortOpenCV(p + kFirstCoefficient, NumDistortionCoefficients(kind),
                            T(x.x() / x.z()), T(x.y() / x.z()), &xd, &yd);
  pixel[0] = p[0] * xd + p[2];
  pixel[1] = p[1] * yd + p[3];
  return true;
}

struct RayReprojectionCost {
  RayReprojectionCost(ParametricKind kind, const Eigen::Vector2d& pixel,
                      const Eigen::Vector3d& direction_in_raycal)
      : kind(kind), pixel(pixel), direction_in_raycal(direction_in_raycal) {}

  template <typename T>
  bool operator()(const T* params, const T* cam_from_raycal, T* residual) const {
    const T d[3] = {T(direction_in_raycal.x()), T(direction_in_raycal.y()),
                    T(direction_in_raycal.z())};
    Eigen::Matrix<T, 3, 1> x_in_cam;
    ceres::AngleAxisRotatePoint(cam_from_raycal, d, x_in_cam.data());
    T projected[2];
    if (!ProjectKind(kind, params, x_in_cam, projected)) return false;
    residual[0] = projected[0] - T(pixel.x());
    residual[1] = projected[1] - T(pixel.y());
    return true;
  }

  ParametricKind kind;
  Eigen::Vector2d pixel;
  Eigen::Vector3d direction_in_raycal;
};

// The parameters the kind does not have (held at 0 in the fit).
std::vector<int> UnusedParams(ParametricKind kind) {
  std::vector<int> unused;
  if (kind != ParametricKind::kOmnidir) unused.push_back(4);
  for (int i = kFirstCoefficient + NumDistortionCoefficients(kind); i < kNumParams; ++i) {
    unused.push_back(i);
  }
  return unused;
}

}  // namespace

std::string ParametricKindName(ParametricKind kind) {
  switch (kind) {
    case ParametricKind::kOpenCV4:
      return "opencv4";
    case ParametricKind::kOpenCV5:
      return "opencv5";
    case ParametricKind::kOpenCV8:
      return "opencv8";
    case ParametricKind::kOpenCV12:
      return "opencv12";
    case ParametricKind::kOpenCV14:
      return "opencv14";
    case ParametricKind::kKannalaBrandt:
      return "kannala-brandt";
    case ParametricKind::kOmnidir:
      return "omnidir";
  }
  return "";
}

bool ParseParametricKind(const std::string& name, ParametricKind* kind) {
  for (ParametricKind k : kAllKinds) {
    if (name == ParametricKindName(k)) {
      *kind = k;
      return true;
    }
  }
  return false;
}

int NumDistortionCoefficients(ParametricKind kind) {
  switch (kind) {
    case ParametricKind::kOpenCV4:
      return 4;
    case ParametricKind::kOpenCV5:
      return 5;
    case ParametricKind::kOpenCV8:
      return 8;
    case ParametricKind::kOpenCV12:
      return 12;
    case ParametricKind::kOpenCV14:
      return 14;
    case ParametricKind::kKannalaBrandt:
      return 4;
    case ParametricKind::kOmnidir:
      return 4;
  }
  return 0;
}

int NumIntrinsics(ParametricKind kind) {
  return 4 + NumDistortionCoefficients(kind) + (kind == ParametricKind::kOmnidir ? 1 : 0);
}

double MaxAngleDeg(ParametricKind kind) {
  return kind == ParametricKind::kOmnidir ? 180.0 : kFrontMaxAngleDeg;
}

std::vector<double> ParametricModel::Coefficients() const {
  return std::vector<double>(params.begin() + kFirstCoefficient,
                             params.begin() + kFirstCoefficient + NumDistortionCoefficients(kind));
}

bool ParametricModel::Project(const Eigen::Vector3d& x_in_cam, Eigen::Vector2d* pixel) const {
  return ProjectKind(kind, params.data(), x_in_cam, pixel->data());
}

bool ParametricModel::UnprojectNear(const Eigen::Vector2d& pixel, const Eigen::Vector3d& guess,
                                    Eigen::Vector3d* direction) const {
  Eigen::Vector3d d = guess.normalized();
  Eigen::Vector2d projected;
  for (int i = 0; i < 30; ++i) {
    if (!Project(d, &projected)) return false;
    const Eigen::Vector2d residual = projected - pixel;
    if (residual.norm() < 1e-10) break;
    // Steps on the tangent plane of the sphere at d.
    const Eigen::Vector3d e1 = d.unitOrthogonal(), e2 = d.cross(e1);
    constexpr double kStep = 1e-7;
    Eigen::Matrix2d jacobian;
    for (int axis = 0; axis < 2; ++axis) {
      const Eigen::Vector3d offset = kStep * (axis == 0 ? e1 : e2);
      Eigen::Vector2d plus, minus;
      if (!Project((d + offset).normalized(), &plus) ||
          !Project((d - offset).normalized(), &minus)) {
        return false;
      }
      jacobian.col(axis) = (plus - minus) / (2.0 * kStep);
    }
    const Eigen::Vector2d step = jacobian.partialPivLu().solve(-residual);
    if (!step.allFinite()) return false;
    d = (d + step.x() * e1 + step.y() * e2).normalized();
  }
  *direction = d;
  return Project(d, &projected) && (projected - pixel).norm() < 1e-6;
}

int DefaultSampleStep(int width, int height) {
  const double step = std::sqrt(static_cast<double>(width) * height / kDefaultSamples);
  return std::max(1, static_cast<int>(std::lround(step)));
}

RaySamples SampleCalibratedRays(const GenericCamera& camera, int step_px) {
  RaySamples samples;
  for (double v = step_px / 2; v < camera.height; v += step_px) {
    for (double u = step_px / 2; u < camera.width; u += step_px) {
      Ray ray;
      if (!camera.Unproject({u, v}, &ray, Reach::kCalibrated)) continue;
      samples.pixels.emplace_back(u, v);
      samples.directions.push_back(ray.direction.normalized());
    }
  }
  return samples;
}

FitError MeasureFitError(const RaySamples& samples, const ParametricModel& model) {
  FitError error;
  error.num_samples = static_cast<int>(samples.pixels.size());
  const double min_z = std::cos(MaxAngleDeg(model.kind) * kDeg);
  double sum_deg2 = 0.0, sum_px2 = 0.0;
  for (size_t i = 0; i < samples.pixels.size(); ++i) {
    const Eigen::Vector3d d_in_cam = model.cam_from_raycal * samples.directions[i];
    Eigen::Vector2d projected;
    Eigen::Vector3d unprojected;
    if (!(d_in_cam.z() > min_z) || !model.Project(d_in_cam, &projected) ||
        !model.UnprojectNear(samples.pixels[i], d_in_cam, &unprojected)) {
      continue;
    }
    const double px = (projected - samples.pixels[i]).norm();
    const double deg =
        std::atan2(unprojected.cross(d_in_cam).norm(), unprojected.dot(d_in_cam)) / kDeg;
    sum_px2 += px * px;
    sum_deg2 += deg * deg;
    error.max_px = std::max(error.max_px, px);
    error.max_deg = std::max(error.max_deg, deg);
    ++error.num_held;
  }
  if (error.num_held > 0) {
    error.rms_px = std::sqrt(sum_px2 / error.num_held);
    error.rms_deg = std::sqrt(sum_deg2 / error.num_held);
  }
  return error;
}

bool FitParametricModel(const RaySamples& samples, ParametricKind kind,
                        const ParametricModel* start, ParametricFit* fit, std::string* error) {
  const double min_z = std::cos(MaxAngleDeg(kind) * kDeg);
  std::vector<Eigen::Vector2d> pixels;
  std::vector<Eigen::Vector3d> directions;
  for (size_t i = 0; i < samples.pixels.size(); ++i) {
    const Eigen::Vector3d d = start != nullptr
                                  ? Eigen::Vector3d(start->cam_from_raycal * samples.directions[i])
                                  : samples.directions[i];
    if (d.z() > min_z) {
      pixels.push_back(samples.pixels[i]);
      directions.push_back(samples.directions[i]);
    }
  }
  const std::string name = ParametricKindName(kind);
  if (pixels.size() < static_cast<size_t>(kMinFitSamples)) {
    *error = name + ": only " + std::to_string(pixels.size()) +
             " sampled pixels of the calibrated region see within " +
             std::to_string(static_cast<int>(MaxAngleDeg(kind))) +
             " degrees of the optical axis (at least " + std::to_string(kMinFitSamples) +
             " needed)";
    return false;
  }

  ParametricModel model;
  model.kind = kind;
  Eigen::Vector3d rotation = Eigen::Vector3d::Zero();  // angle-axis, cam_from_raycal
  if (start != nullptr) {
    model.params = start->params;
    for (int i : UnusedParams(kind)) model.params[i] = 0.0;
    const Eigen::AngleAxisd angle_axis(start->cam_from_raycal);
    rotation = angle_axis.angle() * angle_axis.axis();
  } else {
    const double pinhole_xi = 0.0;
    const AnchorFamily family = kind == ParametricKind::kKannalaBrandt
                                    ? AnchorFamily::kKannalaBrandt
                                    : AnchorFamily::kUnified;
    AnchorCamera initial;
    if (!InitialAnchorCamera(family, pixels, directions, IsPinhole(kind) ? &pinhole_xi : nullptr,
                             &initial)) {
      *error = name + ": no initial focal length and principal point fit the rays";
      return false;
    }
    std::copy(initial.params.begin(), initial.params.begin() + 4, model.params.begin());
    if (kind == ParametricKind::kOmnidir) model.params[4] = initial.params[4];
  }

  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  for (size_t i = 0; i < pixels.size(); ++i) {
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<RayReprojectionCost, 2, kNumParams, 3>(
                                 new RayReprojectionCost(kind, pixels[i], directions[i])),
                             nullptr, model.params.data(), rotation.data());
  }
  ceres::SubsetManifold unused(kNumParams, UnusedParams(kind));
  problem.SetManifold(model.params.data(), &unused);
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = 200;
  options.function_tolerance = 1e-14;
  options.gradient_tolerance = 1e-14;
  options.parameter_tolerance = 1e-12;
  options.num_threads = 1;
  options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  if (!summary.IsSolutionUsable() || !(model.params[0] > 0.0) || !(model.params[1] > 0.0)) {
    *error = name + ": the fit failed (" + summary.message + ")";
    return false;
  }
  const double angle = rotation.norm();
  model.cam_from_raycal = angle > 0.0
                              ? Eigen::AngleAxisd(angle, rotation / angle).toRotationMatrix()
                              : Eigen::Matrix3d::Identity();
  fit->model = model;
  fit->error = MeasureFitError(samples, model);
  return true;
}

bool FitParametricModels(const RaySamples& samples, const std::vector<ParametricKind>& kinds,
                         std::vector<ParametricFit>* fits, std::vector<std::string>* failures) {
  const size_t first = fits->size();
  // The OpenCV pinhole kinds in increasing order, each starting from the previous one fitted.
  const ParametricModel* previous_pinhole = nullptr;
  ParametricModel previous;
  for (ParametricKind kind : kAllKinds) {
    if (std::find(kinds.begin(), kinds.end(), kind) == kinds.end()) continue;
    ParametricFit fit;
    std::string error;
    const bool nested = IsPinhole(kind) && kind != ParametricKind::kOpenCV4;
    if (!FitParametricModel(samples, kind, nested ? previous_pinhole : nullptr, &fit, &error)) {
      failures->push_back(error);
      continue;
    }
    if (nested) {
      previous = fit.model;
      previous_pinhole = &previous;
    }
    fits->push_back(fit);
  }
  return fits->size() > first;
}

size_t ChooseParametricFit(const std::vector<ParametricFit>& fits) {
  int most_held = 0;
  for (const ParametricFit& fit : fits) most_held = std::max(most_held, fit.error.num_held);
  auto holds_most = [&](const ParametricFit& fit) {
    return fit.error.num_held >= most_held - 0.005 * fit.error.num_samples;
  };
  double best = std::numeric_limits<double>::infinity();
  for (const ParametricFit& fit : fits) {
    if (holds_most(fit)) best = std::min(best, fit.error.rms_deg);
  }
  const double good_enough = std::max(1.1 * best, best + 0.001);
  size_t chosen = fits.size();
  for (size_t i = 0; i < fits.size(); ++i) {
    if (!holds_most(fits[i]) || fits[i].error.rms_deg > good_enough) continue;
    if (chosen == fits.size() ||
        NumIntrinsics(fits[i].model.kind) < NumIntrinsics(fits[chosen].model.kind)) {
      chosen = i;
    }
  }
  return chosen;
}

}  // namespace raycal
