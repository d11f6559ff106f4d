#include "calib/synthetic/analytic_camera.h"

#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <limits>

namespace raycal {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

// Pixel (u, v) lies on the image: pixel centres are integers, so the image spans
// [-0.5, size - 0.5) in each coordinate.
bool InImage(const Eigen::Vector2d& pixel, int width, int height) {
  return pixel.x() >= -0.5 && pixel.x() < width - 0.5 && pixel.y() >= -0.5 &&
         pixel.y() < height - 0.5;
}

// Largest radius at which the radial half of the distortion polynomial still increases (times a
// safety factor), so that Project never accepts a point from beyond the fold.
double MonotonicRadius(double k1, double k2, double k3) {
  double r = 0.0;
  const double step = 1e-3;
  while (r < 3.0) {
    const double r2 = (r + step) * (r + step);
    const double slope = 1.0 + 3.0 * k1 * r2 + 5.0 * k2 * r2 * r2 + 7.0 * k3 * r2 * r2 * r2;
    if (slope <= 0.0) break;
    r += step;
  }
  return 0.95 * r;
}

// Pinhole camera with OpenCV's Brown-Conrady distortion (k1 k2 p1 p2 k3), z forward.
class PinholeCamera : public AnalyticCamera {
 public:
  struct Intrinsics {
    double fx, fy, cx, cy;
    double k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0;
  };

  PinholeCamera(int width, int height, const Intrinsics& k)
      : width_(width), height_(height), k_(k), max_radius_(MonotonicRadius(k.k1, k.k2, k.k3)) {}

  std::string Name() const override { return "pinhole"; }
  int Width() const override { return width_; }
  int Height() const override { return height_; }
  bool IsCentral() const override { return true; }

  bool Project(const Eigen::Vector3d& x_in_cam, Eigen::Vector2d* pixel) const override {
    if (x_in_cam.z() <= 0.0) return false;
    const Eigen::Vector2d normalized = x_in_cam.head<2>() / x_in_cam.z();
    if (normalized.norm() > max_radius_) return false;
    const Eigen::Vector2d distorted = Distort(normalized, nullptr);
    *pixel = {k_.fx * distorted.x() + k_.cx, k_.fy * distorted.y() + k_.cy};
    return InImage(*pixel, width_, height_);
  }

  bool Unproject(const Eigen::Vector2d& pixel, Ray* ray_in_cam) const override {
    if (!InImage(pixel, width_, height_)) return false;
    const Eigen::Vector2d distorted((pixel.x() - k_.cx) / k_.fx, (pixel.y() - k_.cy) / k_.fy);
    // Newton on Distort(x) = distorted, from x = distorted; converges in a few steps for the
    // mild distortions used here and is iterated until the update vanishes.
    Eigen::Vector2d x = distorted;
    for (int i = 0; i < 50; ++i) {
      Eigen::Matrix2d d_distorted_d_x;
      const Eigen::Vector2d residual = Distort(x, &d_distorted_d_x) - distorted;
      const Eigen::Vector2d step = d_distorted_d_x.lu().solve(residual);
      x -= step;
      if (step.norm() <= 1e-16 * (1.0 + x.norm())) break;
    }
    if (!x.allFinite() || x.norm() > max_radius_ ||
        (Distort(x, nullptr) - distorted).norm() > 1e-12) {
      return false;
    }
    ray_in_cam->origin.setZero();
    ray_in_cam->direction = Eigen::Vector3d(x.x(), x.y(), 1.0).normalized();
    return true;
  }

  std::vector<std::pair<std::string, double>> Parameters() const override {
    return {{"fx", k_.fx}, {"fy", k_.fy}, {"cx", k_.cx}, {"cy", k_.cy}, {"k1", k_.k1},
            {"k2", k_.k2}, {"p1", k_.p1}, {"p2", k_.p2}, {"k3", k_.k3}};
  }

 protected:
  // Normalised undistorted -> normalised distorted coordinates, optionally with the Jacobian.
  virtual Eigen::Vector2d Distort(const Eigen::Vector2d& p,
                                  Eigen::Matrix2d* d_distorted_d_p) const {
    const double x = p.x(), y = p.y();
    const double r2 = x * x + y * y;
    const double radial = 1.0 + r2 * (k_.k1 + r2 * (k_.k2 + r2 * k_.k3));
    const Eigen::Vector2d distorted(x * radial + 2.0 * k_.p1 * x * y + k_.p2 * (r2 + 2.0 * x * x),
                                    y * radial + k_.p1 * (r2 + 2.0 * y * y) + 2.0 * k_.p2 * x * y);
    if (d_distorted_d_p != nullptr) {
      const double d_radial_d_r2 = k_.k1 + r2 * (2.0 * k_.k2 + 3.0 * r2 * k_.k3);
      Eigen::Matrix2d& j = *d_distorted_d_p;
      j(0, 0) = radial + 2.0 * x * x * d_radial_d_r2 + 2.0 * k_.p1 * y + 6.0 * k_.p2 * x;
      j(0, 1) = 2.0 * x * y * d_radial_d_r2 + 2.0 * k_.p1 * x + 2.0 * k_.p2 * y;
      j(1, 0) = 2.0 * x * y * d_radial_d_r2 + 2.0 * k_.p1 * x + 2.0 * k_.p2 * y;
      j(1, 1) = radial + 2.0 * y * y * d_radial_d_r2 + 6.0 * k_.p1 * y + 2.0 * k_.p2 * x;
    }
    return distorted;
  }

 private:
  int width_, height_;
  Intrinsics k_;
  double max_radius_;  // normalised undistorted radius, see MonotonicRadius
};

// A lens outside every parametric family: the pinhole's Brown-Conrady distortion plus a wavy,
// non-radial displacement (a moulded lens's ripple), in normalised coordinates m = (x/z, y/z):
//   distorted = BrownConrady(m) + amplitude * (sin(omega a1.m + phase1), sin(omega a2.m + phase2)),
// omega = 2 pi / wavelength, a1 and a2 unit vectors at angle1 and angle2 off the u axis. Each
// image axis ripples along its own oblique direction, so no radial or tangential polynomial
// represents it. amplitude * omega is kept well below 1 (here 0.045), so the map stays one to one
// and the pinhole's Newton inversion stays exact (Unproject checks the round trip to 1e-12).
class WavyCamera : public PinholeCamera {
 public:
  struct Wave {
    double amplitude;                       // normalised units (times f: pixels)
    double wavelength;                      // normalised units
    double angle1, angle2, phase1, phase2;  // radians
  };

  WavyCamera(int width, int height, const Intrinsics& k, const Wave& wave)
      : PinholeCamera(width, height, k),
        wave_(wave),
        omega_(2.0 * kPi / wave.wavelength),
        a1_(std::cos(wave.angle1), std::sin(wave.angle1)),
        a2_(std::cos(wave.angle2), std::sin(wave.angle2)) {}

  std::string Name() const override { return "wavy"; }

  std::vector<std::pair<std::string, double>> Parameters() const override {
    std::vector<std::pair<std::string, double>> params = PinholeCamera::Parameters();
    params.insert(params.end(), {{"wave_amplitude", wave_.amplitude},
                                 {"wave_wavelength", wave_.wavelength},
                                 {"wave_angle1_deg", wave_.angle1 / kDeg},
                                 {"wave_angle2_deg", wave_.angle2 / kDeg},
                                 {"wave_phase1", wave_.phase1},
                                 {"wave_phase2", wave_.phase2}});
    return params;
  }

 protected:
  Eigen::Vector2d Distort(const Eigen::Vector2d& p,
                          Eigen::Matrix2d* d_distorted_d_p) const override {
    Eigen::Vector2d distorted = PinholeCamera::Distort(p, d_distorted_d_p);
    const double t1 = omega_ * a1_.dot(p) + wave_.phase1, t2 = omega_ * a2_.dot(p) + wave_.phase2;
    distorted += wave_.amplitude * Eigen::Vector2d(std::sin(t1), std::sin(t2));
    if (d_distorted_d_p != nullptr) {
      d_distorted_d_p->row(0) += wave_.amplitude * omega_ * std::cos(t1) * a1_.transpose();
      d_distorted_d_p->row(1) += wave_.amplitude * omega_ * std::cos(t2) * a2_.transpose();
    }
    return distorted;
  }

 private:
  Wave wave_;
  double omega_;  // radians per normalised unit
  Eigen::Vector2d a1_, a2_;
};

// A pinhole (the `pinhole` camera's Brown-Conrady lens) behind a tilted flat window: a plate of
// glass of thickness t and refractive index n whose inner face is the plane normal . x = distance,
// the normal tilted off the optical axis. A ray leaves the centre along v, refracts into the glass
// at the inner face (Snell), and leaves the outer face (normal . x = distance + t) parallel to v
// again, shifted sideways by t sin(i) (1 - cos(i) / sqrt(n^2 - sin^2(i))), i the angle between v
// and the normal. The shift changes with i, so the camera is slightly non-central (ray origins a
// few millimetres apart; for boards at a metre close to central); the directions are the pinhole's.
// Project solves for the v whose shifted ray passes through the point (a fixed point, contracting
// by about shift / distance per step, iterated until it stops moving).
class WindowCamera : public AnalyticCamera {
 public:
  struct Window {
    double thickness_m, refractive_index, distance_m;
    double tilt_about_y, tilt_about_x;  // radians: the normal is z turned about y, then about x
  };

  WindowCamera(int width, int height, const PinholeCamera::Intrinsics& k, const Window& window)
      : inner_(width, height, k),
        window_(window),
        normal_(Eigen::AngleAxisd(window.tilt_about_x, Eigen::Vector3d::UnitX()) *
                Eigen::AngleAxisd(window.tilt_about_y, Eigen::Vector3d::UnitY()) *
                Eigen::Vector3d::UnitZ()) {}

  std::string Name() const override { return "window"; }
  int Width() const override { return inner_.Width(); }
  int Height() const override { return inner_.Height(); }
  bool IsCentral() const override { return false; }

  bool Project(const Eigen::Vector3d& x_in_cam, Eigen::Vector2d* pixel) const override {
    if (normal_.dot(x_in_cam) <= window_.distance_m + window_.thickness_m) return false;
    Eigen::Vector3d v = x_in_cam.normalized();
    for (int i = 0; i < 100; ++i) {
      Eigen::Vector3d exit;
      if (!ExitPoint(v, &exit)) return false;
      const Eigen::Vector3d next = (x_in_cam - exit).normalized();
      const double step = (next - v).norm();
      v = next;
      if (step <= 1e-16) break;
    }
    return inner_.Project(v, pixel);
  }

  bool Unproject(const Eigen::Vector2d& pixel, Ray* ray_in_cam) const override {
    Ray inner;
    Eigen::Vector3d exit;
    if (!inner_.Unproject(pixel, &inner) || !ExitPoint(inner.direction, &exit)) return false;
    ray_in_cam->direction = inner.direction;
    ray_in_cam->origin = exit - exit.dot(inner.direction) * inner.direction;
    return true;
  }

  std::vector<std::pair<std::string, double>> Parameters() const override {
    std::vector<std::pair<std::string, double>> params = inner_.Parameters();
    params.insert(params.end(), {{"window_thickness_m", window_.thickness_m},
                                 {"window_refractive_index", window_.refractive_index},
                                 {"window_distance_m", window_.distance_m},
                                 {"window_tilt_about_y_deg", window_.tilt_about_y / kDeg},
                                 {"window_tilt_about_x_deg", window_.tilt_about_x / kDeg}});
    return params;
  }

 private:
  // Where the ray leaving the centre along unit v leaves the window's outer face; false when v
  // runs parallel to the window or away from it.
  bool ExitPoint(const Eigen::Vector3d& v, Eigen::Vector3d* exit) const {
    const double cos_i = normal_.dot(v);
    if (cos_i <= 1e-6) return false;
    const Eigen::Vector3d entry = v * (window_.distance_m / cos_i);
    // Snell at the inner face, from air (1) into the glass (n): the tangential part shrinks by n.
    const Eigen::Vector3d tangential = (v - cos_i * normal_) / window_.refractive_index;
    const Eigen::Vector3d inside = tangential + std::sqrt(1.0 - tangential.squaredNorm()) * normal_;
    *exit = entry + inside * (window_.thickness_m / normal_.dot(inside));
    return true;
  }

  PinholeCamera inner_;
  Window window_;
  Eigen::Vector3d normal_;  // unit, of the window's faces, pointing away from the camera
};

// Shared part of the two central cameras with a circular field of view: a radial mapping
// r_pixels = focal * RadiusOfAngle(theta) about (cx, cy), theta the angle off the z axis, inside an
// image circle of half-angle max_theta.
class RadialCamera : public AnalyticCamera {
 public:
  RadialCamera(int width, int height, double max_theta)
      : width_(width),
        height_(height),
        max_theta_(max_theta),
        cx_((width - 1) / 2.0),
        cy_((height - 1) / 2.0) {}

  int Width() const override { return width_; }
  int Height() const override { return height_; }
  bool IsCentral() const override { return true; }

  bool Project(const Eigen::Vector3d& x_in_cam, Eigen::Vector2d* pixel) const override {
    const double rho = x_in_cam.head<2>().norm();
    const double theta = std::atan2(rho, x_in_cam.z());
    if (x_in_cam.norm() == 0.0 || theta > max_theta_) return false;
    const double r = focal_ * RadiusOfAngle(theta);
    const Eigen::Vector2d dir =
        rho > 0.0 ? Eigen::Vector2d(x_in_cam.head<2>() / rho) : Eigen::Vector2d(1.0, 0.0);
    *pixel = Eigen::Vector2d(cx_, cy_) + r * dir;
    return InImage(*pixel, width_, height_);
  }

  bool Unproject(const Eigen::Vector2d& pixel, Ray* ray_in_cam) const override {
    if (!InImage(pixel, width_, height_)) return false;
    const Eigen::Vector2d offset = pixel - Eigen::Vector2d(cx_, cy_);
    const double r = offset.norm();
    const double theta = AngleOfRadius(r / focal_);
    if (!(theta <= max_theta_)) return false;
    const Eigen::Vector2d dir = r > 0.0 ? Eigen::Vector2d(offset / r) : Eigen::Vector2d(1.0, 0.0);
    ray_in_cam->origin.setZero();
    ray_in_cam->direction =
        Eigen::Vector3d(std::sin(theta) * dir.x(), std::sin(theta) * dir.y(), std::cos(theta));
    return true;
  }

 protected:
  // Called by the derived constructor: the image circle (theta = max_theta) gets a radius just
  // inside the image's shorter half-side.
  void FitImageCircle() {
    focal_ = (0.5 * std::min(width_, height_) - 2.0) / RadiusOfAngle(max_theta_);
  }
  virtual double RadiusOfAngle(double theta) const = 0;  // increasing on [0, max_theta]
  virtual double AngleOfRadius(double radius) const = 0;

  int width_, height_;
  double max_theta_, cx_, cy_;
  double focal_ = 1.0;  // pixels
};

// Equidistant fisheye: r = f * theta.
class FisheyeCamera : public RadialCamera {
 public:
  FisheyeCamera(int width, int height, double fov) : RadialCamera(width, height, fov / 2) {
    FitImageCircle();
  }
  std::string Name() const override { return "fisheye"; }
  std::vector<std::pair<std::string, double>> Parameters() const override {
    return {{"f", focal_}, {"cx", cx_}, {"cy", cy_}, {"fov_deg", 2 * max_theta_ / kDeg}};
  }

 private:
  double RadiusOfAngle(double theta) const override { return theta; }
  double AngleOfRadius(double radius) const override { return radius; }
};

// Central catadioptric camera in the unified sphere model (Geyer-Daniilidis, Mei): the point is
// projected onto the unit sphere, then perspectively from (0, 0, -xi). 0 < xi < 1 is a hyperbolic
// mirror seen from its outer focus; the image is m = (xs, ys) / (zs + xi) times gamma.
class HypercataCamera : public RadialCamera {
 public:
  HypercataCamera(int width, int height, double xi, double fov)
      : RadialCamera(width, height, fov / 2), xi_(xi) {
    FitImageCircle();
  }
  std::string Name() const override { return "hypercata"; }
  std::vector<std::pair<std::string, double>> Parameters() const override {
    return {{"xi", xi_},
            {"gamma", focal_},
            {"cx", cx_},
            {"cy", cy_},
            {"fov_deg", 2 * max_theta_ / kDeg}};
  }

 private:
  double RadiusOfAngle(double theta) const override {
    return std::sin(theta) / (std::cos(theta) + xi_);
  }
  // Inverse of the above, lifting m back to the sphere: eta = (xi + sqrt(1 + (1 - xi^2) r^2)) /
  // (1 + r^2), point on the sphere (eta m, eta - xi).
  double AngleOfRadius(double radius) const override {
    const double r2 = radius * radius;
    const double eta = (xi_ + std::sqrt(1.0 + (1.0 - xi_ * xi_) * r2)) / (1.0 + r2);
    return std::atan2(eta * radius, eta - xi_);
  }

  double xi_;
};

// Non-central catadioptric camera: a pinhole at (0, 0, distance) looking down the -z axis at a
// spherical mirror of the given radius centred at the origin. The frame's z axis thus points from
// the mirror to the pinhole, the mean direction of the reflected rays. The pinhole does not
// occlude the scene (an idealisation). The image circle ends where reflected rays reach
// max_theta off the z axis.
class SpherecataCamera : public AnalyticCamera {
 public:
  SpherecataCamera(int width, int height, double radius, double distance, double fov)
      : width_(width),
        height_(height),
        radius_(radius),
        distance_(distance),
        cx_((width - 1) / 2.0),
        cy_((height - 1) / 2.0) {
    // Mirror angle beta (of the surface normal off the z axis) at the image circle: reflected
    // angle increases from 0 (beta = 0) to pi (the limb), so bisect for fov / 2.
    double lo = 0.0, hi = std::acos(radius_ / distance_);
    for (int i = 0; i < 200; ++i) {
      const double mid = 0.5 * (lo + hi);
      const Eigen::Vector3d p = radius_ * Eigen::Vector3d(std::sin(mid), 0.0, std::cos(mid));
      const Eigen::Vector3d reflected = Reflect(p, (p - Pinhole()).normalized());
      (std::acos(std::clamp(reflected.z(), -1.0, 1.0)) < fov / 2 ? lo : hi) = mid;
    }
    const Eigen::Vector3d edge = radius_ * Eigen::Vector3d(std::sin(lo), 0.0, std::cos(lo));
    max_tan_alpha_ = edge.x() / (distance_ - edge.z());
    focal_ = (0.5 * std::min(width_, height_) - 2.0) / max_tan_alpha_;
    fov_ = fov;
  }

  std::string Name() const override { return "spherecata"; }
  int Width() const override { return width_; }
  int Height() const override { return height_; }
  bool IsCentral() const override { return false; }

  bool Project(const Eigen::Vector3d& x_in_cam, Eigen::Vector2d* pixel) const override {
    if (x_in_cam.norm() <= radius_) return false;
    // The reflection point lies in the plane of the z axis and x: 2-D coordinates (rho, z) there.
    const double rho_x = x_in_cam.head<2>().norm();
    const Eigen::Vector2d e =
        rho_x > 0.0 ? Eigen::Vector2d(x_in_cam.head<2>() / rho_x) : Eigen::Vector2d(1.0, 0.0);
    const Eigen::Vector2d x2(rho_x, x_in_cam.z());
    const Eigen::Vector2d c2(0.0, distance_);
    // Reflection law at mirror angle beta: the normal bisects the directions to the pinhole and
    // to x, i.e. normal x (u_pinhole + u_x) = 0; negative at beta = 0.
    auto law = [&](double beta) {
      const Eigen::Vector2d n(std::sin(beta), std::cos(beta));
      const Eigen::Vector2d p = radius_ * n;
      const Eigen::Vector2d sum = (c2 - p).normalized() + (x2 - p).normalized();
      return n.x() * sum.y() - n.y() * sum.x();
    };
    // Bisect up to (nearly) the limb, then cut at the image circle exactly as Unproject does.
    double lo = 0.0, hi = (1.0 - 1e-9) * std::acos(radius_ / distance_);
    if (law(hi) < 0.0) return false;
    while (true) {
      const double mid = 0.5 * (lo + hi);
      if (mid <= lo || mid >= hi) break;
      (law(mid) < 0.0 ? lo : hi) = mid;
    }
    const double beta = 0.5 * (lo + hi);
    const Eigen::Vector2d n2(std::sin(beta), std::cos(beta));
    if ((x2 - radius_ * n2).dot(n2) <= 0.0) return false;  // x behind the tangent plane
    const Eigen::Vector3d p(radius_ * n2.x() * e.x(), radius_ * n2.x() * e.y(), radius_ * n2.y());
    // Pinhole frame: x the same, y and z flipped (looking down -z).
    const double depth = distance_ - p.z();
    *pixel = {focal_ * p.x() / depth + cx_, -focal_ * p.y() / depth + cy_};
    return InImageCircle(*pixel);
  }

  bool Unproject(const Eigen::Vector2d& pixel, Ray* ray_in_cam) const override {
    if (!InImageCircle(pixel)) return false;
    const Eigen::Vector2d m((pixel.x() - cx_) / focal_, (pixel.y() - cy_) / focal_);
    const Eigen::Vector3d d = Eigen::Vector3d(m.x(), -m.y(), -1.0).normalized();
    // Nearer intersection of pinhole + t d with the sphere |x| = radius.
    const Eigen::Vector3d c = Pinhole();
    const double b = c.dot(d);
    const double disc = b * b - (c.squaredNorm() - radius_ * radius_);
    if (disc < 0.0) return false;
    const Eigen::Vector3d p = c + (-b - std::sqrt(disc)) * d;
    const Eigen::Vector3d r = Reflect(p, d);
    ray_in_cam->direction = r;
    ray_in_cam->origin = p - p.dot(r) * r;
    return true;
  }

  std::vector<std::pair<std::string, double>> Parameters() const override {
    return {{"mirror_radius_m", radius_},
            {"pinhole_distance_m", distance_},
            {"f", focal_},
            {"cx", cx_},
            {"cy", cy_},
            {"fov_deg", fov_ / kDeg}};
  }

 private:
  Eigen::Vector3d Pinhole() const { return {0.0, 0.0, distance_}; }
  bool InImageCircle(const Eigen::Vector2d& pixel) const {
    const Eigen::Vector2d m((pixel.x() - cx_) / focal_, (pixel.y() - cy_) / focal_);
    return InImage(pixel, width_, height_) && m.norm() <= max_tan_alpha_;
  }
  // Direction `incident` reflected at mirror point p (normal p / radius).
  Eigen::Vector3d Reflect(const Eigen::Vector3d& p, const Eigen::Vector3d& incident) const {
    const Eigen::Vector3d n = p / radius_;
    return (incident - 2.0 * incident.dot(n) * n).normalized();
  }

  int width_, height_;
  double radius_, distance_, cx_, cy_;
  double max_tan_alpha_ = 0.0, focal_ = 1.0, fov_ = 0.0;
};

// Three undistorted pinholes side by side, each `width / 3` wide, fanned about the y axis so
// that each shared image edge of neighbours is a pair of parallel planes a slab `gap` apart: no
// point is seen by two cameras, and a board crossing a seam loses only the points in the slab.
// Frame: the middle camera's.
class Rig3Camera : public AnalyticCamera {
 public:
  Rig3Camera(int width, int height) : width_(width), height_(height), sub_width_(width / 3) {
    const double f = 500.0 * sub_width_ / 640.0;
    const PinholeCamera::Intrinsics k{f, f, (sub_width_ - 1) / 2.0, (height - 1) / 2.0};
    const double half_angle = std::atan(sub_width_ / (2.0 * f));  // of the image edge planes
    const double gap = 0.02;                                      // metres
    const std::array<double, 3> setback = {0.04, 0.0, 0.05};      // metres, along the seam
    const std::array<double, 3> drop = {0.01, 0.0, -0.015};       // metres, along y
    for (int i = 0; i < 3; ++i) {
      const double side = i - 1;  // -1 left, 0 middle, +1 right
      yaw_[i] = 2.0 * half_angle * side;
      // The seam with the middle camera is the plane at azimuth side * half_angle through the
      // middle camera's centre; move this camera off it by `gap` along its normal, back along it.
      const Eigen::Vector3d seam(side * std::sin(half_angle), 0.0, std::cos(half_angle));
      const Eigen::Vector3d seam_normal(-side * std::cos(half_angle), 0.0, std::sin(half_angle));
      centre_[i] = side == 0 ? Eigen::Vector3d::Zero()
                             : Eigen::Vector3d(-gap * seam_normal - setback[i] * seam +
                                               Eigen::Vector3d(0.0, drop[i], 0.0));
      cam_from_sub_[i] = Eigen::AngleAxisd(yaw_[i], Eigen::Vector3d::UnitY()).toRotationMatrix();
      sub_.emplace_back(sub_width_, height, k);
    }
  }

  std::string Name() const override { return "rig3"; }
  int Width() const override { return width_; }
  int Height() const override { return height_; }
  bool IsCentral() const override { return false; }

  bool Project(const Eigen::Vector3d& x_in_cam, Eigen::Vector2d* pixel) const override {
    for (int i = 0; i < 3; ++i) {
      Eigen::Vector2d sub_pixel;
      if (sub_[i].Project(cam_from_sub_[i].transpose() * (x_in_cam - centre_[i]), &sub_pixel)) {
        *pixel = sub_pixel + Eigen::Vector2d(i * sub_width_, 0.0);
        return true;
      }
    }
    return false;
  }

  bool Unproject(const Eigen::Vector2d& pixel, Ray* ray_in_cam) const override {
    if (!InImage(pixel, 3 * sub_width_, height_)) return false;
    const int i = std::clamp(static_cast<int>(std::floor((pixel.x() + 0.5) / sub_width_)), 0, 2);
    Ray ray_in_sub;
    if (!sub_[i].Unproject(pixel - Eigen::Vector2d(i * sub_width_, 0.0), &ray_in_sub)) return false;
    const Eigen::Vector3d d = cam_from_sub_[i] * ray_in_sub.direction;
    ray_in_cam->direction = d;
    ray_in_cam->origin = centre_[i] - centre_[i].dot(d) * d;
    return true;
  }

  std::vector<std::pair<std::string, double>> Parameters() const override {
    std::vector<std::pair<std::string, double>> params = sub_[0].Parameters();
    params.resize(4);  // fx fy cx cy of each (identical) camera; no distortion
    params.emplace_back("sub_width", sub_width_);
    for (int i = 0; i < 3; ++i) {
      const std::string prefix = "camera" + std::to_string(i) + "_";
      params.emplace_back(prefix + "yaw_deg", yaw_[i] / kDeg);
      params.emplace_back(prefix + "centre_x_m", centre_[i].x());
      params.emplace_back(prefix + "centre_y_m", centre_[i].y());
      params.emplace_back(prefix + "centre_z_m", centre_[i].z());
    }
    return params;
  }

 private:
  int width_, height_, sub_width_;
  std::vector<PinholeCamera> sub_;
  std::array<double, 3> yaw_;
  std::array<Eigen::Vector3d, 3> centre_;        // metres, in the rig frame
  std::array<Eigen::Matrix3d, 3> cam_from_sub_;  // rotations
};

}  // namespace

std::unique_ptr<AnalyticCamera> MakeAnalyticCamera(const std::string& name, int width, int height,
                                                   std::string* error) {
  if ((width == 0) != (height == 0) || width < 0 || height < 0 ||
      (width > 0 && (width < 16 || height < 16 || width > 20000 || height > 20000))) {
    *error = "image size " + std::to_string(width) + "x" + std::to_string(height) +
             " is not valid (both between 16 and 20000 pixels, or both 0 for the default)";
    return nullptr;
  }
  if (name == "rig3") {
    if (width == 0) width = 3 * 640, height = 480;
    if (width % 3 != 0) {
      *error = "rig3 needs an image width divisible by 3 (three cameras side by side), not " +
               std::to_string(width);
      return nullptr;
    }
    return std::make_unique<Rig3Camera>(width, height);
  }
  if (width == 0) width = 640, height = 480;
  if (name == "pinhole") {
    const double f = 500.0 * width / 640.0;
    return std::make_unique<PinholeCamera>(
        width, height,
        PinholeCamera::Intrinsics{f, f, (width - 1) / 2.0 + 3.2, (height - 1) / 2.0 - 2.1, -0.25,
                                  0.08, 0.001, -0.0005, -0.01});
  }
  if (name == "wavy") {
    const double f = 500.0 * width / 640.0;
    return std::make_unique<WavyCamera>(
        width, height,
        PinholeCamera::Intrinsics{f, f, (width - 1) / 2.0 - 1.7, (height - 1) / 2.0 + 2.4, -0.12,
                                  0.03, 0.0, 0.0, 0.0},
        WavyCamera::Wave{0.002, 0.7, 30.0 * kDeg, 110.0 * kDeg, 0.3, 1.1});
  }
  if (name == "window") {
    const double f = 500.0 * width / 640.0;
    return std::make_unique<WindowCamera>(
        width, height,
        PinholeCamera::Intrinsics{f, f, (width - 1) / 2.0 + 3.2, (height - 1) / 2.0 - 2.1, -0.25,
                                  0.08, 0.001, -0.0005, -0.01},
        WindowCamera::Window{0.01, 1.52, 0.015, 25.0 * kDeg, 8.0 * kDeg});
  }
  if (name == "fisheye") return std::make_unique<FisheyeCamera>(width, height, 195.0 * kDeg);
  if (name == "hypercata")
    return std::make_unique<HypercataCamera>(width, height, 0.8, 210.0 * kDeg);
  if (name == "spherecata") {
    return std::make_unique<SpherecataCamera>(width, height, 0.04, 0.2, 230.0 * kDeg);
  }
  *error = "unknown camera '" + name +
           "' (expected pinhole, wavy, window, fisheye, hypercata, spherecata or rig3)";
  return nullptr;
}

}  // namespace raycal
