#include "acquire/detection_corrections.h"

#include <algorithm>

#include <nlohmann/json.hpp>

#include "calib/atomic_file.h"

namespace raycal {

bool ParseDetectionCorrections(const std::string& text, DetectionCorrections* corrections, std::string* error) {
  const nlohmann::json json = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (json.is_discarded() || !json.is_object()) {
    *error = "the corrections file is not a JSON object";
    return false;
  }
  if (!json.contains("version") || json["version"] != kCorrectionsVersion) {
    *error = "the corrections file needs \"version\": " + std::to_string(kCorrectionsVersion);
    return false;
  }
  DetectionCorrections result;
  const nlohmann::json images = json.value("images", nlohmann::json::object());
  if (!images.is_object()) {
    *error = "\"images\" must be an object mapping image names to corrections";
    return false;
  }
  for (const auto& [name, entry] : images.items()) {
    const std::string where = "correction of image '" + name + "'";
    if (!entry.is_object()) {
      *error = where + " must be an object";
      return false;
    }
    ImageCorrection correction;
    for (const auto& [key, value] : entry.items()) {
      if (key == "reject" && value.is_boolean()) {
        correction.reject = value.get<bool>();
      } else if (key == "drop" && value.is_array() &&
                 std::all_of(value.begin(), value.end(), [](const auto& v) { return v.is_number_integer(); })) {
        correction.drop = value.get<std::vector<int>>();
      } else if (key == "move" && value.is_object()) {
        for (const auto& [id_text, pixel] : value.items()) {
          int id;
          try {
            size_t used;
            id = std::stoi(id_text, &used);
            if (used != id_text.size()) throw std::invalid_argument(id_text);
          } catch (const std::exception&) {
            *error = where + ": \"move\" keys must be point ids, got '" + id_text + "'";
            return false;
          }
          if (!pixel.is_array() || pixel.size() != 2 || !pixel[0].is_number() || !pixel[1].is_number()) {
            *error = where + ": \"move\" of point " + id_text + " must be [u, v] in pixels";
            return false;
          }
          correction.move[id] = Eigen::Vector2d(pixel[0].get<double>(), pixel[1].get<double>());
        }
      } else {
        *error = where + ": unknown or malformed field \"" + key +
                 "\" (expected \"reject\": bool, \"drop\": [ids], \"move\": {\"id\": [u, v]})";
        return false;
      }
    }
    result.images[name] = std::move(correction);
  }
  *corrections = std::move(result);
  return true;
}

bool ReadDetectionCorrections(const std::string& path, DetectionCorrections* corrections, std::string* error) {
  std::string text;
  if (!ReadFile(path, &text, error)) return false;
  if (!ParseDetectionCorrections(text, corrections, error)) {
    *error = path + ": " + *error;
    return false;
  }
  return true;
}

bool ApplyDetectionCorrections(const DetectionCorrections& corrections, const Board& board, const std::string& name,
                               Detection* detection, std::string* error) {
  const auto it = corrections.images.find(name);
  if (it == corrections.images.end()) return true;
  const ImageCorrection& correction = it->second;
  auto check = [&](int id) {
    if (id >= 0 && id < board.NumPoints()) return true;
    *error = "the correction of image '" + name + "' names point " + std::to_string(id) + ", but board " +
             board.ToSpec() + " has points 0 to " + std::to_string(board.NumPoints() - 1);
    return false;
  };
  for (int id : correction.drop)
    if (!check(id)) return false;
  for (const auto& [id, pixel] : correction.move)
    if (!check(id)) return false;
  if (correction.reject) {
    detection->points.clear();
    return true;
  }
  auto& points = detection->points;
  points.erase(std::remove_if(points.begin(), points.end(),
                              [&](const DetectedPoint& p) {
                                return std::count(correction.drop.begin(), correction.drop.end(), p.point_id) > 0 ||
                                       correction.move.count(p.point_id) > 0;
                              }),
               points.end());
  for (const auto& [id, pixel] : correction.move) points.push_back({id, pixel});
  std::sort(points.begin(), points.end(), [](const DetectedPoint& a, const DetectedPoint& b) { return a.point_id < b.point_id; });
  return true;
}

}  // namespace raycal
