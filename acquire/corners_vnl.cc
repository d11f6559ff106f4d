#include "acquire/corners_vnl.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <string_view>
#include <unordered_map>

#include "calib/atomic_file.h"

namespace raycal {
namespace {

std::string FormatNumber(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.4f", value);
  return buffer;
}

// The far edge of an image side of `pixels` pixels: pixels - 0.5, with one decimal.
std::string FormatEdge(int pixels) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.1f", pixels - 0.5);
  return buffer;
}

bool IsBlank(char c) { return c == ' ' || c == '\t' || c == '\r'; }

// A line for an error message: at most 80 characters.
std::string Shorten(std::string_view line) {
  return line.size() <= 80 ? std::string(line) : std::string(line.substr(0, 80)) + "...";
}

// A number, or nullopt-like false for '-' (not seen).
bool ParseField(std::string_view field, double* value, bool* present) {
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
      text += p ? " " + FormatNumber(p->pixel.x()) + " " + FormatNumber(p->pixel.y()) + " 0\n"
                : " - - -\n";
    }
  }
  return text;
}

bool WriteCornersVnl(const std::string& path, const Board& board,
                     const std::vector<ImageDetection>& images, std::string* error) {
  return WriteFileAtomically(path, FormatCornersVnl(board, images), error);
}

bool ParseCornersVnl(const std::string& text, const Board& board, int image_width, int image_height,
                     std::vector<ImageDetection>* images, std::string* error) {
  // Per image: its detection so far (seen points only, id = row index), its row count and first
  // line; the memory is the text's names once plus the seen points, linear in the file.
  struct Image {
    ImageDetection detection;
    int first_line = 0;
    int rows = 0;
    bool first_row_seen = false;
  };
  std::vector<Image> parsed;
  std::unordered_map<std::string_view, size_t> by_name;  // views into `text`
  const std::string_view all(text);
  int line_number = 0;
  for (size_t start = 0; start < all.size();) {
    size_t end = all.find('\n', start);
    if (end == std::string_view::npos) end = all.size();
    const std::string_view line = all.substr(start, end - start);
    start = end + 1;
    ++line_number;
    std::string_view fields[5];
    int count = 0;
    for (size_t i = 0; i < line.size() && count < 5;) {
      if (IsBlank(line[i])) {
        ++i;
        continue;
      }
      size_t j = i;
      while (j < line.size() && !IsBlank(line[j])) ++j;
      fields[count++] = line.substr(i, j - i);
      i = j;
    }
    if (count == 0 || fields[0][0] == '#') continue;
    const std::string at = "line " + std::to_string(line_number) + ": ";
    if (count != 4) {
      *error = at + "expected 'filename x y level', got '" + Shorten(line) + "'";
      return false;
    }
    double u = 0, v = 0, l = 0;
    bool has_u, has_v, has_l;
    if (!ParseField(fields[1], &u, &has_u) || !ParseField(fields[2], &v, &has_v) ||
        !ParseField(fields[3], &l, &has_l)) {
      *error = at + "x, y and level must be finite numbers or '-', got '" + Shorten(line) + "'";
      return false;
    }
    const bool seen = has_u && has_v && has_l && l >= 0;
    if (seen && !PixelOnImage({u, v}, image_width, image_height)) {
      *error = at + "point (" + FormatNumber(u) + ", " + FormatNumber(v) + ") px of '" +
               std::string(fields[0]) + "' is off the " + std::to_string(image_width) + "x" +
               std::to_string(image_height) + " image (x from -0.5 to " + FormatEdge(image_width) +
               ", y from -0.5 to " + FormatEdge(image_height) + ")";
      return false;
    }
    auto [it, inserted] = by_name.try_emplace(fields[0], parsed.size());
    if (inserted) {
      parsed.emplace_back();
      parsed.back().detection.filename = std::string(fields[0]);
      parsed.back().first_line = line_number;
      parsed.back().first_row_seen = seen;
    }
    Image& image = parsed[it->second];
    if (image.rows == board.NumPoints()) {
      *error = at + "image '" + image.detection.filename + "' has more than the " +
               std::to_string(board.NumPoints()) + " rows of board " + board.ToSpec() +
               " (first at line " + std::to_string(image.first_line) + ")";
      return false;
    }
    if (seen) image.detection.detection.points.push_back({image.rows, Eigen::Vector2d(u, v)});
    ++image.rows;
  }
  images->clear();
  images->reserve(parsed.size());
  for (Image& image : parsed) {
    if (image.rows != board.NumPoints() && !(image.rows == 1 && !image.first_row_seen)) {
      *error = "image '" + image.detection.filename + "' has " + std::to_string(image.rows) +
               " rows (first at line " + std::to_string(image.first_line) + "), but board " +
               board.ToSpec() + " needs " + std::to_string(board.NumPoints()) +
               " rows, or one row 'filename - - -' where it was not found";
      return false;
    }
    images->push_back(std::move(image.detection));
  }
  return true;
}

bool ReadCornersVnl(const std::string& path, const Board& board, int image_width, int image_height,
                    std::vector<ImageDetection>* images, std::string* error) {
  std::string text;
  if (!ReadFile(path, &text, error)) return false;
  if (!ParseCornersVnl(text, board, image_width, image_height, images, error)) {
    *error = path + ": " + *error;
    return false;
  }
  return true;
}

}  // namespace raycal
