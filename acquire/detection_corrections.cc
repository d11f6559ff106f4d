#include "acquire/detection_corrections.h"

#include <algorithm>
#include <charconv>
#include <limits>
#include <nlohmann/json.hpp>
#include <system_error>

#include "calib/atomic_file.h"
#include "calib/json_input.h"

namespace raycal {

bool ParseDetectionCorrections(const std::string& text, DetectionCorrections* corrections,
                               std::string* error) {
  JsonInput in("", error);
  nlohmann::json root;
  if (!in.Parse(text, &root)) return false;
  if (!root.is_object())
    return in.Fail("the document", "is " + JsonInput::Show(root) + ", expected an object");
  int version = 0;
  if (!in.Int(root, "", "version", 0, std::numeric_limits<int>::max(), &version)) return false;
  if (version != kCorrectionsVersion) {
    return in.Fail("version", "is " + std::to_string(version) + ", this raycal reads version " +
                                  std::to_string(kCorrectionsVersion));
  }
  DetectionCorrections result;
  const auto images = root.find("images");
  if (images == root.end()) {
    *corrections = std::move(result);
    return true;
  }
  if (!images->is_object())
    return in.Fail("images", "is " + JsonInput::Show(*images) +
                                 ", expected an object mapping image names to corrections");
  constexpr int kMaxId = std::numeric_limits<int>::max();
  for (const auto& [name, entry] : images->items()) {
    const std::string where = JsonInput::Path("images", name);
    if (!entry.is_object())
      return in.Fail(where, "is " + JsonInput::Show(entry) + ", expected an object");
    ImageCorrection correction;
    for (const auto& [key, value] : entry.items()) {
      const std::string field = JsonInput::Path(where, key);
      if (key == "reject") {
        if (!in.ToBool(value, field, &correction.reject)) return false;
      } else if (key == "drop") {
        if (!value.is_array())
          return in.Fail(field,
                         "is " + JsonInput::Show(value) + ", expected an array of point ids");
        correction.drop.resize(value.size());
        for (size_t i = 0; i < value.size(); ++i)
          if (!in.ToInt(value[i], JsonInput::Path(field, i), 0, kMaxId, &correction.drop[i]))
            return false;
      } else if (key == "move") {
        if (!value.is_object())
          return in.Fail(field, "is " + JsonInput::Show(value) + ", expected {\"id\": [u, v]}");
        for (const auto& [id_text, pixel] : value.items()) {
          const std::string at = JsonInput::Path(field, id_text);
          int id = -1;
          const char* last = id_text.data() + id_text.size();
          const auto [end, ec] = std::from_chars(id_text.data(), last, id);
          if (id_text.empty() || ec != std::errc() || end != last || id < 0)
            return in.Fail(at, "has key '" + id_text + "', expected a point id (0, 1, ...)");
          Eigen::Vector2d uv;
          if (!pixel.is_array() || pixel.size() != 2)
            return in.Fail(at, "is " + JsonInput::Show(pixel) + ", expected [u, v] in pixels");
          if (!in.ToNumber(pixel[0], at + "[0] (u, pixels)", &uv.x()) ||
              !in.ToNumber(pixel[1], at + "[1] (v, pixels)", &uv.y())) {
            return false;
          }
          correction.move[id] = uv;
        }
      } else {
        return in.Fail(field,
                       "is not a correction (expected \"reject\": bool, \"drop\": [ids], \"move\": "
                       "{\"id\": [u, v]})");
      }
    }
    result.images[name] = std::move(correction);
  }
  *corrections = std::move(result);
  return true;
}

bool ReadDetectionCorrections(const std::string& path, DetectionCorrections* corrections,
                              std::string* error) {
  std::string text;
  if (!ReadFile(path, &text, error, kMaxCorrectionsFileBytes)) return false;
  if (!ParseDetectionCorrections(text, corrections, error)) {
    *error = "corrections file '" + path + "': " + *error;
    return false;
  }
  return true;
}

bool ApplyDetectionCorrections(const DetectionCorrections& corrections, const Board& board,
                               const std::string& name, int image_width, int image_height,
                               Detection* detection, std::string* error) {
  const auto it = corrections.images.find(name);
  if (it == corrections.images.end()) return true;
  const ImageCorrection& correction = it->second;
  auto check = [&](int id) {
    if (id >= 0 && id < board.NumPoints()) return true;
    *error = "the correction of image '" + name + "' names point " + std::to_string(id) +
             ", but board " + board.ToSpec() + " has points 0 to " +
             std::to_string(board.NumPoints() - 1);
    return false;
  };
  for (int id : correction.drop)
    if (!check(id)) return false;
  for (const auto& [id, pixel] : correction.move) {
    if (!check(id)) return false;
    if (!PixelOnImage(pixel, image_width, image_height)) {
      *error = "the correction of image '" + name + "' moves point " + std::to_string(id) +
               " to (" + std::to_string(pixel.x()) + ", " + std::to_string(pixel.y()) +
               ") px, off the " + std::to_string(image_width) + "x" + std::to_string(image_height) +
               " image";
      return false;
    }
  }
  if (correction.reject) {
    detection->points.clear();
    return true;
  }
  auto& points = detection->points;
  points.erase(std::remove_if(points.begin(), points.end(),
                              [&](const DetectedPoint& p) {
                                return std::count(correction.drop.begin(), correction.drop.end(),
                                                  p.point_id) > 0 ||
                                       correction.move.count(p.point_id) > 0;
                              }),
               points.end());
  for (const auto& [id, pixel] : correction.move) points.push_back({id, pixel});
  std::sort(points.begin(), points.end(),
            [](const DetectedPoint& a, const DetectedPoint& b) { return a.point_id < b.point_id; });
  return true;
}

}  // namespace raycal
