#include "acquire/corners_vnl.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>

#include "calib/atomic_file.h"

namespace raycal {
namespace {

std::string FormatNumber(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.4f", value);
  return buffer;
}

// A number, or nullopt-like false for '-' (not seen).
bool ParseField(const std::string& field, double* value, bool* present) {
  if (field == "-") {
    *present = false;
    return true;
  }
  const char* end = field.data() + field.size();
  const auto result = std::from_chars(field.data(), end, *value);
  if (result.ec != std::errc() || result.ptr != end || !std::isfinite(*value)) return false;
  *present = true;
  return true;
}

}  // namespace

std::string FormatCornersVnl(const Board& board, const std::vector<ImageDetection>& images) {
  std::string text = "# filename x y level\n";
  for (const ImageDetection& image : images) {
    if (!image.detection.found()) {
      text += image.filename + " - - -\n";
      continue;
    }
    std::vector<const DetectedPoint*> by_id(board.NumPoints(), nullptr);
    for (const DetectedPoint& p : image.detection.points)
      if (p.point_id >= 0 && p.point_id < board.NumPoints()) by_id[p.point_id] = &p;
    for (const DetectedPoint* p : by_id) {
      text += image.filename;
      text += p ? " " + FormatNumber(p->pixel.x()) + " " + FormatNumber(p->pixel.y()) + " 0\n" : " - - -\n";
    }
  }
  return text;
}

bool WriteCornersVnl(const std::string& path, const Board& board, const std::vector<ImageDetection>& images,
                     std::string* error) {
  return WriteFileAtomically(path, FormatCornersVnl(board, images), error);
}

bool ParseCornersVnl(const std::string& text, const Board& board, std::vector<ImageDetection>* images,
                     std::string* error) {
  struct Rows {
    std::vector<std::pair<int, DetectedPoint>> rows;  // line number, point (id = row index)
    std::vector<bool> seen;
  };
  std::vector<std::string> order;
  std::map<std::string, Rows> by_name;
  std::istringstream lines(text);
  std::string line;
  int line_number = 0;
  while (std::getline(lines, line)) {
    ++line_number;
    if (line.empty() || line[0] == '#') continue;
    std::istringstream fields(line);
    std::string name, x, y, level, extra;
    if (!(fields >> name >> x >> y >> level) || (fields >> extra)) {
      *error = "line " + std::to_string(line_number) + ": expected 'filename x y level', got '" + line + "'";
      return false;
    }
    double u = 0, v = 0, l = 0;
    bool has_u, has_v, has_l;
    if (!ParseField(x, &u, &has_u) || !ParseField(y, &v, &has_v) || !ParseField(level, &l, &has_l)) {
      *error = "line " + std::to_string(line_number) + ": x, y and level must be numbers or '-', got '" + line + "'";
      return false;
    }
    auto [it, inserted] = by_name.try_emplace(name);
    if (inserted) order.push_back(name);
    Rows& rows = it->second;
    DetectedPoint point;
    point.point_id = static_cast<int>(rows.seen.size());
    point.pixel = Eigen::Vector2d(u, v);
    rows.seen.push_back(has_u && has_v && has_l && l >= 0);
    rows.rows.push_back({line_number, point});
  }
  images->clear();
  for (const std::string& name : order) {
    const Rows& rows = by_name[name];
    ImageDetection image;
    image.filename = name;
    const int n = static_cast<int>(rows.rows.size());
    if (n == board.NumPoints()) {
      for (int i = 0; i < n; ++i)
        if (rows.seen[i]) image.detection.points.push_back(rows.rows[i].second);
    } else if (!(n == 1 && !rows.seen[0])) {
      *error = "image '" + name + "' has " + std::to_string(n) + " rows (first at line " +
               std::to_string(rows.rows[0].first) + "), but board " + board.ToSpec() + " needs " +
               std::to_string(board.NumPoints()) + " rows, or one row 'filename - - -' where it was not found";
      return false;
    }
    images->push_back(std::move(image));
  }
  return true;
}

bool ReadCornersVnl(const std::string& path, const Board& board, std::vector<ImageDetection>* images,
                    std::string* error) {
  std::string text;
  if (!ReadFile(path, &text, error)) return false;
  if (!ParseCornersVnl(text, board, images, error)) {
    *error = path + ": " + *error;
    return false;
  }
  return true;
}

}  // namespace raycal
