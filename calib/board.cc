#include "calib/board.h"

#include <algorithm>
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

Eigen::Vector2d SquareGrid(int col, int row) { return {col, row}; }
Eigen::Vector2d DiagonalGrid(int col, int row) { return {2 * col + row % 2, row}; }
Eigen::Vector2d InnerCorners(int col, int row) { return {col + 1, row + 1}; }

// ChArUco's MARKER and DICT fields.
bool ParseCharucoFields(std::span<const std::string> fields, const std::string& spec, Board* b,
                        std::string* error) {
  if (!ParseLength(fields[0], &b->marker_m) || b->marker_m >= b->square_m) {
    *error = "board spec '" + spec + "': marker size '" + fields[0] +
             "' must be a positive length in metres smaller than the square";
    return false;
  }
  b->dictionary = fields[1];
  const auto known =
      std::find_if(std::begin(kArucoDictionaries), std::end(kArucoDictionaries),
                   [&](const ArucoDictionarySpec& d) { return d.name == b->dictionary; });
  if (known == std::end(kArucoDictionaries)) {
    *error = "board spec '" + spec + "': '" + b->dictionary +
             "' is not an OpenCV aruco dictionary (use one of DICT_4X4_50 ... DICT_7X7_1000, "
             "DICT_ARUCO_ORIGINAL, DICT_APRILTAG_16h5 ... DICT_APRILTAG_36h11)";
    return false;
  }
  // OpenCV's CharucoBoard puts a marker on every other square, numbered from 0 in the dictionary.
  const long markers = static_cast<long>(b->cols) * b->rows / 2;
  if (markers > known->markers) {
    *error = "board spec '" + spec + "': a " + std::to_string(b->cols) + "x" +
             std::to_string(b->rows) + " ChArUco board needs " + std::to_string(markers) +
             " markers but " + b->dictionary + " has " + std::to_string(known->markers) +
             " (use a larger dictionary or fewer squares)";
    return false;
  }
  return true;
}

std::string CharucoFields(const Board& b) {
  return ":" + FormatLength(b.marker_m) + ":" + b.dictionary;
}

constexpr std::string_view kGridReason =
    "with 2 points along a row or column any four blobs that make a quadrilateral pass as a grid";

// One entry per BoardKind, in enum order.
const BoardKindSpec kKinds[] = {
    {BoardKind::kCheckerboard, "checkerboard", "checkerboard:COLSxROWS:SQUARE", 3, "inner corners",
     "OpenCV's checkerboard detectors need more than 2 corners each way", 0, SquareGrid, false, 0,
     nullptr, nullptr},
    {BoardKind::kCircles, "circles", "circles:COLSxROWS:SPACING", 3, "circles", kGridReason, 0,
     SquareGrid, false, 0, nullptr, nullptr},
    {BoardKind::kAsymmetricCircles, "acircles", "acircles:COLSxROWS:SPACING", 3, "circles",
     kGridReason, 0, DiagonalGrid, false, 0, nullptr, nullptr},
    {BoardKind::kCharuco, "charuco", "charuco:COLSxROWS:SQUARE:MARKER:DICT", 3, "squares",
     "ChArUco numbers the inner corners, at least 2x2", 1, InnerCorners, true, 2,
     ParseCharucoFields, CharucoFields},
};

static_assert(std::size(kKinds) == kNumBoardKinds, "one entry per BoardKind");

}  // namespace

std::span<const BoardKindSpec> BoardKindSpecs() { return kKinds; }

const BoardKindSpec& KindSpec(BoardKind kind) { return kKinds[static_cast<int>(kind)]; }

Eigen::Vector2d Board::PointInBoard(int id) const {
  return square_m * Spec().point_in_squares(id % PointCols(), id / PointCols());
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
  const BoardKindSpec& spec = Spec();
  return std::string(spec.name) + ":" + std::to_string(cols) + "x" + std::to_string(rows) + ":" +
         FormatLength(square_m) + (spec.extra_spec ? spec.extra_spec(*this) : "");
}

bool ParseBoardSpec(const std::string& spec, Board* board, std::string* error) {
  const std::vector<std::string> parts = Split(spec, ':');
  std::string usage = " (expected ";
  for (const BoardKindSpec& kind : kKinds)
    usage += std::string(kind.form) + (&kind == &kKinds[std::size(kKinds) - 1] ? "" : ", ");
  usage += "; sizes in metres)";
  if (parts.empty()) {
    *error = "empty board spec" + usage;
    return false;
  }
  const auto kind = std::find_if(std::begin(kKinds), std::end(kKinds),
                                 [&](const BoardKindSpec& k) { return k.name == parts[0]; });
  if (kind == std::end(kKinds)) {
    *error = "unknown board kind '" + parts[0] + "' in board spec '" + spec + "'" + usage;
    return false;
  }
  const size_t expected_parts = 3 + kind->extra_fields;
  if (parts.size() != expected_parts) {
    *error = "board spec '" + spec + "' has " + std::to_string(parts.size()) + " fields, " +
             parts[0] + " needs " + std::to_string(expected_parts) + usage;
    return false;
  }
  Board b;
  b.kind = kind->kind;
  if (!ParseSize(parts[1], &b.cols, &b.rows)) {
    *error = "board spec '" + spec + "': size '" + parts[1] + "' is not COLSxROWS";
    return false;
  }
  if (b.cols < kind->min_size || b.rows < kind->min_size) {
    const std::string min = std::to_string(kind->min_size);
    *error = "board spec '" + spec + "': size " + parts[1] + " is too small; the smallest " +
             std::string(kind->name) + " is " + min + "x" + min + " " +
             std::string(kind->size_unit) + " (" + std::string(kind->min_size_reason) + "), e.g. " +
             parts[0] + ":" + min + "x" + min;
    for (size_t i = 2; i < parts.size(); ++i) *error += ":" + parts[i];
    return false;
  }
  if (b.cols > 1000 || b.rows > 1000) {
    *error = "board spec '" + spec + "': size " + parts[1] + " exceeds 1000x1000";
    return false;
  }
  if (!ParseLength(parts[2], &b.square_m)) {
    *error = "board spec '" + spec + "': '" + parts[2] + "' is not a positive length in metres";
    return false;
  }
  if (kind->parse_extra &&
      !kind->parse_extra(std::span<const std::string>(parts).subspan(3), spec, &b, error))
    return false;
  *board = b;
  return true;
}

}  // namespace raycal
