// BootstrapAnchorCamera (calib/anchor_camera.h): every grid's pose without any overlap between the
// grids, by the linear method of Scaramuzza, Martinelli and Siegwart (2006) for central cameras
// with a radially symmetric field, then FitAnchorCamera from those poses.
//
// The ray of the pixel p, with (u, v) = (p - c) / scale about a centre c, is (u, v, f(rho)),
// rho = |(u, v)|, f(rho) = a0 + a2 rho^2 + a3 rho^3 + a4 rho^4 (dimensionless): a pinhole has f
// constant, a fisheye f falling through 0 at 90 degrees, a catadioptric camera any such curve.
// The board point X = (X, Y, 0) is at R X + t in the camera frame. The third component of the
// cross product of the ray with that point does not involve f or the third row of R or t3:
//   u (r21 X + r22 Y + t2) - v (r11 X + r12 Y + t1) = 0,
// one homogeneous linear equation per point in (r11, r12, r21, r22, t1, t2), solved per grid up
// to scale (SVD). The scale and (r31, r32) follow from the orthonormality of R's first two
// columns (a quadratic in the squared scale), the sign of the scale from (u, v) pointing the
// same way as the point's (x, y), the sign of (r31, r32) from the residual of the next step. The
// other two components are linear in (a0, a2, a3, a4) and every grid's t3: one least-squares
// solve over all grids. The centre c is chosen among a few candidates around the image centre by
// that solve's residual; FitAnchorCamera then refines the centre with everything else.
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include "calib/anchor_camera.h"

namespace raycal {
namespace {

struct GridPoints {
  std::vector<Eigen::Vector2d> uv;          // (pixel - centre) / scale
  std::vector<Eigen::Vector2d> x_in_board;  // metres
};

// The first two rows of R and t (r11, r12, r21, r22, t1, t2) of one grid, and the two choices
// of (r31, r32).
struct PartialPose {
  double r11, r12, r21, r22, t1, t2;
  double r31, r32;  // one choice; the other is (-r31, -r32)
  // The radial constraint's misfit: the smallest squared singular value over the sum of all
  // (scale-free), the criterion of the centre.
  double misfit;
};

std::optional<PartialPose> SolvePartialPose(const GridPoints& grid) {
  const int n = static_cast<int>(grid.uv.size());
  if (n < 6) return std::nullopt;
  Eigen::MatrixXd m(n, 6);
  for (int i = 0; i < n; ++i) {
    const double u = grid.uv[i].x(), v = grid.uv[i].y();
    const double x = grid.x_in_board[i].x(), y = grid.x_in_board[i].y();
    m.row(i) << -v * x, -v * y, u * x, u * y, -v, u;
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(m, Eigen::ComputeFullV);
  const Eigen::Matrix<double, 6, 1> h = svd.matrixV().col(5);
  const Eigen::VectorXd sigma = svd.singularValues();
  const double misfit = sigma[5] * sigma[5] / std::max(1e-300, sigma.squaredNorm());
  const double a = h[0] * h[0] + h[2] * h[2];
  const double b = h[1] * h[1] + h[3] * h[3];
  const double c = h[0] * h[1] + h[2] * h[3];
  // |r1| = |r2| = 1, r1 . r2 = 0 with (r11, r12, r21, r22) = lambda h: for mu = lambda^2,
  // (a b - c^2) mu^2 - (a + b) mu + 1 = 0; r31^2 = 1 - mu a, r32^2 = 1 - mu b, r31 r32 = -mu c.
  const double q2 = a * b - c * c, q1 = -(a + b);
  double mu = 0.0;
  if (std::abs(q2) < 1e-15 * q1 * q1) {
    mu = -1.0 / q1;
  } else {
    const double disc = q1 * q1 - 4.0 * q2;
    if (!(disc >= 0.0)) return std::nullopt;
    // The smaller positive root: the larger makes 1 - mu a or 1 - mu b negative.
    const double r1 = (-q1 - std::sqrt(disc)) / (2.0 * q2);
    const double r2 = (-q1 + std::sqrt(disc)) / (2.0 * q2);
    mu = std::numeric_limits<double>::infinity();
    for (double r : {r1, r2}) {
      if (r > 0.0 && r * a <= 1.0 + 1e-9 && r * b <= 1.0 + 1e-9) mu = std::min(mu, r);
    }
    if (!std::isfinite(mu)) return std::nullopt;
  }
  double lambda = std::sqrt(mu);
  // (u, v) points the same way as the camera-frame point's (x, y).
  double agreement = 0.0;
  for (int i = 0; i < n; ++i) {
    const double x = grid.x_in_board[i].x(), y = grid.x_in_board[i].y();
    agreement += grid.uv[i].x() * (h[0] * x + h[1] * y + h[4]) +
                 grid.uv[i].y() * (h[2] * x + h[3] * y + h[5]);
  }
  if (agreement < 0.0) lambda = -lambda;
  PartialPose pose{lambda * h[0], lambda * h[1], lambda * h[2], lambda * h[3], lambda * h[4],
                   lambda * h[5], 0.0,           0.0,           misfit};
  const double r31_2 = std::max(0.0, 1.0 - mu * a);
  const double r32_2 = std::max(0.0, 1.0 - mu * b);
  pose.r31 = std::sqrt(r31_2);
  pose.r32 = pose.r31 > 1e-6 ? -mu * c / pose.r31 : std::sqrt(r32_2);
  return pose;
}

// The rows of the linear system in (a0, a2, a3, a4, t3) of one grid for one choice of sign
// (r31, r32) * sign: appended to *rows / *rhs with t3 in column 4 + t3_column.
void AppendRows(const GridPoints& grid, const PartialPose& pose, double sign, int t3_column,
                std::vector<std::pair<Eigen::VectorXd, double>>* rows, int num_columns) {
  for (size_t i = 0; i < grid.uv.size(); ++i) {
    const double u = grid.uv[i].x(), v = grid.uv[i].y();
    const double x = grid.x_in_board[i].x(), y = grid.x_in_board[i].y();
    const double xc = pose.r11 * x + pose.r12 * y + pose.t1;
    const double yc = pose.r21 * x + pose.r22 * y + pose.t2;
    const double zc0 = sign * (pose.r31 * x + pose.r32 * y);
    const double rho = std::hypot(u, v);
    const double powers[4] = {1.0, rho * rho, rho * rho * rho, rho * rho * rho * rho};
    // v (zc0 + t3) - f yc = 0 and f xc - u (zc0 + t3) = 0.
    Eigen::VectorXd first = Eigen::VectorXd::Zero(num_columns);
    Eigen::VectorXd second = Eigen::VectorXd::Zero(num_columns);
    for (int k = 0; k < 4; ++k) {
      first[k] = -yc * powers[k];
      second[k] = xc * powers[k];
    }
    first[4 + t3_column] = v;
    second[4 + t3_column] = -u;
    rows->emplace_back(first, -v * zc0);
    rows->emplace_back(second, u * zc0);
  }
}

// Least squares of the rows; the solution and the RMS residual.
Eigen::VectorXd SolveRows(const std::vector<std::pair<Eigen::VectorXd, double>>& rows,
                          int num_columns, double* rms) {
  Eigen::MatrixXd a(rows.size(), num_columns);
  Eigen::VectorXd b(rows.size());
  for (size_t i = 0; i < rows.size(); ++i) {
    a.row(i) = rows[i].first.transpose();
    b[i] = rows[i].second;
  }
  const Eigen::VectorXd x = a.colPivHouseholderQr().solve(b);
  *rms = std::sqrt((a * x - b).squaredNorm() / std::max<size_t>(1, rows.size()));
  return x;
}

struct LinearSolution {
  double rms = std::numeric_limits<double>::infinity();
  std::vector<std::optional<Eigen::Isometry3d>> cam_from_board;  // per grid
  double a0 = 0.0;
};

// The radial constraint's mean misfit about `centre` in *rms; with `full`, also the signs, the
// polynomial and the poses.
LinearSolution SolveForCentre(const std::vector<std::vector<PixelObservation>>& by_grid,
                              const Eigen::Vector2d& centre, double scale, bool full) {
  LinearSolution out;
  out.cam_from_board.resize(by_grid.size());
  std::vector<GridPoints> points(by_grid.size());
  std::vector<std::optional<PartialPose>> partial(by_grid.size());
  std::vector<int> solved;
  for (size_t g = 0; g < by_grid.size(); ++g) {
    for (const PixelObservation& o : by_grid[g]) {
      points[g].uv.push_back((o.pixel - centre) / scale);
      points[g].x_in_board.push_back(o.x_in_board.head<2>());
    }
    partial[g] = SolvePartialPose(points[g]);
    if (partial[g]) solved.push_back(static_cast<int>(g));
  }
  if (solved.empty()) return out;
  double misfit = 0.0;
  for (int g : solved) misfit += partial[g]->misfit / solved.size();
  if (!full) {
    out.rms = misfit;
    return out;
  }
  // The sign of (r31, r32) per grid (the tilt of the board towards or away from the camera).
  // One grid alone fits both equally (the mirror symmetry below), so the signs are chosen
  // jointly among the first kJointGrids grids: they join one at a time with the sign that fits
  // the joint system of those so far better, then each one's sign is flipped in turn and kept
  // flipped when that fits better, until no flip helps. Every further grid takes the sign that
  // fits it better with their polynomial (fixed), and one joint solve ends it.
  constexpr size_t kJointGrids = 12;
  std::vector<double> sign(by_grid.size(), 1.0);
  auto joint = [&](size_t num_grids, Eigen::VectorXd* solution) {
    const int columns = 4 + static_cast<int>(num_grids);
    std::vector<std::pair<Eigen::VectorXd, double>> rows;
    for (size_t k = 0; k < num_grids; ++k) {
      AppendRows(points[solved[k]], *partial[solved[k]], sign[solved[k]], static_cast<int>(k),
                 &rows, columns);
    }
    double rms = 0.0;
    Eigen::VectorXd x = SolveRows(rows, columns, &rms);
    if (solution) *solution = x;
    return x.allFinite() ? rms : std::numeric_limits<double>::infinity();
  };
  const size_t first = std::min(kJointGrids, solved.size());
  for (size_t k = 1; k < first; ++k) {
    const double plus = joint(k + 1, nullptr);
    sign[solved[k]] = -1.0;
    if (joint(k + 1, nullptr) >= plus) sign[solved[k]] = 1.0;
  }
  double current = joint(first, nullptr);
  for (int round = 0; round < 3; ++round) {
    bool changed = false;
    for (size_t k = 1; k < first; ++k) {
      sign[solved[k]] = -sign[solved[k]];
      const double flipped = joint(first, nullptr);
      if (flipped < current) {
        current = flipped;
        changed = true;
      } else {
        sign[solved[k]] = -sign[solved[k]];
      }
    }
    if (!changed) break;
  }
  Eigen::VectorXd x;
  joint(first, &x);
  if (!x.allFinite()) return out;
  const Eigen::Vector4d polynomial = x.head<4>();
  for (size_t k = first; k < solved.size(); ++k) {
    double best = std::numeric_limits<double>::infinity();
    for (double s : {1.0, -1.0}) {
      std::vector<std::pair<Eigen::VectorXd, double>> rows;
      AppendRows(points[solved[k]], *partial[solved[k]], s, 0, &rows, 5);
      for (auto& row : rows) {
        row.second -= row.first.head<4>().dot(polynomial);
        row.first.head<4>().setZero();
        row.first[0] = 1e-9;  // keeps the otherwise empty columns defined
      }
      double rms = 0.0;
      SolveRows(rows, 5, &rms);
      if (rms < best) {
        best = rms;
        sign[solved[k]] = s;
      }
    }
  }
  if (solved.size() > first) joint(solved.size(), &x);
  if (!x.allFinite()) return out;
  // The equations are unchanged when (r31, r32, t3) and f all change sign: that mirror image of
  // the solution has the board points behind the camera where the rays look ahead. The one
  // whose centre ray f(0) = a0 looks ahead is kept.
  if (x[0] < 0.0) {
    x = -x;
    for (int g : solved) sign[g] = -sign[g];
  }
  out.rms = misfit;
  out.a0 = x[0];
  for (size_t k = 0; k < solved.size(); ++k) {
    const PartialPose& p = *partial[solved[k]];
    const double s = sign[solved[k]];
    Eigen::Vector3d r1(p.r11, p.r21, s * p.r31), r2(p.r12, p.r22, s * p.r32);
    r1.normalize();
    r2 = (r2 - r2.dot(r1) * r1).normalized();
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.linear().col(0) = r1;
    pose.linear().col(1) = r2;
    pose.linear().col(2) = r1.cross(r2);
    pose.translation() = Eigen::Vector3d(p.t1, p.t2, x[4 + k]);
    out.cam_from_board[solved[k]] = pose;
  }
  return out;
}

}  // namespace

bool BootstrapAnchorCamera(const std::vector<PixelObservation>& observations, int num_grids,
                           int width, int height, AnchorFit* fit, std::vector<bool>* posed,
                           std::string* error) {
  std::vector<std::vector<PixelObservation>> by_grid(num_grids);
  for (const PixelObservation& o : observations) {
    if (o.grid < 0 || o.grid >= num_grids) {
      *error = "a pixel observation names a grid that does not exist";
      return false;
    }
    by_grid[o.grid].push_back(o);
  }
  const double scale = 0.5 * std::max(width, height);
  const Eigen::Vector2d image_centre((width - 1) / 2.0, (height - 1) / 2.0);
  double best_misfit = std::numeric_limits<double>::infinity();
  Eigen::Vector2d best_centre = image_centre;
  // The centre by the radial constraint's misfit, among centres within 12% of the image size of
  // its centre (a lens or mirror is rarely further off): a 9 x 9 search, then a finer one around
  // the best; then the whole linear solution there.
  for (double step : {0.03, 0.0075}) {
    const Eigen::Vector2d around = best_centre;
    for (int j = -4; j <= 4; ++j) {
      for (int i = -4; i <= 4; ++i) {
        const Eigen::Vector2d centre = around + step * Eigen::Vector2d(i * width, j * height);
        const double misfit = SolveForCentre(by_grid, centre, scale, false).rms;
        if (misfit < best_misfit) {
          best_misfit = misfit;
          best_centre = centre;
        }
      }
    }
  }
  const LinearSolution best = SolveForCentre(by_grid, best_centre, scale, true);
  if (!std::isfinite(best.rms)) {
    *error = "no grid could be posed by the linear radial model (too few points per grid)";
    return false;
  }
  // The frame: z along the ray of the centre, (0, 0, a0 > 0).
  std::vector<Eigen::Isometry3d> cam_from_board(num_grids, Eigen::Isometry3d::Identity());
  std::vector<PixelObservation> posed_observations;
  posed->assign(num_grids, false);
  for (int g = 0; g < num_grids; ++g) {
    if (!best.cam_from_board[g]) continue;
    cam_from_board[g] = *best.cam_from_board[g];
    (*posed)[g] = true;
    posed_observations.insert(posed_observations.end(), by_grid[g].begin(), by_grid[g].end());
  }
  return FitAnchorCamera(posed_observations, cam_from_board, fit, error);
}

}  // namespace raycal
