// The generic camera model: one projection ray per pixel (Ramalingam, Sturm, Lodha 2005), stored
// as calibrated ray samples plus a smooth interpolant over the pixel plane.
//
// Frames and units: rays are in the camera frame, metres. For a central camera the optical centre
// is the origin, the z axis the ray of the image centre (the mean calibrated ray where no board
// covers the centre), the x axis the image's u direction at the centre and y = z x x
// (docs/calibration.md, "Camera frame"). Pixels (u, v) have integer values at pixel centres
// (OpenCV); the image covers [-0.5, W - 0.5] x [-0.5, H - 0.5].
//
// The interpolant (DirectionField) is a uniform bicubic B-spline over the pixel plane whose control
// points are 3-vectors; a pixel's ray direction is the normalised spline value. Its knot spacing
// (pixels between knots) and curvature penalty set its stiffness; both are chosen by held-out
// validation when calibrating (calib/calibrator.h, docs/calibration.md). A non-central camera has a
// second spline of the same layout for ray origins.
#ifndef RAYCAL_CALIB_GENERIC_CAMERA_H_
#define RAYCAL_CALIB_GENERIC_CAMERA_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "calib/parametric_camera.h"
#include "calib/ray.h"
#include "calib/uncertainty.h"

namespace raycal {

enum class CameraKind { kCentral, kAxial, kNonCentral };

// "central", "axial", "noncentral"; ParseCameraKind returns false for anything else.
std::string CameraKindName(CameraKind kind);
bool ParseCameraKind(const std::string& name, CameraKind* kind);

// The parametric base of a direction interpolant: b(pixel) = spline_from_camera * d / (d_z + xi),
// d = camera.Unproject(pixel), the base camera's direction lifted as the spline's scale is
// (LiftingAdmissible below, lifting_xi) in the base camera's frame, turned into the spline's
// frame. Zero where the camera has no ray. The spline's control points are then a correction to
// it, so its curvature penalty pulls the field towards the parametric camera, not towards a
// pinhole, and far from the data the field is the parametric camera's.
struct DirectionBase {
  AnchorCamera camera;
  Eigen::Matrix3d spline_from_camera = Eigen::Matrix3d::Identity();
  double lifting_xi = 0.0;

  Eigen::Vector3d Value(const Eigen::Vector2d& pixel) const;
  // The value and its derivatives along u and v (per pixel; central differences).
  Eigen::Vector3d Value(const Eigen::Vector2d& pixel, Eigen::Vector3d* d_b_d_u,
                        Eigen::Vector3d* d_b_d_v) const;
};

// A uniform bicubic B-spline s(u, v) in R^3 over the pixel plane, plus an optional parametric
// base (DirectionBase) added to it. Span i along u covers
// u in [-0.5 + i * knot_spacing_px, -0.5 + (i + 1) * knot_spacing_px) and is weighted by control
// columns i .. i + 3 (likewise rows along v). The spans cover the image: cols = ceil(W / spacing)
// + 3, rows = ceil(H / spacing) + 3. Outside the image the boundary spans' polynomials are
// extended.
struct PixelSpline {
  double knot_spacing_px = 0.0;
  int cols = 0;
  int rows = 0;
  std::vector<Eigen::Vector3d> control;       // row-major, rows * cols
  std::shared_ptr<const DirectionBase> base;  // null: none

  // A spline laid out over a width x height image, control points zero.
  static PixelSpline Layout(int width, int height, double knot_spacing_px);
  bool empty() const { return control.empty(); }

  // The 4x4 control points that influence `pixel` and their weights (sum 1): control index of the
  // first one and the tensor-product weights w[j * 4 + i] for control (col0 + i, row0 + j).
  struct Support {
    int col0 = 0;
    int row0 = 0;
    std::array<double, 16> weight{};
    std::array<double, 16> d_weight_d_u{};
    std::array<double, 16> d_weight_d_v{};
  };
  Support SupportAt(const Eigen::Vector2d& pixel) const;
  int Index(int col, int row) const { return row * cols + col; }

  // The base (if any) plus the control points' part.
  Eigen::Vector3d Evaluate(const Eigen::Vector2d& pixel) const;
  // The value and its derivatives along u and v (per pixel).
  Eigen::Vector3d Evaluate(const Eigen::Vector2d& pixel, Eigen::Vector3d* d_s_d_u,
                           Eigen::Vector3d* d_s_d_v) const;
  // The control points' part alone.
  Eigen::Vector3d EvaluateControls(const Eigen::Vector2d& pixel) const;
  // The base's value at `pixel`, zero without a base.
  Eigen::Vector3d BaseAt(const Eigen::Vector2d& pixel) const {
    return base ? base->Value(pixel) : Eigen::Vector3d::Zero();
  }
  // Turns the whole field by `rotation` (control points and base).
  void Rotate(const Eigen::Matrix3d& rotation);
};

// One calibrated ray: the ray computed from the grid points seen at `pixel` (the paper's rays),
// camera frame.
struct RaySample {
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
  Ray ray;
  int num_points = 0;  // grid points that defined it (one per grid seeing the pixel)
};

// Which pixels are calibrated: cells of cell_px x cell_px pixels, row-major, 1 = calibrated. Cell
// (cx, cy) covers pixels u in [cx * cell_px - 0.5, (cx + 1) * cell_px - 0.5), likewise v.
struct ValidityMask {
  int cell_px = 8;
  int cols = 0;
  int rows = 0;
  std::vector<uint8_t> cells;

  bool Contains(const Eigen::Vector2d& pixel) const;
  double CalibratedFraction() const;
};

// How far a model answers: only inside its validity mask (the calibrated region), or on the whole
// image where the model has a parametric base (DirectionBase): there the field is the same
// function as inside, the base plus the interpolant's correction, whose curvature penalty carries
// it on smoothly (and nearly linearly) beyond the boards, so the base gives the shape. A model
// without a base is not extended (a spline alone extrapolates its boundary polynomials). On
// ocam_vmrimage (4 folds) the extension answers every held-out point, at 0.354 px where OpenCV's
// omnidir gives 0.347; the correction faded out over one knot spacing gave 0.353 px.
enum class Reach { kCalibrated, kExtended };

struct GenericCamera {
  int width = 0;   // pixels
  int height = 0;  // pixels
  CameraKind kind = CameraKind::kCentral;
  std::vector<RaySample> samples;
  ValidityMask mask;
  // Interpolant: directions (normalised on evaluation) and, for non-central kinds, origins in
  // metres. Empty origins = every ray through the camera origin.
  PixelSpline directions;
  PixelSpline origins;
  // The curvature penalty the interpolant was fitted with (docs/calibration.md); kept for reports.
  double curvature_penalty = 0.0;
  // The rays' uncertainty (calib/uncertainty.h); empty when not computed.
  RayUncertainty uncertainty;

  // The ray of `pixel` from the interpolant. False where the pixel is outside the image or outside
  // what `reach` allows (Reach) or the spline value vanishes.
  bool Unproject(const Eigen::Vector2d& pixel, Ray* ray_in_cam,
                 Reach reach = Reach::kCalibrated) const;
  // Whether the model extends beyond its calibrated region (it has a parametric base).
  bool Extends() const { return directions.base != nullptr; }

  // The pixel whose ray passes through x_in_cam (metres): Gauss-Newton on the interpolant from the
  // sample whose ray is closest in angle. For a central camera only the direction of x_in_cam
  // matters (any finite non-zero scale, 1e-160 to 1e160 alike). False when no pixel inside the
  // validity mask sees the point (outside the calibrated field of view, behind the rays, or the
  // search fails to converge).
  struct ProjectOptions {
    int max_iterations = 30;
    // Converged when the angle between the pixel's ray and the point is below this, radians.
    double tolerance_rad = 1e-9;
    Reach reach = Reach::kCalibrated;
    // Where the search starts, e.g. the answer for a neighbouring point (undistortion maps); NaN:
    // at the calibrated ray closest in angle. A search from it that fails starts again there.
    Eigen::Vector2d start_pixel =
        Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN());
  };
  bool Project(const Eigen::Vector3d& x_in_cam, Eigen::Vector2d* pixel) const {
    return Project(x_in_cam, ProjectOptions{}, pixel);
  }
  bool Project(const Eigen::Vector3d& x_in_cam, const ProjectOptions& options,
               Eigen::Vector2d* pixel) const;

  // Checks the sizes of every part against each other. False with a sentence in *error.
  [[nodiscard]] bool IsValid(std::string* error) const;

 private:
  // Project for a point whose norm can be taken without overflow or underflow.
  bool ProjectPoint(const Eigen::Vector3d& x_in_cam, const ProjectOptions& options,
                    Eigen::Vector2d* pixel) const;
  // Whether the pixel is answered for `reach`: inside the image and the mask, or (extended, with a
  // base) inside the image.
  bool Answers(const Eigen::Vector2d& pixel, Reach reach) const;
};

// ---- Fitting the interpolant ------------------------------------------------------------------

// A direction observation: the unit direction (camera frame) towards a point seen at `pixel`.
struct DirectionObservation {
  Eigen::Vector2d pixel;
  Eigen::Vector3d direction;
  // The spline's base at `pixel` (PixelSpline::BaseAt), which the fit's control points correct;
  // zero without a base.
  Eigen::Vector3d base = Eigen::Vector3d::Zero();
};

// The curvature penalty of a spline laid out with `knot_spacing_px`: for every control point, its
// second differences along u and v and its mixed difference (times sqrt 2), each divided by
// knot_spacing_px, are penalty residuals (weight sqrt(curvature_penalty) in least squares). That
// is a discrete approximation of curvature_penalty * integral of |s_uu|^2 + 2|s_uv|^2 + |s_vv|^2
// over the pixel plane (s in radians per pixel squared), so one value means the same stiffness for
// every knot spacing. Calls visit(indices, coefficients) per residual (same residual in x, y, z).
template <typename Visit>
void ForEachCurvatureTerm(const PixelSpline& spline, Visit&& visit);

// The spline value s is a direction up to scale. Its scale is not unit length but that of the
// unified (Geyer-Daniilidis, Mei) model's lifting of the sphere: s_z + xi |s| = 1, in the frame
// of the fit (the calibrator's: z along the mean calibrated ray). For xi = 0 that is the plane z =
// 1, on which an undistorted pinhole's s is affine in the pixel (K^-1 (u, v, 1), zero curvature);
// xi = 1 is the paraboloid of a para-catadioptric camera; larger xi straighten a fisheye's field.
// With a lifting that makes the true field nearly affine, a stiff curvature penalty pulls towards
// the true camera family rather than bending the field. The angle data term is independent of the
// scale.
//
// A lifting xi is admissible for observations whose directions all have d_z + xi >= 0.5 (the
// lifting's scale 1 / (d_z + xi) stays at most 2): xi = 0 for fields of view up to 120 degrees,
// xi = 2 for any.
bool LiftingAdmissible(const std::vector<DirectionObservation>& observations, double xi);

// The weight of the lifting residual s_z + xi |s| - 1 (FitDirectionSpline and the refinement)
// relative to the angle residuals.
inline constexpr double kLiftingWeight = 1.0;

// Linear least-squares fit of the control points to `observations` (s = the observation's base +
// the control points' part): minimises sum |(I - d d^T) s(pixel)|^2 (the sine of the angle between
// s and d, times |s|) + kLiftingWeight^2 ((e_z + xi d) . s - 1)^2 (the lifting residual, |s|
// replaced by d . s) + curvature_penalty * curvature (above), one sparse solve. A tiny ridge keeps
// control points far from the data defined. Returns false if the system is singular.
[[nodiscard]] bool FitDirectionSpline(const std::vector<DirectionObservation>& observations,
                                      double curvature_penalty, double lifting_xi,
                                      PixelSpline* spline, std::string* error);

// FitDirectionSpline's system for one set of observations, lifting and spline layout, built once
// and solved for any number of curvature penalties: the data and curvature parts are kept apart,
// and the sparsity pattern, the same for every penalty, is analysed once. For the stiffness
// validation, which tries every penalty on every fold.
class DirectionSplineSystem {
 public:
  DirectionSplineSystem(const std::vector<DirectionObservation>& observations, double lifting_xi,
                        const PixelSpline& layout);
  ~DirectionSplineSystem();
  DirectionSplineSystem(const DirectionSplineSystem& other);
  // Adds other's observations (same lifting and layout) to this system: the system of a union of
  // observation sets, for validation folds, without building any observation's part twice.
  DirectionSplineSystem& operator+=(const DirectionSplineSystem& other);
  // Sets *spline (laid out as `layout`) to the fit with curvature_penalty. False with a sentence
  // when there are no observations or the system is singular.
  [[nodiscard]] bool Solve(double curvature_penalty, PixelSpline* spline, std::string* error);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// A point observation for the origin interpolant of a non-central camera: the ray origin
// (camera frame, metres; the ray's point closest to the frame's origin) calibrated at `pixel`.
struct OriginObservation {
  Eigen::Vector2d pixel;
  Eigen::Vector3d origin;
};

// Linear least-squares fit of the origin interpolant's control points (no base): minimises
// sum |s(pixel) - origin|^2 + curvature_penalty * curvature (ForEachCurvatureTerm, the same
// stiffness measure as for directions) plus a tiny ridge. False with a sentence when there are no
// observations or the system is singular.
[[nodiscard]] bool FitOriginSpline(const std::vector<OriginObservation>& observations,
                                   double curvature_penalty, PixelSpline* spline,
                                   std::string* error);

template <typename Visit>
void ForEachCurvatureTerm(const PixelSpline& spline, Visit&& visit) {
  const double inv_h = 1.0 / spline.knot_spacing_px;
  const double mixed = std::sqrt(2.0) * inv_h;
  for (int r = 0; r < spline.rows; ++r) {
    for (int c = 0; c < spline.cols; ++c) {
      if (c + 2 < spline.cols) {
        visit(
            std::array<int, 3>{spline.Index(c, r), spline.Index(c + 1, r), spline.Index(c + 2, r)},
            std::array<double, 3>{inv_h, -2.0 * inv_h, inv_h});
      }
      if (r + 2 < spline.rows) {
        visit(
            std::array<int, 3>{spline.Index(c, r), spline.Index(c, r + 1), spline.Index(c, r + 2)},
            std::array<double, 3>{inv_h, -2.0 * inv_h, inv_h});
      }
      if (c + 1 < spline.cols && r + 1 < spline.rows) {
        visit(std::array<int, 4>{spline.Index(c, r), spline.Index(c + 1, r), spline.Index(c, r + 1),
                                 spline.Index(c + 1, r + 1)},
              std::array<double, 4>{mixed, -mixed, -mixed, mixed});
      }
    }
  }
}

}  // namespace raycal

#endif  // RAYCAL_CALIB_GENERIC_CAMERA_H_
