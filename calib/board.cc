#include "calib/board.h"

#include <charconv>
#include <cmath>
#include <sstream>

namespace raycal {
namespace {

std::vector<std::string> Split(const std::string& s, char sep) {
  std::vector<std::string> parts;
  std::string part;
  std::istringstream in(s);
  while (std::getline(in, part, sep)) parts.push_back(part);
  if (!s.empty() && s.back() == sep) parts.push_back("");
  return parts;
}

bool ParseSize(const std::string& s, int* cols, int* rows) {
  const size_t x = s.find('x');
  if (x == std::string::npos) return false;
  const char* begin = s.data();
  const auto c = std::from_chars(begin, begin + x, *cols);
  const auto r = std::from_chars(begin + x + 1, begin + s.size(), *rows);
  return c.ec == std::errc() && c.ptr == begin + x && r.ec == std::errc() &&
         r.ptr == begin + s.size();
}

bool ParseLength(const std::string& s, double* metres) {
  if (s.empty()) return false;
  char* end = nullptr;
  *metres = std::strtod(s.c_str(), &end);
  return end == s.c_str() + s.size() && std::isfinite(*metres) && *metres > 0.0;
}

std::string FormatLength(double metres) {
  std::ostringstream out;
  out.precision(12);
  out << metres;
  return out.str();
}

}  // namespace

int Board::PointCols() const { return kind == BoardKind::kCharuco ? cols - 1 : cols; }
int Board::PointRows() const { return kind == BoardKind::kCharuco ? rows - 1 : rows; }

Eigen::Vector2d Board::PointInBoard(int id) const {
  const int col = id % PointCols();
  const int row = id / PointCols();
  switch (kind) {
    case BoardKind::kAsymmetricCircles:
      return {(2 * col + row % 2) * square_m, row * square_m};
    case BoardKind::kCharuco:
      return {(col + 1) * square_m, (row + 1) * square_m};
    case BoardKind::kCheckerboard:
    case BoardKind::kCircles:
      break;
  }
  return {col * square_m, row * square_m};
}

std::vector<Eigen::Vector2d> Board::PointsInBoard() const {
  std::vector<Eigen::Vector2d> points;
  points.reserve(NumPoints());
  for (int id = 0; id < NumPoints(); ++id) points.push_back(PointInBoard(id));
  return points;
}

double Board::Diameter() const {
  const std::vector<Eigen::Vector2d> points = PointsInBoard();
  double diameter = 0.0;
  for (const Eigen::Vector2d& a : points)
    for (const Eigen::Vector2d& b : points) diameter = std::max(diameter, (a - b).norm());
  return diameter;
}

std::string Board::ToSpec() const {
  std::string size = std::to_string(cols) + "x" + std::to_string(rows);
  switch (kind) {
    case BoardKind::kCheckerboard:
      return "checkerboard:" + size + ":" + FormatLength(square_m);
    case BoardKind::kCircles:
      return "circles:" + size + ":" + FormatLength(square_m);
    case BoardKind::kAsymmetricCircles:
      return "acircles:" + size + ":" + FormatLength(square_m);
    case BoardKind::kCharuco:
      return "charuco:" + size + ":" + FormatLength(square_m) + ":" + FormatLength(marker_m) +
             ":" + dictionary;
  }
  return "";
}

bool ParseBoardSpec(const std::string& spec, Board* board, std::string* error) {
  const std::vector<std::string> parts = Split(spec, ':');
  const std::string usage =
      " (expected checkerboard:COLSxROWS:SQUARE, circles:COLSxROWS:SPACING, "
      "acircles:COLSxROWS:SPACING or charuco:COLSxROWS:SQUARE:MARKER:DICT, sizes in metres)";
  Board b;
  if (parts.empty()) {
    *error = "empty board spec" + usage;
    return false;
  }
  const std::string& kind = parts[0];
  size_t expected_parts = 3;
  if (kind == "checkerboard") {
    b.kind = BoardKind::kCheckerboard;
  } else if (kind == "circles") {
    b.kind = BoardKind::kCircles;
  } else if (kind == "acircles") {
    b.kind = BoardKind::kAsymmetricCircles;
  } else if (kind == "charuco") {
    b.kind = BoardKind::kCharuco;
    expected_parts = 5;
  } else {
    *error = "unknown board kind '" + kind + "' in board spec '" + spec + "'" + usage;
    return false;
  }
  if (parts.size() != expected_parts) {
    *error = "board spec '" + spec + "' has " + std::to_string(parts.size()) + " fields, " +
             kind + " needs " + std::to_string(expected_parts) + usage;
    return false;
  }
  if (!ParseSize(parts[1], &b.cols, &b.rows)) {
    *error = "board spec '" + spec + "': size '" + parts[1] + "' is not COLSxROWS";
    return false;
  }
  const int min_size = b.kind == BoardKind::kCharuco ? 3 : 2;
  if (b.cols < min_size || b.rows < min_size || b.cols > 1000 || b.rows > 1000) {
    *error = "board spec '" + spec + "': size " + parts[1] + " must be at least " +
             std::to_string(min_size) + "x" + std::to_string(min_size);
    return false;
  }
  if (!ParseLength(parts[2], &b.square_m)) {
    *error = "board spec '" + spec + "': '" + parts[2] + "' is not a positive length in metres";
    return false;
  }
  if (b.kind == BoardKind::kCharuco) {
    if (!ParseLength(parts[3], &b.marker_m) || b.marker_m >= b.square_m) {
      *error = "board spec '" + spec + "': marker size '" + parts[3] +
               "' must be a positive length in metres smaller than the square";
      return false;
    }
    b.dictionary = parts[4];
    if (b.dictionary.rfind("DICT_", 0) != 0) {
      *error = "board spec '" + spec + "': '" + b.dictionary +
               "' is not an OpenCV aruco dictionary name such as DICT_6X6_250";
      return false;
    }
  }
  *board = b;
  return true;
}

}  // namespace raycal
