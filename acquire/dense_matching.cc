#include "acquire/dense_matching.h"

#include <cmath>

namespace raycal {

std::vector<Eigen::Vector2d> PixelLattice(int width, int height, double step) {
  std::vector<Eigen::Vector2d> pixels;
  if (!(step > 0) || width <= 0 || height <= 0) return pixels;
  const int nx = static_cast<int>(std::floor((width - 1) / step)) + 1;
  const int ny = static_cast<int>(std::floor((height - 1) / step)) + 1;
  const double x0 = 0.5 * ((width - 1) - (nx - 1) * step), y0 = 0.5 * ((height - 1) - (ny - 1) * step);
  pixels.reserve(static_cast<size_t>(nx) * ny);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) pixels.emplace_back(x0 + i * step, y0 + j * step);
  return pixels;
}

ImageMatches DenseMatches(const Board& board, const Detection& detection, const std::vector<Eigen::Vector2d>& pixels,
                          const std::string& name, const DenseMatchingOptions& options) {
  const ImageMatches grid = ToImageMatches(board, detection, name);
  ImageMatches result;
  result.name = name;
  if (options.include_grid_points) result.matches = grid.matches;
  const BoardInterpolator interpolator(board, grid, options.interpolation);
  for (const Eigen::Vector2d& pixel : pixels) {
    Eigen::Vector2d x_in_board;
    if (interpolator.Interpolate(pixel, &x_in_board)) result.matches.push_back({pixel, x_in_board, -1});
  }
  return result;
}

}  // namespace raycal
