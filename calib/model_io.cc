#include "calib/model_io.h"

#include <cmath>

#include <nlohmann/json.hpp>

#include "calib/atomic_file.h"

namespace raycal {

namespace {

using nlohmann::json;

json Matrix(int rows, int cols, const char* dt, json data) {
  return json{{"type_id", "opencv-matrix"}, {"rows", rows}, {"cols", cols}, {"dt", dt},
              {"data", std::move(data)}};
}

json SplineControl(const PixelSpline& spline) {
  json data = json::array();
  for (const Eigen::Vector3d& c : spline.control) {
    for (int k = 0; k < 3; ++k) data.push_back(c[k]);
  }
  return Matrix(static_cast<int>(spline.control.size()), 3, "d", std::move(data));
}

// NaN has no JSON spelling: such values are left out (docs/model-file.md).
void PutFinite(json& object, const char* key, double value) {
  if (std::isfinite(value)) object[key] = value;
}

json StatisticsToJson(const CalibrationStatistics& s) {
  json out{{"num_images", s.num_images},
           {"num_images_used", s.num_images_used},
           {"num_rays", s.num_rays},
           {"num_points", s.num_points},
           {"scene_size_m", s.scene_size_m},
           {"rms_distance_mm", 1e3 * s.rms_distance_m},
           {"rms_distance_percent_of_scene", s.RmsDistancePercent()},
           {"rms_angle_mrad", 1e3 * s.rms_angle_rad},
           {"num_outliers", s.num_outliers},
           {"calibrated_fraction", s.calibrated_fraction},
           {"knot_spacing_px", s.knot_spacing_px},
           {"curvature_penalty", s.curvature_penalty},
           {"lifting_xi", s.lifting_xi},
           {"validation_rms_mrad", 1e3 * s.validation_rms_rad},
           {"pose_anchor", s.pose_anchor},
           {"num_held_out", s.num_held_out}};
  PutFinite(out, "anchor_rms_px", s.anchor_rms_px);
  PutFinite(out, "rms_reprojection_px", s.rms_reprojection_px);
  PutFinite(out, "held_out_rms_px", s.held_out_rms_px);
  json images = json::array();
  for (const ImageStatistics& image : s.images) {
    json entry{{"name", image.name},
               {"role", image.role},
               {"reason", image.reason},
               {"num_points", image.num_points},
               {"rms_distance_mm", 1e3 * image.rms_distance_m},
               {"rms_angle_mrad", 1e3 * image.rms_angle_rad},
               {"num_not_projected", image.num_not_projected}};
    PutFinite(entry, "rms_reprojection_px", image.rms_reprojection_px);
    images.push_back(std::move(entry));
  }
  out["images"] = std::move(images);
  return out;
}

// Reads an opencv-matrix node with `cols` columns into a row-major vector.
bool ReadMatrix(const json& node, const char* what, int cols, std::vector<double>* data, int* rows,
                std::string* error) {
  if (!node.is_object() || node.value("type_id", "") != "opencv-matrix" ||
      !node.contains("rows") || !node.contains("cols") || !node.contains("data") ||
      !node["data"].is_array()) {
    *error = std::string("its ") + what + " is not an opencv-matrix";
    return false;
  }
  *rows = node["rows"].get<int>();
  if (node["cols"].get<int>() != cols || *rows < 0 ||
      node["data"].size() != static_cast<size_t>(*rows) * cols) {
    *error = std::string("its ") + what + " matrix has the wrong shape";
    return false;
  }
  data->clear();
  for (const json& v : node["data"]) data->push_back(v.get<double>());
  return true;
}

bool ReadSpline(const json& interpolant, const char* key, int control_cols, int control_rows,
                double spacing, PixelSpline* spline, std::string* error) {
  std::vector<double> data;
  int rows = 0;
  if (!ReadMatrix(interpolant[key], key, 3, &data, &rows, error)) return false;
  if (rows != control_cols * control_rows) {
    *error = std::string("its interpolant's ") + key + " do not match control_cols x control_rows";
    return false;
  }
  spline->knot_spacing_px = spacing;
  spline->cols = control_cols;
  spline->rows = control_rows;
  spline->control.resize(rows);
  for (int i = 0; i < rows; ++i) spline->control[i] = {data[3 * i], data[3 * i + 1], data[3 * i + 2]};
  return true;
}

}  // namespace

std::string ModelToJson(const GenericCamera& camera, const CalibrationStatistics& statistics,
                        const ModelProvenance& provenance) {
  json rays = json::array();
  for (const RaySample& s : camera.samples) {
    for (double v : {s.pixel.x(), s.pixel.y(), s.ray.origin.x(), s.ray.origin.y(), s.ray.origin.z(),
                     s.ray.direction.x(), s.ray.direction.y(), s.ray.direction.z(),
                     static_cast<double>(s.num_points)}) {
      rays.push_back(v);
    }
  }
  json cells = json::array();
  for (uint8_t c : camera.mask.cells) cells.push_back(static_cast<int>(c));
  json interpolant{{"type", "uniform-bicubic-bspline"},
                   {"knot_spacing_px", camera.directions.knot_spacing_px},
                   {"curvature_penalty", camera.curvature_penalty},
                   {"control_cols", camera.directions.cols},
                   {"control_rows", camera.directions.rows},
                   {"directions", SplineControl(camera.directions)}};
  if (!camera.origins.empty()) interpolant["origins"] = SplineControl(camera.origins);
  json root{
      {"format", "raycal-model"},
      {"version", kModelFileVersion},
      {"image_width", camera.width},
      {"image_height", camera.height},
      {"kind", CameraKindName(camera.kind)},
      {"rays", Matrix(static_cast<int>(camera.samples.size()), 9, "d", std::move(rays))},
      {"validity_mask",
       {{"cell_px", camera.mask.cell_px},
        {"cells", Matrix(camera.mask.rows, camera.mask.cols, "u", std::move(cells))}}},
      {"interpolant", std::move(interpolant)},
      {"statistics", StatisticsToJson(statistics)},
      {"calibrated_from",
       {{"set", provenance.set_dir},
        {"board", provenance.board_spec},
        {"images", provenance.images},
        {"raycal_version", provenance.raycal_version}}}};
  return root.dump(1) + "\n";
}

bool WriteModel(const std::string& path, const GenericCamera& camera,
                const CalibrationStatistics& statistics, const ModelProvenance& provenance,
                std::string* error) {
  std::string invalid;
  if (!camera.IsValid(&invalid)) {
    *error = "refusing to write an invalid model to " + path + ": " + invalid;
    return false;
  }
  return WriteFileAtomically(path, ModelToJson(camera, statistics, provenance), error);
}

bool ModelFromJson(const std::string& text, GenericCamera* camera, ModelProvenance* provenance,
                   std::string* error) {
  const json root = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (root.is_discarded() || !root.is_object()) {
    *error = "it is not JSON";
    return false;
  }
  if (root.value("format", "") != "raycal-model") {
    *error = "it is not a raycal model (no \"format\": \"raycal-model\")";
    return false;
  }
  try {
    const int version = root.at("version").get<int>();
    if (version > kModelFileVersion || version < 1) {
      *error = "it has model format version " + std::to_string(version) + ", this raycal reads up to " +
               std::to_string(kModelFileVersion);
      return false;
    }
    GenericCamera out;
    out.width = root.at("image_width").get<int>();
    out.height = root.at("image_height").get<int>();
    if (!ParseCameraKind(root.at("kind").get<std::string>(), &out.kind)) {
      *error = "its kind is not central, axial or noncentral";
      return false;
    }
    std::vector<double> data;
    int rows = 0;
    if (!ReadMatrix(root.at("rays"), "rays", 9, &data, &rows, error)) return false;
    for (int i = 0; i < rows; ++i) {
      const double* r = &data[9 * i];
      RaySample s;
      s.pixel = {r[0], r[1]};
      s.ray.origin = {r[2], r[3], r[4]};
      s.ray.direction = Eigen::Vector3d(r[5], r[6], r[7]).normalized();
      s.num_points = static_cast<int>(r[8]);
      out.samples.push_back(s);
    }
    const json& mask = root.at("validity_mask");
    out.mask.cell_px = mask.at("cell_px").get<int>();
    const json& cells = mask.at("cells");
    out.mask.cols = cells.at("cols").get<int>();
    if (!ReadMatrix(cells, "validity mask", out.mask.cols, &data, &rows, error)) return false;
    out.mask.rows = rows;
    for (double v : data) out.mask.cells.push_back(v != 0.0);
    const json& interpolant = root.at("interpolant");
    if (interpolant.at("type").get<std::string>() != "uniform-bicubic-bspline") {
      *error = "its interpolant type is unknown";
      return false;
    }
    const int control_cols = interpolant.at("control_cols").get<int>();
    const int control_rows = interpolant.at("control_rows").get<int>();
    const double spacing = interpolant.at("knot_spacing_px").get<double>();
    out.curvature_penalty = interpolant.at("curvature_penalty").get<double>();
    if (!ReadSpline(interpolant, "directions", control_cols, control_rows, spacing, &out.directions,
                    error)) {
      return false;
    }
    if (interpolant.contains("origins") &&
        !ReadSpline(interpolant, "origins", control_cols, control_rows, spacing, &out.origins,
                    error)) {
      return false;
    }
    if (!out.IsValid(error)) return false;
    if (provenance != nullptr) {
      const json& from = root.at("calibrated_from");
      provenance->set_dir = from.value("set", "");
      provenance->board_spec = from.value("board", "");
      provenance->images = from.value("images", std::vector<std::string>{});
      provenance->raycal_version = from.value("raycal_version", "");
    }
    *camera = std::move(out);
  } catch (const json::exception& e) {
    *error = std::string("a field is missing or has the wrong type (") + e.what() + ")";
    return false;
  }
  return true;
}

bool ReadModel(const std::string& path, GenericCamera* camera, ModelProvenance* provenance,
               std::string* error) {
  std::string text;
  if (!ReadFile(path, &text, error)) return false;
  if (!ModelFromJson(text, camera, provenance, error)) {
    *error = "model file " + path + " cannot be used: " + *error;
    return false;
  }
  return true;
}

}  // namespace raycal
