// Linear initial calibration of a non-central camera from three grids seen by the same pixels
// (Ramalingam, Sturm, Lodha 2005, section 3.1), plus the line fits the non-central kind builds its
// rays with. The derivation is in docs/calibration.md ("Non-central initialisation").
//
// Frames and units: grid 0's board frame is the common frame `ref` (x along the board's columns,
// y along its rows, z = x cross y, metres); ref_from_board maps x_in_board (z = 0) to x_in_ref.
//
// The method: a pixel's three grid points, mapped into `ref`, lie on its ray, so every 3x3 minor of
// the 4x3 matrix of their homogeneous coordinates vanishes. The minors without row 1, 2 and 4 (the
// paper's T1, T2, T4; Table 2) are trilinear in the three board points, with 23 coefficients that
// are products of the two unknown motions (the coupled variables, CoupledMotionVariables). Stacked
// over all pixels they form one homogeneous linear system whose null vector gives the coupled
// variables of all three tensors in one scale. The collinearity constraints are unchanged by the
// maps of `ref` that fix grid 0's plane pointwise, x -> x + a z, y -> y + b z, z -> c z, and the
// coupled variables only see c (as their scale); from them the motions follow in that shear gauge
// by linear steps, and the orthonormality of the two rotations' first columns fixes (a, b, c) (six
// equations, linear in a/c, b/c and (a^2 + b^2 + 1) / c^2). c's sign is the mirror image of the
// whole configuration in grid 0's plane, which explains the matches equally well: the solution
// returned has the point closest to all rays (the camera) on the side z < 0 of grid 0, the side
// its points are seen from (a board is seen from its printed face; calib/central_init.h takes the
// same convention).
//
// A central camera makes the system degenerate (its null space has more than one dimension): the
// camera must be clearly non-central over the three grids' common region (a rig of cameras, a
// strongly non-central mirror). Slightly non-central cameras start centrally (paper 3.2).
#ifndef RAYCAL_CALIB_NONCENTRAL_INIT_H_
#define RAYCAL_CALIB_NONCENTRAL_INIT_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <string>
#include <vector>

#include "calib/ray.h"

namespace raycal {

// One pixel seen on the three grids: its board points on grids 0, 1 and 2 (board frames, metres,
// z = 0).
using PixelTriple = std::array<Eigen::Vector2d, 3>;

struct NonCentralInitOptions {
  // Fewer pixel triples than this fail (23 unknowns, two independent equations per pixel).
  int min_triples = 24;
  // The system is degenerate (too nearly central, too few distinct pixels) when the ratio of its
  // second smallest to its largest singular value is below this (normalised coordinates; the
  // smallest vanishes on exact data).
  double min_conditioning = 1e-7;
};

struct NonCentralInit {
  // ref_from_board of grids 0 (identity), 1 and 2.
  std::array<Eigen::Isometry3d, 3> ref_from_board;
  // Ratio of the linear system's second smallest to its largest singular value (normalised
  // coordinates); and of its smallest to its second smallest (near 0: the data fit one solution).
  double conditioning = 0.0;
  double null_ratio = 0.0;
  // RMS distance of the triples' points to the line fitted to each triple, metres.
  double rms_m = 0.0;
};

// The 23 coupled variables of Table 2 for the motions ref_from_board of grids 1 and 2 (grid 0 at
// the identity), in the table's order: R'31, R'32, R''31, R''32, t'3 - t''3, then
// R'1a R''3b - R'3a R''1b and R'2a R''3b - R'3a R''2b for (a, b) = (1,1), (1,2), (2,1), (2,2),
// R'1a t''3 - R'3a t''1 and R'2a t''3 - R'3a t''2 (a = 1, 2), R''1b t'3 - R''3b t'1 and
// R''2b t'3 - R''3b t'2 (b = 1, 2), t'1 t''3 - t'3 t''1, t'2 t''3 - t'3 t''2.
using CoupledMotion = Eigen::Matrix<double, 23, 1>;
CoupledMotion CoupledMotionVariables(const Eigen::Isometry3d& ref_from_board1,
                                     const Eigen::Isometry3d& ref_from_board2);

// The three rows (tensors T1, T2, T4) of one pixel's constraint: rows * coupled = 0 for the true
// motions.
Eigen::Matrix<double, 3, 23> TripleConstraintRows(const PixelTriple& triple);

// The motions from coupled variables known up to scale (any sign), in the gauge described above;
// the mirror sign is not chosen here (z_sign = +1 or -1 picks one of the two). False when the
// orthonormality system is degenerate or has no real solution.
[[nodiscard]] bool MotionsFromCoupled(const CoupledMotion& coupled, double z_sign,
                                      Eigen::Isometry3d* ref_from_board1,
                                      Eigen::Isometry3d* ref_from_board2, std::string* error);

// The initial calibration from the triples. False with a sentence in *error: too few triples,
// degenerate system (too nearly central, grids parallel), no real solution.
[[nodiscard]] bool InitializeNonCentral(const std::vector<PixelTriple>& triples,
                                        const NonCentralInitOptions& options, NonCentralInit* init,
                                        std::string* error);

// The least-squares line through `points` (at least two, not all equal): origin the centroid,
// direction the principal axis (unit, sign arbitrary). RMS distance of the points to it in *rms_m
// when not null.
Ray FitLine(const std::vector<Eigen::Vector3d>& points, double* rms_m = nullptr);

// The point with the least sum of squared distances to the lines (rays' supporting lines); the
// lines must not all be parallel (then the centroid of the origins is returned).
Eigen::Vector3d ClosestPointToLines(const std::vector<Ray>& lines);

}  // namespace raycal

#endif  // RAYCAL_CALIB_NONCENTRAL_INIT_H_
