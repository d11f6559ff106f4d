// The derivation of every step is in docs/central-init.md; the names below follow it.
#include "calib/central_init.h"

#include <ceres/ceres.h>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <optional>
#include <sstream>

#include "calib/board_interpolation.h"

namespace raycal {
namespace {

constexpr double kPi = 3.14159265358979323846;

// What to do when the boards' poses do not determine the centre.
constexpr char kTiltAdvice[] =
    "tilt the board by 20 to 40 degrees about different axes between images, keeping large "
    "overlaps "
    "between them (sliding it along its normal or within its plane does not help)";

// Transfer error of one shared pixel seen on grids k and y: the line from the centre through grid
// k's (detected) point, cut with grid y's plane, minus grid y's (interpolated) point; metres on y.
struct TransferResidual {
  explicit TransferResidual(const SharedPoint& point) : point_(point) {}

  template <typename T>
  bool operator()(const T* centre, const T* rotation_k, const T* translation_k, const T* rotation_y,
                  const T* translation_y, T* residual) const {
    using Vec3 = Eigen::Matrix<T, 3, 1>;
    const Eigen::Map<const Eigen::Quaternion<T>> ref_from_k_q(rotation_k);
    const Eigen::Map<const Vec3> ref_from_k_t(translation_k);
    const Eigen::Map<const Eigen::Quaternion<T>> ref_from_y_q(rotation_y);
    const Eigen::Map<const Vec3> ref_from_y_t(translation_y);
    const Eigen::Quaternion<T> y_from_ref_q = ref_from_y_q.conjugate();
    const Vec3 centre_in_y = y_from_ref_q * (Eigen::Map<const Vec3>(centre) - ref_from_y_t);
    const Vec3 x_k_in_k(T(point_.x_in_ref_board.x()), T(point_.x_in_ref_board.y()), T(0));
    const Vec3 x_k_in_y = y_from_ref_q * (ref_from_k_q * x_k_in_k + ref_from_k_t - ref_from_y_t);
    const Vec3 direction = x_k_in_y - centre_in_y;
    const T depth = -centre_in_y.z() / direction.z();
    residual[0] = centre_in_y.x() + depth * direction.x() - T(point_.x_in_board.x());
    residual[1] = centre_in_y.y() + depth * direction.y() - T(point_.x_in_board.y());
    return true;
  }

  static ceres::CostFunction* Create(const SharedPoint& point) {
    return new ceres::AutoDiffCostFunction<TransferResidual, 2, 3, 4, 3, 4, 3>(
        new TransferResidual(point));
  }

  SharedPoint point_;
};

struct PoseParameters {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
};

// One solution of the solve: centre and poses in ref (metres), transfer errors, and how well the
// centre is determined (CentralInit's fields of the same names).
struct Candidate {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  std::vector<PoseParameters> poses;
  double linear_rms_m = 0.0;
  double polished_rms_m = 0.0;
  double uncertainty_m = 0.0;
  double distance_m = 0.0;
  double largest_tilt_rad = 0.0;
};

// Distances of the polish's restarts from the reference board, in units of the RMS spread of the
// shared points (normalised coordinates): from a board filling a wide field of view to a small,
// distant one.
constexpr double kRestartDepths[] = {0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0};

// Over every ordered pair of grids in `grids` (the reference among them).
double TransferRms(const Eigen::Vector3d& centre, const std::vector<int>& grids,
                   const std::vector<PoseParameters>& poses, const SharedPointTable& shared) {
  double sum = 0.0;
  int count = 0;
  for (int k : grids) {
    for (int y : grids) {
      if (k == y) continue;
      for (const SharedPoint& p : shared[k][y]) {
        Eigen::Vector2d r;
        const TransferResidual residual(p);
        residual(centre.data(), poses[k].rotation.coeffs().data(), poses[k].translation.data(),
                 poses[y].rotation.coeffs().data(), poses[y].translation.data(), r.data());
        sum += r.squaredNorm();
        ++count;
      }
    }
  }
  return count > 0 ? std::sqrt(sum / count) : 0.0;
}

// The transfer problem over every ordered pair of `grids` (at most points_per_pair points of each
// pair, evenly spread), the reference pose fixed. Returns the number of residual blocks.
int BuildTransferProblem(int reference, const std::vector<int>& grids,
                         const SharedPointTable& shared, size_t points_per_pair,
                         Eigen::Vector3d* centre, std::vector<PoseParameters>* poses,
                         ceres::Problem* problem) {
  int blocks = 0;
  for (int k : grids) {
    for (int y : grids) {
      if (k == y) continue;
      const std::vector<SharedPoint>& pair = shared[k][y];
      const size_t stride = (pair.size() + points_per_pair - 1) / points_per_pair;
      for (size_t i = 0; i < pair.size(); i += stride) {
        problem->AddResidualBlock(
            TransferResidual::Create(pair[i]), nullptr, centre->data(),
            (*poses)[k].rotation.coeffs().data(), (*poses)[k].translation.data(),
            (*poses)[y].rotation.coeffs().data(), (*poses)[y].translation.data());
        ++blocks;
      }
    }
  }
  for (int k : grids) {
    double* rotation = (*poses)[k].rotation.coeffs().data();
    if (!problem->HasParameterBlock(rotation)) continue;
    problem->SetManifold(rotation, new ceres::EigenQuaternionManifold);
    if (k == reference) {
      problem->SetParameterBlockConstant(rotation);
      problem->SetParameterBlockConstant((*poses)[k].translation.data());
    }
  }
  return blocks;
}

void Polish(int reference, const std::vector<int>& grids, const SharedPointTable& shared,
            size_t points_per_pair, int max_iterations, Eigen::Vector3d* centre,
            std::vector<PoseParameters>* poses) {
  ceres::Problem problem;
  BuildTransferProblem(reference, grids, shared, points_per_pair, centre, poses, &problem);
  ceres::Solver::Options options;
  options.max_num_iterations = max_iterations;
  options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;  // each residual touches two grids
  options.num_threads = 1;
  options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
}

// The centre's 1-sigma uncertainty (the longest axis of its covariance), metres: the transfer
// problem's Gauss-Newton covariance at the solution, scaled by the residual variance. Infinity
// when the Jacobian is rank-deficient (the poses do not determine the centre at all).
double CentreUncertainty(int reference, const std::vector<int>& grids,
                         const SharedPointTable& shared, size_t points_per_pair,
                         Eigen::Vector3d centre, std::vector<PoseParameters> poses) {
  ceres::Problem problem;
  const int blocks =
      BuildTransferProblem(reference, grids, shared, points_per_pair, &centre, &poses, &problem);
  const int dof = 2 * blocks - (3 + 6 * (static_cast<int>(grids.size()) - 1));
  double cost = 0.0;
  problem.Evaluate(ceres::Problem::EvaluateOptions(), &cost, nullptr, nullptr, nullptr);
  if (dof <= 0) return std::numeric_limits<double>::infinity();
  const double residual_variance = 2.0 * cost / dof;
  ceres::Covariance::Options options;
  options.num_threads = 1;
  ceres::Covariance covariance(options);
  const std::vector<std::pair<const double*, const double*>> block = {
      {centre.data(), centre.data()}};
  Eigen::Matrix3d centre_covariance;
  if (!covariance.Compute(block, &problem) ||
      !covariance.GetCovarianceBlock(centre.data(), centre.data(), centre_covariance.data())) {
    return std::numeric_limits<double>::infinity();
  }
  const double largest =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(centre_covariance).eigenvalues()[2];
  return std::sqrt(std::max(0.0, largest * residual_variance));
}

// Board coordinates normalised for conditioning: (x - mean) / scale, one scale for every grid so
// that the normalised world is a scaled copy of the metric one.
struct Normalisation {
  std::vector<Eigen::Vector2d> mean;  // per grid, metres
  double scale = 1.0;                 // metres
};

Normalisation ComputeNormalisation(int reference, const std::vector<int>& used,
                                   const std::vector<std::vector<SharedPoint>>& shared) {
  Normalisation n;
  n.mean.assign(shared.size(), Eigen::Vector2d::Zero());
  int ref_count = 0;
  for (int y : used) {
    for (const SharedPoint& p : shared[y]) {
      n.mean[reference] += p.x_in_ref_board;
      n.mean[y] += p.x_in_board;
    }
    n.mean[y] /= static_cast<double>(shared[y].size());
    ref_count += static_cast<int>(shared[y].size());
  }
  n.mean[reference] /= static_cast<double>(ref_count);
  double sum = 0.0;
  for (int y : used) {
    for (const SharedPoint& p : shared[y]) {
      sum += (p.x_in_ref_board - n.mean[reference]).squaredNorm() +
             (p.x_in_board - n.mean[y]).squaredNorm();
    }
  }
  n.scale = std::sqrt(sum / (2.0 * ref_count));
  if (!(n.scale > 0.0)) n.scale = 1.0;
  return n;
}

}  // namespace

bool CentralInitOptions::IsValid(std::string* error) const {
  if (min_shared_points < 9) {
    *error = "min_shared_points must be at least 9";
  } else if (!(min_tensor_conditioning >= 0.0 && min_tensor_conditioning < 1.0)) {
    *error = "min_tensor_conditioning must be in [0, 1)";
  } else if (!(min_centre_conditioning >= 0.0 && min_centre_conditioning < 1.0)) {
    *error = "min_centre_conditioning must be in [0, 1)";
  } else if (!(min_tilt_rad >= 0.0 && min_tilt_rad < kPi / 2)) {
    *error = "min_tilt_rad must be in [0, pi/2)";
  } else if (!(max_centre_uncertainty > 0.0)) {
    *error = "max_centre_uncertainty must be positive";
  } else if (polish_max_iterations < 1) {
    *error = "polish_max_iterations must be at least 1";
  } else if (polish_points_per_pair < 1) {
    *error = "polish_points_per_pair must be at least 1";
  } else {
    return true;
  }
  return false;
}

Eigen::Vector2d MatchingTensorResiduals(const MatchingTensors& s, const SharedPoint& point) {
  const double q1 = point.x_in_ref_board.x(), q2 = point.x_in_ref_board.y();
  const double a = point.x_in_board.x(), b = point.x_in_board.y();
  const double third_row = s[0] * a + s[1] * b + s[2];
  return Eigen::Vector2d(q1 * third_row + s[3] * a + s[4] * b + s[5],
                         q2 * third_row + s[6] * a + s[7] * b + s[8]);
}

bool EstimateMatchingTensors(const std::vector<SharedPoint>& points, MatchingTensors* s,
                             double* conditioning, std::string* error) {
  if (conditioning) *conditioning = 0.0;
  if (points.size() < 8) {
    *error =
        "the matching tensors need at least 8 shared points, got " + std::to_string(points.size());
    return false;
  }
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(2 * points.size(), 9);
  for (size_t i = 0; i < points.size(); ++i) {
    const double q1 = points[i].x_in_ref_board.x(), q2 = points[i].x_in_ref_board.y();
    const Eigen::RowVector3d q(points[i].x_in_board.x(), points[i].x_in_board.y(), 1.0);
    a.block<1, 3>(2 * i, 0) = q1 * q;
    a.block<1, 3>(2 * i, 3) = q;
    a.block<1, 3>(2 * i + 1, 0) = q2 * q;
    a.block<1, 3>(2 * i + 1, 6) = q;
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeFullV);
  const Eigen::VectorXd& sv = svd.singularValues();
  const double ratio = sv[0] > 0.0 ? sv[7] / sv[0] : 0.0;
  if (conditioning) *conditioning = ratio;
  if (!(ratio > 0.0) || !std::isfinite(ratio)) {
    *error =
        "the shared points do not determine the matching tensors (collinear or repeated points)";
    return false;
  }
  *s = svd.matrixV().col(8);
  return true;
}

Eigen::Matrix<double, 6, 1> CoupledVariables(const MatchingTensors& s, double o1, double o2) {
  Eigen::Matrix<double, 6, 1> x;
  x << s[5] + o1 * s[2], s[8] + o2 * s[2], s[3] + o1 * s[0], s[4] + o1 * s[1], s[6] + o2 * s[0],
      s[7] + o2 * s[1];
  return x;
}

Eigen::Matrix<double, 2, 4> OrthonormalityRows(const MatchingTensors& s) {
  Eigen::Matrix<double, 2, 4> rows;
  rows << s[0] * s[1], s[3] * s[1] + s[4] * s[0], s[6] * s[1] + s[7] * s[0],
      s[3] * s[4] + s[6] * s[7],  //
      s[0] * s[0] - s[1] * s[1], 2.0 * (s[3] * s[0] - s[4] * s[1]),
      2.0 * (s[6] * s[0] - s[7] * s[1]), s[3] * s[3] - s[4] * s[4] + s[6] * s[6] - s[7] * s[7];
  return rows;
}

Eigen::Isometry3d PoseFromTensors(const MatchingTensors& s, const Eigen::Vector3d& centre_in_ref,
                                  const std::vector<SharedPoint>& points) {
  const double o3 = centre_in_ref.z();
  const Eigen::Matrix<double, 6, 1> x = CoupledVariables(s, centre_in_ref.x(), centre_in_ref.y());
  // mu * (first two columns of R) and mu * (t - O), mu = lambda O3 up to sign.
  Eigen::Matrix<double, 3, 2> scaled_columns;
  scaled_columns << x[2], x[3], x[4], x[5], o3 * s[0], o3 * s[1];
  const Eigen::Vector3d scaled_offset(x[0], x[1], o3 * s[2]);
  const double mu = std::sqrt(scaled_columns.squaredNorm() / 2.0);
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(scaled_columns,
                                              Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Eigen::Matrix<double, 3, 2> columns = svd.matrixU() * svd.matrixV().transpose();
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() << columns.col(0), columns.col(1), columns.col(0).cross(columns.col(1));
  pose.translation() = centre_in_ref + scaled_offset / mu;

  // The other sign of mu reflects the grid through the centre; the shared pixels see both grids on
  // one half-line.
  int votes = 0;
  for (const SharedPoint& p : points) {
    const Eigen::Vector3d x_ref(p.x_in_ref_board.x(), p.x_in_ref_board.y(), 0.0);
    const Eigen::Vector3d x_y = pose * Eigen::Vector3d(p.x_in_board.x(), p.x_in_board.y(), 0.0);
    votes += (x_y - centre_in_ref).dot(x_ref - centre_in_ref) >= 0.0 ? 1 : -1;
  }
  if (votes < 0) {
    pose.linear().col(0) *= -1.0;
    pose.linear().col(1) *= -1.0;
    pose.translation() = centre_in_ref - scaled_offset / mu;
  }
  return pose;
}

bool SolveCentralFromSharedPoints(int reference, const SharedPointTable& table,
                                  const CentralInitOptions& options, CentralInit* init,
                                  std::string* error) {
  if (!options.IsValid(error)) return false;
  const int n = static_cast<int>(table.size());
  for (const auto& row : table) {
    if (static_cast<int>(row.size()) != n) {
      *error = "the table of shared points must be square";
      return false;
    }
  }
  if (reference < 0 || reference >= n) {
    *error = "the reference grid index is out of range";
    return false;
  }
  const std::vector<std::vector<SharedPoint>>& shared = table[reference];
  *init = CentralInit();
  init->reference = reference;
  init->ref_from_board.assign(n, std::nullopt);
  init->unused_reason.assign(n, "");
  init->shared_points.assign(n, 0);
  std::vector<int> sharing;
  for (int y = 0; y < n; ++y) {
    if (y == reference) continue;
    init->shared_points[y] = static_cast<int>(shared[y].size());
    if (init->shared_points[y] < options.min_shared_points) {
      init->unused_reason[y] = "shares " + std::to_string(init->shared_points[y]) +
                               " points with the reference grid, needs " +
                               std::to_string(options.min_shared_points);
    } else {
      sharing.push_back(y);
    }
  }
  auto too_few = [&](int count) {
    *error =
        "only " + std::to_string(count) + " grid(s) share at least " +
        std::to_string(options.min_shared_points) +
        " usable points with the reference grid, and the central initialisation needs 2 (three "
        "grids in all); capture more images whose boards overlap";
    return false;
  };
  if (sharing.size() < 2) return too_few(static_cast<int>(sharing.size()));

  const Normalisation norm = ComputeNormalisation(reference, sharing, shared);
  std::vector<std::vector<SharedPoint>> normalised(n);
  for (int y : sharing) {
    for (const SharedPoint& p : shared[y]) {
      normalised[y].push_back({(p.x_in_ref_board - norm.mean[reference]) / norm.scale,
                               (p.x_in_board - norm.mean[y]) / norm.scale});
    }
  }

  std::vector<int> used;
  std::vector<MatchingTensors> tensors(n);
  for (int y : sharing) {
    double conditioning = 0.0;
    std::string why;
    if (!EstimateMatchingTensors(normalised[y], &tensors[y], &conditioning, &why)) {
      init->unused_reason[y] = why;
    } else if (conditioning < options.min_tensor_conditioning) {
      init->unused_reason[y] = "its matching tensors are degenerate (conditioning " +
                               std::to_string(conditioning) +
                               "): the shared points are nearly collinear";
    } else {
      used.push_back(y);
    }
  }
  if (used.size() < 2) return too_few(static_cast<int>(used.size()));

  // (|O|^2, O1, O2, 1) is the null vector of the stacked orthonormality rows.
  Eigen::MatrixXd rows(2 * used.size(), 4);
  for (size_t k = 0; k < used.size(); ++k)
    rows.block<2, 4>(2 * k, 0) = OrthonormalityRows(tensors[used[k]]);
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(rows, Eigen::ComputeFullV);
  const Eigen::Vector4d sv = svd.singularValues().head<4>();
  const Eigen::Vector4d null = svd.matrixV().col(3);
  // Each grid's rows are products of its unit-norm tensors in normalised coordinates, so their
  // singular values are comparable to 1 for tilted grids; a grid parallel to the reference gives
  // zero rows, and grids parallel to one another give proportional rows.
  if (!(sv[2] >= options.min_centre_conditioning) ||
      std::abs(null[3]) < 1e-12 * null.head<3>().norm()) {
    *error =
        "the boards are all parallel to one another (or their poses differ too little) and do not "
        "determine the optical centre; " +
        std::string(kTiltAdvice);
    return false;
  }
  const Eigen::Vector4d solution = null / null[3];
  const double o3_squared = solution[0] - solution[1] * solution[1] - solution[2] * solution[2];
  if (!(o3_squared > 0.0) && !options.polish) {
    *error =
        "the boards give no real optical centre (it comes out in the reference board's plane): "
        "they are too nearly parallel to one another for the noise of the matches; " +
        std::string(kTiltAdvice);
    return false;
  }

  std::vector<int> grids = used;
  grids.push_back(reference);
  // A candidate from a centre (normalised coordinates, z < 0: the side of the reference board that
  // its printed face is seen from): each grid's pose from its tensors, in metres, then the polish.
  auto solve_from = [&](const Eigen::Vector3d& centre_normalised) {
    Candidate c;
    c.centre = norm.scale * centre_normalised;
    c.centre.head<2>() += norm.mean[reference];
    c.poses.resize(n);
    for (int y : used) {
      const Eigen::Isometry3d pose_normalised =
          PoseFromTensors(tensors[y], centre_normalised, normalised[y]);
      const Eigen::Matrix3d r = pose_normalised.linear();
      Eigen::Vector3d t = norm.scale * pose_normalised.translation() -
                          r * Eigen::Vector3d(norm.mean[y].x(), norm.mean[y].y(), 0.0);
      t.head<2>() += norm.mean[reference];
      c.poses[y] = {Eigen::Quaterniond(r), t};
    }
    c.linear_rms_m = TransferRms(c.centre, grids, c.poses, table);
    c.polished_rms_m = c.linear_rms_m;
    if (options.polish) {
      Candidate polished = c;
      Polish(reference, grids, table, options.polish_points_per_pair, options.polish_max_iterations,
             &polished.centre, &polished.poses);
      const double rms = TransferRms(polished.centre, grids, polished.poses, table);
      if (std::isfinite(rms) && rms <= c.linear_rms_m) {
        c.centre = polished.centre;
        c.poses = polished.poses;
        c.polished_rms_m = rms;
      }
    }
    c.distance_m =
        (Eigen::Vector3d(norm.mean[reference].x(), norm.mean[reference].y(), 0.0) - c.centre)
            .norm();
    c.uncertainty_m = CentreUncertainty(reference, grids, table, options.polish_points_per_pair,
                                        c.centre, c.poses);
    for (int k : grids) {
      for (int y : grids) {
        const Eigen::Vector3d normal_k =
            c.poses[k].rotation.normalized() * Eigen::Vector3d::UnitZ();
        const Eigen::Vector3d normal_y =
            c.poses[y].rotation.normalized() * Eigen::Vector3d::UnitZ();
        c.largest_tilt_rad =
            std::max(c.largest_tilt_rad, std::acos(std::clamp(normal_k.dot(normal_y), -1.0, 1.0)));
      }
    }
    return c;
  };
  auto determined = [&](const Candidate& c) {
    return c.uncertainty_m <= options.max_centre_uncertainty * c.distance_m &&
           c.largest_tilt_rad >= options.min_tilt_rad;
  };

  // The lowest transfer error among the candidates whose centre is determined; failing that, the
  // candidate closest to being determined, for the message.
  std::optional<Candidate> best;
  std::optional<Candidate> closest;
  double largest_tilt_seen_rad = 0.0;  // the largest over every candidate, for the message
  auto consider = [&](Candidate c) {
    largest_tilt_seen_rad = std::max(largest_tilt_seen_rad, c.largest_tilt_rad);
    if (determined(c) && (!best || c.polished_rms_m < best->polished_rms_m)) best = c;
    if (!closest || c.uncertainty_m * closest->distance_m < closest->uncertainty_m * c.distance_m) {
      closest = std::move(c);
    }
  };
  if (o3_squared > 0.0) consider(solve_from({solution[1], solution[2], -std::sqrt(o3_squared)}));
  double ambiguity_m = 0.0;  // distance between two centres that fit equally well
  // A linear solution determined to better than a quarter of the threshold is taken as it is.
  const bool confident =
      best && best->uncertainty_m <= 0.25 * options.max_centre_uncertainty * best->distance_m;
  if (!confident && options.polish) {
    // With few grids the linear solution has little redundancy: noise can push the centre out of
    // the real domain (|O|^2 < O1^2 + O2^2) or far from the truth although the transfer error
    // pins it down. The polish then restarts from centres at a series of distances from the
    // reference board, below the linear solution's (O1, O2) and below the shared points' mean.
    // The lowest error alone would not do: nearly coplanar boards with a centre near their plane
    // fit about as well as the truth (a flat valley), so only determined candidates are kept, and
    // the answer is rejected as ambiguous when another restart fits as well (its squared RMS within
    // 9 / (number of residuals) of the best's, about 3 sigma of a chi-square) with a centre more
    // than 3 sigma away.
    std::vector<Candidate> restarts;
    for (double depth : kRestartDepths) {
      for (const Eigen::Vector2d& foot :
           {Eigen::Vector2d(solution[1], solution[2]), Eigen::Vector2d(0.0, 0.0)}) {
        restarts.push_back(solve_from({foot.x(), foot.y(), -depth}));
        consider(restarts.back());
      }
    }
    int residuals = 0;
    for (int k : grids)
      for (int y : grids) residuals += 2 * static_cast<int>(table[k][y].size());
    for (const Candidate& c : restarts) {
      if (!best) break;
      const double best_squared = best->polished_rms_m * best->polished_rms_m;
      const bool fits_as_well =
          c.polished_rms_m * c.polished_rms_m <= best_squared * (1.0 + 9.0 / residuals);
      if (fits_as_well && (c.centre - best->centre).norm() > 3.0 * best->uncertainty_m) {
        ambiguity_m = (c.centre - best->centre).norm();
        best.reset();
      }
    }
  }
  const bool ambiguous = ambiguity_m > 0.0;
  if (!best) best = closest;

  init->centre_in_ref = best->centre;
  init->linear_rms_m = best->linear_rms_m;
  init->polished_rms_m = best->polished_rms_m;
  init->centre_uncertainty_m = best->uncertainty_m;
  init->centre_distance_m = best->distance_m;
  init->ref_from_board[reference] = Eigen::Isometry3d::Identity();
  for (int y : used) {
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.linear() = best->poses[y].rotation.normalized().toRotationMatrix();
    pose.translation() = best->poses[y].translation;
    init->ref_from_board[y] = pose;
  }
  init->largest_tilt_rad = best->largest_tilt_rad;
  if (ambiguous || !determined(*best)) {
    std::ostringstream message;
    message << std::fixed << std::setprecision(0);
    if (ambiguous) {
      message << "the boards fit optical centres " << 1e3 * ambiguity_m << " mm apart equally well";
    } else if (best->largest_tilt_rad < options.min_tilt_rad) {
      message << "the planes of the boards come out within " << std::setprecision(1)
              << largest_tilt_seen_rad * 180.0 / kPi << " degrees of one another, less than the "
              << options.min_tilt_rad * 180.0 / kPi << " needed";
    } else {
      message << "the boards determine the optical centre only to "
              << 1e3 * init->centre_uncertainty_m << " mm (1 sigma) at "
              << 1e3 * init->centre_distance_m << " mm from the reference board, more than "
              << 100.0 * options.max_centre_uncertainty << "% of that distance";
    }
    message << ": they are too nearly parallel to one another, or share too few points, for the "
               "noise of "
               "the matches; "
            << kTiltAdvice;
    *error = message.str();
    return false;
  }
  return true;
}

bool InitializeCentral(const Board& board, const std::vector<ImageMatches>& grids,
                       const CentralInitOptions& options, CentralInit* init, std::string* error) {
  if (!options.IsValid(error)) return false;
  const int n = static_cast<int>(grids.size());
  if (n < 3) {
    *error =
        "the central initialisation needs at least 3 overlapping grids, got " + std::to_string(n);
    return false;
  }
  std::vector<BoardInterpolator> interpolators;
  interpolators.reserve(n);
  for (const ImageMatches& grid : grids) interpolators.emplace_back(board, grid);

  SharedPointTable shared(n, std::vector<std::vector<SharedPoint>>(n));
  for (int k = 0; k < n; ++k) {
    for (int y = 0; y < n; ++y) {
      if (y == k) continue;
      for (const Match& m : grids[k].matches) {
        Eigen::Vector2d x_in_board;
        if (interpolators[y].Interpolate(m.pixel, &x_in_board))
          shared[k][y].push_back({m.x_in_board, x_in_board});
      }
    }
  }
  int reference = 0;
  std::pair<int, size_t> best(-1, 0);
  for (int k = 0; k < n; ++k) {
    std::pair<int, size_t> overlap(0, 0);
    for (int y = 0; y < n; ++y) {
      if (y == k) continue;
      if (static_cast<int>(shared[k][y].size()) >= options.min_shared_points) ++overlap.first;
      overlap.second += shared[k][y].size();
    }
    if (overlap > best) {
      best = overlap;
      reference = k;
    }
  }
  std::string why;
  if (!SolveCentralFromSharedPoints(reference, shared, options, init, &why)) {
    *error = "central initialisation with reference grid '" + grids[reference].name + "': " + why;
    return false;
  }
  return true;
}

}  // namespace raycal
