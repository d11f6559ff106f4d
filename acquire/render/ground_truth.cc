#include "acquire/render/ground_truth.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <utility>
#include <vector>

#include "calib/atomic_file.h"

namespace raycal {
namespace {

using nlohmann::json;

bool ReadJson(const std::string& path, json* out, std::string* error) {
  std::string text;
  if (!ReadFile(path, &text, error)) return false;
  *out = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (out->is_discarded() || !out->is_object()) {
    *error = path + " is not a JSON object; re-render the set with `raycal render`";
    return false;
  }
  if (!out->contains("version") || (*out)["version"] != 1) {
    *error = path + " has version " +
             (out->contains("version") ? (*out)["version"].dump() : "none") +
             "; this raycal reads version 1";
    return false;
  }
  return true;
}

bool ParseFrames(const json& poses, const json& points, GroundTruth* truth) {
  const json& pose_frames = poses.at("frames");
  const json& point_frames = points.at("frames");
  if (!pose_frames.is_array() || !point_frames.is_array() ||
      pose_frames.size() != point_frames.size()) {
    return false;
  }
  for (size_t i = 0; i < pose_frames.size(); ++i) {
    GroundTruthFrame frame;
    frame.file = pose_frames[i].at("file").get<std::string>();
    if (point_frames[i].at("file").get<std::string>() != frame.file) return false;
    const json& pose = pose_frames[i].at("cam_from_board");
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c)
        frame.cam_from_board.linear()(r, c) = pose.at("rotation").at(r).at(c).get<double>();
      frame.cam_from_board.translation()[r] = pose.at("translation_m").at(r).get<double>();
    }
    for (const json& p : point_frames[i].at("points")) {
      GroundTruthPoint point;
      point.id = p.at("id").get<int>();
      point.x_in_board = {p.at("x_in_board_m").at(0).get<double>(),
                          p.at("x_in_board_m").at(1).get<double>()};
      point.visible = p.at("visible").get<bool>();
      if (point.visible)
        point.pixel = {p.at("pixel").at(0).get<double>(), p.at("pixel").at(1).get<double>()};
      if (point.id != static_cast<int>(frame.points.size())) return false;
      frame.points.push_back(point);
    }
    truth->frames.push_back(std::move(frame));
  }
  return true;
}

// The lattice maps of `board`'s point ids that a detector may have applied (see ScoreDetection).
std::vector<std::vector<int>> LatticeRelabellings(const Board& board) {
  const int cols = board.PointCols(), rows = board.PointRows();
  std::vector<std::vector<int>> maps;
  const bool by_markers = board.Spec().numbered_by_markers;
  const bool square = cols == rows && !by_markers;
  for (int map = 0; map < 8; ++map) {
    const bool flip_cols = map & 1, flip_rows = map & 2, transpose = map & 4;
    if (by_markers && map != 0) break;
    if (transpose && !square) break;
    std::vector<int> ids(board.NumPoints());
    for (int row = 0; row < rows; ++row) {
      for (int col = 0; col < cols; ++col) {
        int c = flip_cols ? cols - 1 - col : col, r = flip_rows ? rows - 1 - row : row;
        if (transpose) std::swap(c, r);
        ids[row * cols + col] = r * cols + c;
      }
    }
    maps.push_back(std::move(ids));
  }
  return maps;
}

}  // namespace

GroundTruthFrame MakeGroundTruthFrame(const AnalyticCamera& camera, const Board& board,
                                      const SyntheticView& view) {
  GroundTruthFrame frame;
  frame.file = view.matches.name;
  frame.cam_from_board = view.cam_from_board;
  for (int id = 0; id < board.NumPoints(); ++id) {
    GroundTruthPoint point;
    point.id = id;
    point.x_in_board = board.PointInBoard(id);
    point.visible =
        camera.Project(BoardPointInCam(view.cam_from_board, point.x_in_board), &point.pixel);
    if (!point.visible) point.pixel.setZero();
    frame.points.push_back(point);
  }
  return frame;
}

DetectionScore ScoreDetection(const Board& board, const GroundTruthFrame& frame,
                              const Detection& detection) {
  DetectionScore best;
  double best_squared = INFINITY;
  for (const std::vector<int>& ids : LatticeRelabellings(board)) {
    DetectionScore score;
    double squared = 0;
    for (const DetectedPoint& p : detection.points) {
      const int id =
          p.point_id >= 0 && p.point_id < static_cast<int>(ids.size()) ? ids[p.point_id] : -1;
      if (id < 0 || id >= static_cast<int>(frame.points.size()) || !frame.points[id].visible) {
        ++score.unseen;
        continue;
      }
      score.errors_px.push_back((p.pixel - frame.points[id].pixel).norm());
      squared += score.errors_px.back() * score.errors_px.back();
    }
    if (best_squared == INFINITY || score.unseen < best.unseen ||
        (score.unseen == best.unseen && squared < best_squared)) {
      best = std::move(score);
      best_squared = squared;
    }
  }
  return best;
}

bool ReadGroundTruth(const std::string& set_dir, GroundTruth* truth, std::string* error) {
  const std::string gt = set_dir + "/gt/";
  json camera, poses, points;
  if (!ReadJson(gt + "camera.json", &camera, error) ||
      !ReadJson(gt + "poses.json", &poses, error) ||
      !ReadJson(gt + "points.json", &points, error)) {
    return false;
  }
  *truth = GroundTruth();
  try {
    truth->camera_name = camera.at("name").get<std::string>();
    truth->width = camera.at("width").get<int>();
    truth->height = camera.at("height").get<int>();
    truth->central = camera.at("central").get<bool>();
    for (const auto& [name, value] : camera.at("parameters").items())
      truth->camera_parameters.emplace_back(name, value.get<double>());
  } catch (const json::exception& e) {
    *error = gt + "camera.json lacks a field of docs/ground-truth.md (" + e.what() + ")";
    return false;
  }
  try {
    truth->board_spec = poses.at("board").get<std::string>();
    if (points.at("board").get<std::string>() != truth->board_spec ||
        !ParseFrames(poses, points, truth)) {
      *error = gt + "poses.json and points.json disagree on the board, the frames or the point ids";
      return false;
    }
  } catch (const json::exception& e) {
    *error =
        gt + "poses.json or points.json lacks a field of docs/ground-truth.md (" + e.what() + ")";
    return false;
  }
  return true;
}

std::unique_ptr<AnalyticCamera> GroundTruthCamera(const GroundTruth& truth, std::string* error) {
  std::unique_ptr<AnalyticCamera> camera =
      MakeAnalyticCamera(truth.camera_name, truth.width, truth.height, error);
  if (camera == nullptr) return nullptr;
  const auto parameters = camera->Parameters();
  bool same = parameters.size() == truth.camera_parameters.size();
  for (const auto& [name, value] : truth.camera_parameters) {
    bool found = false;
    for (const auto& [own_name, own_value] : parameters) {
      if (own_name != name) continue;
      found = std::abs(own_value - value) <= 1e-9 * std::max(1.0, std::abs(value));
    }
    same = same && found;
  }
  if (!same) {
    *error =
        "gt/camera.json's parameters are not those of raycal's camera '" + truth.camera_name +
        "' at " + std::to_string(truth.width) + "x" + std::to_string(truth.height) +
        " (a set from another raycal version or edited by hand); re-render it with `raycal render`";
    return nullptr;
  }
  return camera;
}

}  // namespace raycal
