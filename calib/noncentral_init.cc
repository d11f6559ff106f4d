#include "calib/noncentral_init.h"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>

namespace raycal {
namespace {

// The solution of a x = b with the smallest singular direction of `a` removed (a has a known
// one-dimensional null space: the shear gauge).
template <int Rows, int Cols>
Eigen::Matrix<double, Cols, 1> SolveDropNull(const Eigen::Matrix<double, Rows, Cols>& a,
                                             const Eigen::Matrix<double, Rows, 1>& b) {
  Eigen::JacobiSVD<Eigen::Matrix<double, Rows, Cols>> svd(
      a, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix<double, Cols, 1> x = Eigen::Matrix<double, Cols, 1>::Zero();
  const auto& s = svd.singularValues();
  for (int k = 0; k + 1 < s.size(); ++k) {
    x += svd.matrixV().col(k) * (svd.matrixU().col(k).dot(b) / s(k));
  }
  return x;
}

Eigen::Matrix3d NearestRotation(const Eigen::Vector3d& c1, const Eigen::Vector3d& c2) {
  Eigen::Matrix3d m;
  m << c1, c2, c1.cross(c2);
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d r = svd.matrixU() * svd.matrixV().transpose();
  if (r.determinant() < 0.0) {
    Eigen::Matrix3d u = svd.matrixU();
    u.col(2) *= -1.0;
    r = u * svd.matrixV().transpose();
  }
  return r;
}

// The triples' lines in `ref` for the poses.
std::vector<Ray> TripleLines(const std::vector<PixelTriple>& triples,
                             const std::array<Eigen::Isometry3d, 3>& ref_from_board,
                             double* rms_m) {
  std::vector<Ray> lines;
  double sum = 0.0;
  for (const PixelTriple& t : triples) {
    std::vector<Eigen::Vector3d> points;
    for (int k = 0; k < 3; ++k) {
      points.push_back(ref_from_board[k] * Eigen::Vector3d(t[k].x(), t[k].y(), 0.0));
    }
    double rms = 0.0;
    lines.push_back(FitLine(points, &rms));
    sum += rms * rms;
  }
  if (rms_m != nullptr) *rms_m = triples.empty() ? 0.0 : std::sqrt(sum / triples.size());
  return lines;
}

}  // namespace

CoupledMotion CoupledMotionVariables(const Eigen::Isometry3d& ref_from_board1,
                                     const Eigen::Isometry3d& ref_from_board2) {
  const Eigen::Matrix3d& r1 = ref_from_board1.linear();
  const Eigen::Matrix3d& r2 = ref_from_board2.linear();
  const Eigen::Vector3d& t1 = ref_from_board1.translation();
  const Eigen::Vector3d& t2 = ref_from_board2.translation();
  CoupledMotion v;
  v << r1(2, 0), r1(2, 1), r2(2, 0), r2(2, 1), t1(2) - t2(2),
      // x rows
      r1(0, 0) * r2(2, 0) - r1(2, 0) * r2(0, 0), r1(0, 0) * r2(2, 1) - r1(2, 0) * r2(0, 1),
      r1(0, 1) * r2(2, 0) - r1(2, 1) * r2(0, 0), r1(0, 1) * r2(2, 1) - r1(2, 1) * r2(0, 1),
      // y rows
      r1(1, 0) * r2(2, 0) - r1(2, 0) * r2(1, 0), r1(1, 0) * r2(2, 1) - r1(2, 0) * r2(1, 1),
      r1(1, 1) * r2(2, 0) - r1(2, 1) * r2(1, 0), r1(1, 1) * r2(2, 1) - r1(2, 1) * r2(1, 1),
      // grid 1's columns with t''
      r1(0, 0) * t2(2) - r1(2, 0) * t2(0), r1(0, 1) * t2(2) - r1(2, 1) * t2(0),
      r1(1, 0) * t2(2) - r1(2, 0) * t2(1), r1(1, 1) * t2(2) - r1(2, 1) * t2(1),
      // grid 2's columns with t'
      r2(0, 0) * t1(2) - r2(2, 0) * t1(0), r2(0, 1) * t1(2) - r2(2, 1) * t1(0),
      r2(1, 0) * t1(2) - r2(2, 0) * t1(1), r2(1, 1) * t1(2) - r2(2, 1) * t1(1),
      t1(0) * t2(2) - t1(2) * t2(0), t1(1) * t2(2) - t1(2) * t2(1);
  return v;
}

Eigen::Matrix<double, 3, 23> TripleConstraintRows(const PixelTriple& triple) {
  // Homogeneous board points (x, y, 1) of grids 0, 1 and 2: q, q', q''.
  const Eigen::Vector3d q(triple[0].x(), triple[0].y(), 1.0);
  const Eigen::Vector3d q1(triple[1].x(), triple[1].y(), 1.0);
  const Eigen::Vector3d q2(triple[2].x(), triple[2].y(), 1.0);
  Eigen::Matrix<double, 3, 23> rows = Eigen::Matrix<double, 3, 23>::Zero();
  // T1 (rows 2, 3, 4 of the point matrix): Q2 (P'3 Q''4 - Q'4 P''3) + Q4 (P'2 P''3 - P'3 P''2);
  // T2 the same with row 1 for row 2; T4 (rows 1, 2, 3): Q1 (P'2 P''3 - P'3 P''2)
  // - Q2 (P'1 P''3 - P'3 P''1).
  for (int r = 0; r < 2; ++r) {
    const double first = r == 0 ? q(1) : q(0);  // T1: Q2, T2: Q1
    rows(r, 0) = first * q1(0) * q2(2);
    rows(r, 1) = first * q1(1) * q2(2);
    rows(r, 2) = -first * q1(2) * q2(0);
    rows(r, 3) = -first * q1(2) * q2(1);
    rows(r, 4) = first * q1(2) * q2(2);
    // T1's bracket has the y rows (coupled 9..12, 15, 16, 19, 20, 22), T2's the x rows.
    const int cross = r == 0 ? 9 : 5;
    const int with_t2 = r == 0 ? 15 : 13;
    const int with_t1 = r == 0 ? 19 : 17;
    const int tt = r == 0 ? 22 : 21;
    for (int a = 0; a < 2; ++a) {
      for (int b = 0; b < 2; ++b) rows(r, cross + 2 * a + b) = q(2) * q1(a) * q2(b);
      rows(r, with_t2 + a) = q(2) * q1(a) * q2(2);
      rows(r, with_t1 + a) = -q(2) * q1(2) * q2(a);
    }
    rows(r, tt) = q(2) * q1(2) * q2(2);
  }
  for (int a = 0; a < 2; ++a) {
    for (int b = 0; b < 2; ++b) {
      rows(2, 9 + 2 * a + b) = q(0) * q1(a) * q2(b);
      rows(2, 5 + 2 * a + b) = -q(1) * q1(a) * q2(b);
    }
    rows(2, 15 + a) = q(0) * q1(a) * q2(2);
    rows(2, 13 + a) = -q(1) * q1(a) * q2(2);
    rows(2, 19 + a) = -q(0) * q1(2) * q2(a);
    rows(2, 17 + a) = q(1) * q1(2) * q2(a);
  }
  rows(2, 22) = q(0) * q1(2) * q2(2);
  rows(2, 21) = -q(1) * q1(2) * q2(2);
  return rows;
}

bool MotionsFromCoupled(const CoupledMotion& w, double z_sign, Eigen::Isometry3d* ref_from_board1,
                        Eigen::Isometry3d* ref_from_board2, std::string* error) {
  // In the shear gauge: the x and y entries of grid 1's columns (p, q) and grid 2's (P, Q) are
  // unscaled, the z entries known times the scale: rho = lambda R'3a, sigma = lambda R''3b,
  // delta = lambda (t'3 - t''3).
  const Eigen::Vector2d rho(w(0), w(1)), sigma(w(2), w(3));
  const double delta = w(4);
  // (p1, p2, P1, P2) from p_a sigma_b - rho_a P_b = w, likewise (q, Q); rank 3 (the shear).
  Eigen::Matrix4d a = Eigen::Matrix4d::Zero();
  for (int i = 0; i < 2; ++i) {
    for (int j = 0; j < 2; ++j) {
      a(2 * i + j, i) = sigma(j);
      a(2 * i + j, 2 + j) = -rho(i);
    }
  }
  const Eigen::Vector4d x_cols = SolveDropNull<4, 4>(a, w.segment<4>(5));
  const Eigen::Vector4d y_cols = SolveDropNull<4, 4>(a, w.segment<4>(9));
  const Eigen::Vector2d p = x_cols.head<2>(), big_p = x_cols.tail<2>();
  const Eigen::Vector2d q = y_cols.head<2>(), big_q = y_cols.tail<2>();
  // Translations: unknowns (tau'' = lambda t''3, t''1, t'1, t''2, t'2); tau' = tau'' + delta.
  Eigen::Matrix<double, 8, 5> m = Eigen::Matrix<double, 8, 5>::Zero();
  Eigen::Matrix<double, 8, 1> rhs;
  for (int i = 0; i < 2; ++i) {
    m(i, 0) = p(i);  // p_a tau'' - rho_a t''1 = w13+a
    m(i, 1) = -rho(i);
    rhs(i) = w(13 + i);
    m(2 + i, 0) = q(i);  // q_a tau'' - rho_a t''2 = w15+a
    m(2 + i, 3) = -rho(i);
    rhs(2 + i) = w(15 + i);
    m(4 + i, 0) = big_p(i);  // P_b tau' - sigma_b t'1 = w17+b
    m(4 + i, 2) = -sigma(i);
    rhs(4 + i) = w(17 + i) - big_p(i) * delta;
    m(6 + i, 0) = big_q(i);  // Q_b tau' - sigma_b t'2 = w19+b
    m(6 + i, 4) = -sigma(i);
    rhs(6 + i) = w(19 + i) - big_q(i) * delta;
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> msvd(Eigen::MatrixXd(m),
                                               Eigen::ComputeThinU | Eigen::ComputeThinV);
  if (!(msvd.singularValues()(4) > 1e-9 * msvd.singularValues()(0))) {
    *error = "the translations are not determined by the coupled variables (degenerate motion)";
    return false;
  }
  const Eigen::VectorXd tr = msvd.solve(Eigen::VectorXd(rhs));
  const double tau2 = tr(0), tau1 = tr(0) + delta;
  // Orthonormality of R'_a = (p_a - A rho_a, q_a - B rho_a, mu rho_a) and of R''_b, linear in
  // (A, B, K = A^2 + B^2 + mu^2).
  Eigen::Matrix<double, 6, 3> o;
  Eigen::Matrix<double, 6, 1> orhs;
  const std::array<Eigen::Vector2d, 2> xs = {p, big_p}, ys = {q, big_q}, zs = {rho, sigma};
  for (int g = 0; g < 2; ++g) {
    const Eigen::Vector2d &x = xs[g], &y = ys[g], &z = zs[g];
    for (int c = 0; c < 2; ++c) {
      o.row(3 * g + c) << -2.0 * z(c) * x(c), -2.0 * z(c) * y(c), z(c) * z(c);
      orhs(3 * g + c) = 1.0 - x(c) * x(c) - y(c) * y(c);
    }
    o.row(3 * g + 2) << -(z(1) * x(0) + z(0) * x(1)), -(z(1) * y(0) + z(0) * y(1)), z(0) * z(1);
    orhs(3 * g + 2) = -(x(0) * x(1) + y(0) * y(1));
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> osvd(Eigen::MatrixXd(o),
                                               Eigen::ComputeThinU | Eigen::ComputeThinV);
  if (!(osvd.singularValues()(2) > 1e-9 * osvd.singularValues()(0))) {
    *error = "the orthonormality constraints are degenerate (grids parallel to the first)";
    return false;
  }
  const Eigen::Vector3d abk = osvd.solve(Eigen::VectorXd(orhs));
  const double mu2 = abk(2) - abk(0) * abk(0) - abk(1) * abk(1);
  if (!(mu2 > 0.0)) {
    *error = "the orthonormality constraints have no real solution (noise too large)";
    return false;
  }
  const double mu = z_sign * std::sqrt(mu2), big_a = abk(0), big_b = abk(1);
  auto column = [&](double x, double y, double z) {
    return Eigen::Vector3d(x - big_a * z, y - big_b * z, mu * z);
  };
  ref_from_board1->setIdentity();
  ref_from_board1->linear() =
      NearestRotation(column(p(0), q(0), rho(0)), column(p(1), q(1), rho(1)));
  ref_from_board1->translation() = column(tr(2), tr(4), tau1);
  ref_from_board2->setIdentity();
  ref_from_board2->linear() =
      NearestRotation(column(big_p(0), big_q(0), sigma(0)), column(big_p(1), big_q(1), sigma(1)));
  ref_from_board2->translation() = column(tr(1), tr(3), tau2);
  return true;
}

bool InitializeNonCentral(const std::vector<PixelTriple>& triples,
                          const NonCentralInitOptions& options, NonCentralInit* init,
                          std::string* error) {
  if (static_cast<int>(triples.size()) < std::max(options.min_triples, 12)) {
    *error = "too few pixels seen on all three grids (" + std::to_string(triples.size()) +
             ", need " + std::to_string(std::max(options.min_triples, 12)) + ")";
    return false;
  }
  // Normalised board coordinates: each grid centred on its triples' mean, all scaled by one
  // factor (the RMS distance to the means), so that the system is well conditioned.
  std::array<Eigen::Vector2d, 3> mean;
  mean.fill(Eigen::Vector2d::Zero());
  for (const PixelTriple& t : triples) {
    for (int k = 0; k < 3; ++k) mean[k] += t[k] / static_cast<double>(triples.size());
  }
  double sum = 0.0;
  for (const PixelTriple& t : triples) {
    for (int k = 0; k < 3; ++k) sum += (t[k] - mean[k]).squaredNorm();
  }
  const double scale = std::sqrt(sum / (3.0 * triples.size()));
  if (!(scale > 0.0)) {
    *error = "the pixels seen on all three grids see one point of each";
    return false;
  }
  Eigen::MatrixXd system(3 * triples.size(), 23);
  for (size_t i = 0; i < triples.size(); ++i) {
    PixelTriple n;
    for (int k = 0; k < 3; ++k) n[k] = (triples[i][k] - mean[k]) / scale;
    system.middleRows<3>(3 * i) = TripleConstraintRows(n);
  }
  const Eigen::BDCSVD<Eigen::MatrixXd> svd(system, Eigen::ComputeThinV);
  const Eigen::VectorXd& s = svd.singularValues();  // descending
  init->conditioning = s(21) / s(0);
  init->null_ratio = s(22) / std::max(s(21), 1e-300);
  if (!(init->conditioning >= options.min_conditioning)) {
    *error =
        "the three grids do not determine a non-central camera (the rays of their common pixels "
        "are too nearly central, or the grids too nearly parallel); calibrate it as central";
    return false;
  }
  const CoupledMotion coupled = svd.matrixV().col(22);
  // Both mirror signs; the one with the camera (the point closest to all rays) at z < 0.
  for (double z_sign : {1.0, -1.0}) {
    std::array<Eigen::Isometry3d, 3> normalised;
    normalised[0].setIdentity();
    if (!MotionsFromCoupled(coupled, z_sign, &normalised[1], &normalised[2], error)) return false;
    // Back to metres and the boards' own origins: x_ref = scale * x_ref_n + mean0,
    // x_board_n = (x_board - mean_k) / scale.
    for (int k = 0; k < 3; ++k) {
      Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
      pose.linear() = normalised[k].linear();
      pose.translation() = scale * normalised[k].translation() +
                           Eigen::Vector3d(mean[0].x(), mean[0].y(), 0.0) -
                           pose.linear() * Eigen::Vector3d(mean[k].x(), mean[k].y(), 0.0);
      init->ref_from_board[k] = pose;
    }
    const std::vector<Ray> lines = TripleLines(triples, init->ref_from_board, &init->rms_m);
    if (ClosestPointToLines(lines).z() < 0.0) return true;
  }
  *error = "the rays of the three grids meet no region in front of the first grid";
  return false;
}

Ray FitLine(const std::vector<Eigen::Vector3d>& points, double* rms_m) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& x : points) mean += x;
  mean /= static_cast<double>(points.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& x : points) scatter += (x - mean) * (x - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
  Ray line;
  line.origin = mean;
  line.direction = eig.eigenvectors().col(2);
  if (rms_m != nullptr) {
    *rms_m = std::sqrt(std::max(0.0, eig.eigenvalues()(0) + eig.eigenvalues()(1)) /
                       static_cast<double>(points.size()));
  }
  return line;
}

Eigen::Vector3d ClosestPointToLines(const std::vector<Ray>& lines) {
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero(), mean = Eigen::Vector3d::Zero();
  for (const Ray& line : lines) {
    const Eigen::Matrix3d perp =
        Eigen::Matrix3d::Identity() - line.direction * line.direction.transpose();
    a += perp;
    b += perp * line.origin;
    mean += line.origin;
  }
  if (lines.empty()) return mean;
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(a, Eigen::ComputeFullU | Eigen::ComputeFullV);
  if (!(svd.singularValues()(2) > 1e-9 * svd.singularValues()(0))) {
    return mean / static_cast<double>(lines.size());
  }
  return svd.solve(b);
}

}  // namespace raycal
