#include "calib/ray_pose.h"

#include <ceres/ceres.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>

namespace raycal {
namespace {

// Polynomials in the first ray's depth, coefficients in ascending order.
using Poly = std::vector<double>;

Poly Add(const Poly& a, const Poly& b) {
  Poly c(std::max(a.size(), b.size()), 0.0);
  for (size_t i = 0; i < a.size(); ++i) c[i] += a[i];
  for (size_t i = 0; i < b.size(); ++i) c[i] += b[i];
  return c;
}

Poly Scale(const Poly& a, double k) {
  Poly c = a;
  for (double& x : c) x *= k;
  return c;
}

Poly Mul(const Poly& a, const Poly& b) {
  Poly c(a.size() + b.size() - 1, 0.0);
  for (size_t i = 0; i < a.size(); ++i)
    for (size_t j = 0; j < b.size(); ++j) c[i + j] += a[i] * b[j];
  return c;
}

double Eval(const Poly& a, double x) {
  double y = 0.0;
  for (size_t i = a.size(); i-- > 0;) y = y * x + a[i];
  return y;
}

// Real parts of the roots whose imaginary part is small; Newton's method on the original equations
// decides later which of them are solutions.
std::vector<double> NearlyRealRoots(Poly p) {
  double largest = 0.0;
  for (double c : p) largest = std::max(largest, std::abs(c));
  if (largest == 0.0) return {};
  while (p.size() > 1 && std::abs(p.back()) <= 1e-12 * largest) p.pop_back();
  const int degree = static_cast<int>(p.size()) - 1;
  if (degree < 1) return {};
  Eigen::MatrixXd companion = Eigen::MatrixXd::Zero(degree, degree);
  for (int i = 0; i < degree; ++i) companion(0, i) = -p[degree - 1 - i] / p[degree];
  for (int i = 1; i < degree; ++i) companion(i, i - 1) = 1.0;
  Eigen::EigenSolver<Eigen::MatrixXd> solver(companion, false);
  std::vector<double> roots;
  for (int i = 0; i < degree; ++i) {
    const std::complex<double> r = solver.eigenvalues()[i];
    if (std::abs(r.imag()) <= 1e-3 * (1.0 + std::abs(r.real()))) roots.push_back(r.real());
  }
  return roots;
}

// The three distance equations F_ij(l) = |A_i + l_i B_i - A_j - l_j B_j|^2 - d_ij^2.
struct DistanceEquations {
  std::array<Eigen::Vector3d, 3> a;  // origins, normalised frame
  std::array<Eigen::Vector3d, 3> b;  // unit directions
  std::array<double, 3> d2;          // squared distances of pairs (0,1), (0,2), (1,2)
  static constexpr int kI[3] = {0, 0, 1};
  static constexpr int kJ[3] = {1, 2, 2};

  Eigen::Vector3d Residuals(const Eigen::Vector3d& l, Eigen::Matrix3d* jacobian) const {
    Eigen::Vector3d f;
    if (jacobian) jacobian->setZero();
    for (int e = 0; e < 3; ++e) {
      const int i = kI[e], j = kJ[e];
      const Eigen::Vector3d v = a[i] + l[i] * b[i] - a[j] - l[j] * b[j];
      f[e] = v.squaredNorm() - d2[e];
      if (jacobian) {
        (*jacobian)(e, i) = 2.0 * b[i].dot(v);
        (*jacobian)(e, j) = -2.0 * b[j].dot(v);
      }
    }
    return f;
  }
};

bool RefineDepths(const DistanceEquations& eq, Eigen::Vector3d* l) {
  for (int it = 0; it < 20; ++it) {
    Eigen::Matrix3d jacobian;
    const Eigen::Vector3d f = eq.Residuals(*l, &jacobian);
    if (f.cwiseAbs().maxCoeff() < 1e-15) break;
    const Eigen::Vector3d step = jacobian.fullPivLu().solve(-f);
    if (!step.allFinite()) break;
    *l += step;
    if (step.norm() < 1e-15 * (1.0 + l->norm())) break;
  }
  // Residuals are in the normalised frame, where the largest distance is 1.
  return l->allFinite() && eq.Residuals(*l, nullptr).cwiseAbs().maxCoeff() < 1e-8;
}

double RayPointAngle(const Ray& ray, const Eigen::Vector3d& x_in_ref) {
  const Eigen::Vector3d v = x_in_ref - ray.origin;
  return std::atan2(ray.direction.cross(v).norm(), ray.direction.dot(v));
}

// Sine of the angle between a ray and the direction from its origin to its point.
struct RayPointAngleResidual {
  RayPointAngleResidual(const Ray& ray, const Eigen::Vector3d& x_in_board)
      : ray_(ray), x_in_board_(x_in_board) {}

  template <typename T>
  bool operator()(const T* rotation, const T* translation, T* residual) const {
    const Eigen::Map<const Eigen::Quaternion<T>> ref_from_board_q(rotation);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> ref_from_board_t(translation);
    const Eigen::Matrix<T, 3, 1> x_in_ref =
        ref_from_board_q * x_in_board_.cast<T>() + ref_from_board_t;
    const Eigen::Matrix<T, 3, 1> v = x_in_ref - ray_.origin.cast<T>();
    Eigen::Map<Eigen::Matrix<T, 3, 1>> angle_sine(residual);
    angle_sine = ray_.direction.cast<T>().cross(v) / v.norm();
    return true;
  }

  static ceres::CostFunction* Create(const Ray& ray, const Eigen::Vector3d& x_in_board) {
    return new ceres::AutoDiffCostFunction<RayPointAngleResidual, 3, 4, 3>(
        new RayPointAngleResidual(ray, x_in_board));
  }

  Ray ray_;
  Eigen::Vector3d x_in_board_;
};

void RefinePose(const std::vector<Ray>& rays, const std::vector<Eigen::Vector3d>& x_in_board,
                const std::vector<int>& inliers, int max_iterations, Eigen::Isometry3d* pose) {
  Eigen::Quaterniond q(pose->linear());
  Eigen::Vector3d t = pose->translation();
  ceres::Problem problem;
  for (int i : inliers) {
    problem.AddResidualBlock(RayPointAngleResidual::Create(rays[i], x_in_board[i]), nullptr,
                             q.coeffs().data(), t.data());
  }
  problem.SetManifold(q.coeffs().data(), new ceres::EigenQuaternionManifold);
  ceres::Solver::Options options;
  options.max_num_iterations = max_iterations;
  options.linear_solver_type = ceres::DENSE_QR;
  options.num_threads = 1;
  options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  if (!summary.IsSolutionUsable()) return;
  pose->linear() = q.normalized().toRotationMatrix();
  pose->translation() = t;
}

// Largest and smallest principal spreads (standard deviations) of a point set.
Eigen::Vector2d PrincipalSpreads(const std::vector<Eigen::Vector3d>& x) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : x) mean += p;
  mean /= static_cast<double>(x.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : x) cov += (p - mean) * (p - mean).transpose();
  cov /= static_cast<double>(x.size());
  const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov).eigenvalues();
  return Eigen::Vector2d(std::sqrt(std::max(ev[2], 0.0)), std::sqrt(std::max(ev[1], 0.0)));
}

std::string FormatMilli(double x) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.3g", x * 1e3);
  return text;
}

}  // namespace

int SolveThreeRayPose(const std::array<Ray, 3>& rays_in_ref,
                      const std::array<Eigen::Vector3d, 3>& x_in_board,
                      std::vector<Eigen::Isometry3d>* ref_from_board) {
  ref_from_board->clear();
  DistanceEquations eq;
  const double d01 = (x_in_board[0] - x_in_board[1]).norm();
  const double d02 = (x_in_board[0] - x_in_board[2]).norm();
  const double d12 = (x_in_board[1] - x_in_board[2]).norm();
  const double scale = std::max({d01, d02, d12});
  const double twice_area =
      (x_in_board[1] - x_in_board[0]).cross(x_in_board[2] - x_in_board[0]).norm();
  if (!(scale > 0.0) || twice_area < 1e-9 * scale * scale) return 0;

  // Normalised frame: origins' centroid at zero, largest point distance 1.
  const Eigen::Vector3d shift =
      (rays_in_ref[0].origin + rays_in_ref[1].origin + rays_in_ref[2].origin) / 3.0;
  for (int i = 0; i < 3; ++i) {
    eq.a[i] = (rays_in_ref[i].origin - shift) / scale;
    eq.b[i] = rays_in_ref[i].direction.normalized();
  }
  eq.d2 = {d01 * d01 / (scale * scale), d02 * d02 / (scale * scale), d12 * d12 / (scale * scale)};

  // Eliminate l2 and l3 (docs/central-init.md, "Pose from three rays").
  const auto& a = eq.a;
  const auto& b = eq.b;
  const Eigen::Vector3d a01 = a[0] - a[1], a02 = a[0] - a[2], a12 = a[1] - a[2];
  // F01 = l2^2 + b01(l1) l2 + c01(l1), F02 = l3^2 + b02(l1) l3 + c02(l1).
  const Poly b01 = {-2.0 * b[1].dot(a01), -2.0 * b[0].dot(b[1])};
  const Poly c01 = {a01.squaredNorm() - eq.d2[0], 2.0 * b[0].dot(a01), 1.0};
  const Poly b02 = {-2.0 * b[2].dot(a02), -2.0 * b[0].dot(b[2])};
  const Poly c02 = {a02.squaredNorm() - eq.d2[1], 2.0 * b[0].dot(a02), 1.0};
  // F12 reduced by F01 and F02: alpha l2 l3 + beta l2 + gamma l3 + delta = 0.
  const Poly alpha = {-2.0 * b[1].dot(b[2])};
  const Poly beta = Add(Scale(b01, -1.0), Poly{2.0 * b[1].dot(a12)});
  const Poly gamma = Add(Scale(b02, -1.0), Poly{-2.0 * b[2].dot(a12)});
  const Poly delta =
      Add(Add(Scale(c01, -1.0), Scale(c02, -1.0)), Poly{a12.squaredNorm() - eq.d2[2]});
  // l2 = -(gamma l3 + delta) / (alpha l3 + beta) into F01: e2 l3^2 + e1 l3 + e0 = 0.
  const Poly e2 = Add(Add(Mul(gamma, gamma), Scale(Mul(Mul(b01, gamma), alpha), -1.0)),
                      Mul(c01, Mul(alpha, alpha)));
  const Poly e1 = Add(Add(Scale(Mul(gamma, delta), 2.0),
                          Scale(Mul(b01, Add(Mul(gamma, beta), Mul(delta, alpha))), -1.0)),
                      Scale(Mul(c01, Mul(alpha, beta)), 2.0));
  const Poly e0 = Add(Add(Mul(delta, delta), Scale(Mul(Mul(b01, delta), beta), -1.0)),
                      Mul(c01, Mul(beta, beta)));
  // Resultant in l3 of that quadratic and F02: degree 8 in l1.
  const Poly p = Add(Mul(e2, c02), Scale(e0, -1.0));            // e2 c02 - e0
  const Poly q = Add(Mul(e2, b02), Scale(e1, -1.0));            // e2 b02 - e1
  const Poly r = Add(Mul(e1, c02), Scale(Mul(e0, b02), -1.0));  // e1 c02 - e0 b02
  const Poly resultant = Add(Mul(p, p), Scale(Mul(q, r), -1.0));

  std::vector<Eigen::Vector3d> depths;
  for (double l1 : NearlyRealRoots(resultant)) {
    const double qv = Eval(q, l1);
    const double l3 = std::abs(qv) > 1e-300 ? -Eval(p, l1) / qv : 0.0;
    const double den = Eval(alpha, l1) * l3 + Eval(beta, l1);
    const double l2 =
        std::abs(den) > 1e-300 ? -(Eval(gamma, l1) * l3 + Eval(delta, l1)) / den : 0.0;
    Eigen::Vector3d l(l1, l2, l3);
    if (!RefineDepths(eq, &l)) continue;
    const bool repeated = std::any_of(depths.begin(), depths.end(), [&](const Eigen::Vector3d& o) {
      return (o - l).norm() < 1e-9 * (1.0 + l.norm());
    });
    if (!repeated) depths.push_back(l);
  }

  for (const Eigen::Vector3d& l : depths) {
    Eigen::Matrix3d src, dst;
    for (int i = 0; i < 3; ++i) {
      src.col(i) = x_in_board[i];
      dst.col(i) = rays_in_ref[i].origin + scale * l[i] * eq.b[i];
    }
    Eigen::Isometry3d pose;
    pose.matrix() = Eigen::umeyama(src, dst, false);
    ref_from_board->push_back(pose);
  }
  return static_cast<int>(ref_from_board->size());
}

bool RayPoseOptions::IsValid(std::string* error) const {
  if (!(inlier_angle_rad > 0.0 && inlier_angle_rad < M_PI / 2)) {
    *error = "inlier_angle_rad must be in (0, pi/2)";
  } else if (max_iterations < 1) {
    *error = "max_iterations must be at least 1";
  } else if (!(confidence > 0.0 && confidence < 1.0)) {
    *error = "confidence must be in (0, 1)";
  } else if (min_inliers < 4) {
    *error = "min_inliers must be at least 4 (three to solve, one to choose)";
  } else if (!(min_sample_area_fraction >= 0.0 && min_sample_area_fraction < 1.0)) {
    *error = "min_sample_area_fraction must be in [0, 1)";
  } else if (refine_max_iterations < 1) {
    *error = "refine_max_iterations must be at least 1";
  } else {
    return true;
  }
  return false;
}

bool EstimatePoseFromRays(const std::vector<Ray>& rays_in_ref,
                          const std::vector<Eigen::Vector3d>& x_in_board,
                          const RayPoseOptions& options, Eigen::Isometry3d* ref_from_board,
                          std::vector<int>* inliers, std::string* error) {
  if (!options.IsValid(error)) return false;
  const int n = static_cast<int>(rays_in_ref.size());
  if (static_cast<int>(x_in_board.size()) != n) {
    *error = "pose from rays: " + std::to_string(n) + " rays but " +
             std::to_string(x_in_board.size()) + " board points; they must pair up";
    return false;
  }
  if (n < std::max(4, options.min_inliers)) {
    *error = "pose from rays: " + std::to_string(n) + " rays are too few, at least " +
             std::to_string(std::max(4, options.min_inliers)) +
             " are needed (the grid overlaps the calibrated region too little)";
    return false;
  }
  const Eigen::Vector2d spreads = PrincipalSpreads(x_in_board);
  if (!(spreads[1] > 1e-6 * spreads[0])) {
    *error = "pose from rays: the board points are collinear, so the grid's pose is not determined";
    return false;
  }
  const double min_twice_area = options.min_sample_area_fraction * 8.0 * spreads[0] * spreads[1];

  const double threshold2 = options.inlier_angle_rad * options.inlier_angle_rad;
  auto score = [&](const Eigen::Isometry3d& pose, std::vector<int>* in) {
    double cost = 0.0;
    if (in) in->clear();
    for (int i = 0; i < n; ++i) {
      const double angle = RayPointAngle(rays_in_ref[i], pose * x_in_board[i]);
      if (angle * angle < threshold2) {
        cost += angle * angle;
        if (in) in->push_back(i);
      } else {
        cost += threshold2;
      }
    }
    return cost;
  };

  std::mt19937_64 rng(options.seed);
  std::uniform_int_distribution<int> pick(0, n - 1);
  double best_cost = std::numeric_limits<double>::infinity();
  Eigen::Isometry3d best_pose = Eigen::Isometry3d::Identity();
  int best_count = 0;
  int required = options.max_iterations;
  std::vector<Eigen::Isometry3d> candidates;
  std::vector<int> candidate_inliers;
  for (int it = 0; it < std::min(required, options.max_iterations); ++it) {
    std::array<int, 3> idx;
    bool found = false;
    for (int attempt = 0; attempt < 100 && !found; ++attempt) {
      idx = {pick(rng), pick(rng), pick(rng)};
      if (idx[0] == idx[1] || idx[0] == idx[2] || idx[1] == idx[2]) continue;
      found = (x_in_board[idx[1]] - x_in_board[idx[0]])
                  .cross(x_in_board[idx[2]] - x_in_board[idx[0]])
                  .norm() >= min_twice_area;
    }
    if (!found) continue;
    SolveThreeRayPose({rays_in_ref[idx[0]], rays_in_ref[idx[1]], rays_in_ref[idx[2]]},
                      {x_in_board[idx[0]], x_in_board[idx[1]], x_in_board[idx[2]]}, &candidates);
    for (const Eigen::Isometry3d& pose : candidates) {
      const double cost = score(pose, &candidate_inliers);
      if (cost < best_cost) {
        best_cost = cost;
        best_pose = pose;
        best_count = static_cast<int>(candidate_inliers.size());
        const double w = static_cast<double>(best_count) / n;
        const double p_good = w * w * w;
        if (p_good >= 1.0) {
          required = 0;
        } else if (p_good > 0.0) {
          required = static_cast<int>(
              std::ceil(std::log(1.0 - options.confidence) / std::log(1.0 - p_good)));
        }
      }
    }
  }

  std::vector<int> final_inliers;
  score(best_pose, &final_inliers);
  if (options.refine && static_cast<int>(final_inliers.size()) >= options.min_inliers) {
    Eigen::Isometry3d refined = best_pose;
    RefinePose(rays_in_ref, x_in_board, final_inliers, options.refine_max_iterations, &refined);
    std::vector<int> refined_inliers;
    if (score(refined, &refined_inliers) <= best_cost) {
      best_pose = refined;
      final_inliers = refined_inliers;
    }
  }
  if (static_cast<int>(final_inliers.size()) < options.min_inliers) {
    *error = "pose from rays: no consensus, the best pose puts only " +
             std::to_string(std::max<size_t>(best_count, final_inliers.size())) + " of " +
             std::to_string(n) + " points within " + FormatMilli(options.inlier_angle_rad) +
             " mrad of their rays (needs " + std::to_string(options.min_inliers) +
             "); the rays or the matches are wrong";
    return false;
  }
  *ref_from_board = best_pose;
  *inliers = final_inliers;
  return true;
}

}  // namespace raycal
