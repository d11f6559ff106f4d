// RenderCapturedSet: a rendered captured set and its ground truth (docs/ground-truth.md).
#include <bit>
#include <cmath>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>

#include "acquire/captured_set.h"
#include "acquire/render/ground_truth.h"
#include "acquire/render/renderer.h"
#include "calib/atomic_file.h"

namespace raycal {
namespace {

using nlohmann::json;

json CameraJson(const AnalyticCamera& camera) {
  json parameters = json::object();
  for (const auto& [name, value] : camera.Parameters()) parameters[name] = value;
  return {{"version", 1},
          {"name", camera.Name()},
          {"width", camera.Width()},
          {"height", camera.Height()},
          {"central", camera.IsCentral()},
          {"parameters", parameters}};
}

json PosesJson(const Board& board, const std::vector<SyntheticView>& views) {
  json frames = json::array();
  for (const SyntheticView& view : views) {
    json rotation = json::array();
    for (int r = 0; r < 3; ++r) {
      rotation.push_back({view.cam_from_board.linear()(r, 0), view.cam_from_board.linear()(r, 1),
                          view.cam_from_board.linear()(r, 2)});
    }
    const Eigen::Vector3d& t = view.cam_from_board.translation();
    frames.push_back(
        {{"file", view.matches.name},
         {"cam_from_board", {{"rotation", rotation}, {"translation_m", {t.x(), t.y(), t.z()}}}}});
  }
  return {{"version", 1}, {"board", board.ToSpec()}, {"frames", frames}};
}

json PointsJson(const AnalyticCamera& camera, const Board& board,
                const std::vector<SyntheticView>& views) {
  json frames = json::array();
  for (const SyntheticView& view : views) {
    json points = json::array();
    for (const GroundTruthPoint& point : MakeGroundTruthFrame(camera, board, view).points) {
      points.push_back(
          {{"id", point.id},
           {"x_in_board_m", {point.x_in_board.x(), point.x_in_board.y()}},
           {"visible", point.visible},
           {"pixel", point.visible ? json{point.pixel.x(), point.pixel.y()} : json(nullptr)}});
    }
    frames.push_back({{"file", view.matches.name}, {"points", points}});
  }
  return {{"version", 1}, {"board", board.ToSpec()}, {"frames", frames}};
}

// The ray of every pixel centre: H x W x 6 (origin xyz metres, unit direction), NaN where none.
std::string RaysNpy(const AnalyticCamera& camera) {
  const size_t w = camera.Width(), h = camera.Height();
  std::vector<double> values(h * w * 6, std::numeric_limits<double>::quiet_NaN());
  for (size_t v = 0; v < h; ++v) {
    for (size_t u = 0; u < w; ++u) {
      Ray ray;
      if (!camera.Unproject(Eigen::Vector2d(u, v), &ray)) continue;
      double* out = &values[(v * w + u) * 6];
      for (int i = 0; i < 3; ++i) out[i] = ray.origin[i], out[3 + i] = ray.direction[i];
    }
  }
  return NpyFloat64(values, {h, w, 6});
}

}  // namespace

std::string NpyFloat64(const std::vector<double>& values, const std::vector<size_t>& shape) {
  static_assert(std::endian::native == std::endian::little, "rays.npy is written little-endian");
  std::string dims;  // Python tuple syntax: "3," for one axis, "2, 3" otherwise
  for (size_t i = 0; i < shape.size(); ++i) dims += (i > 0 ? ", " : "") + std::to_string(shape[i]);
  if (shape.size() == 1) dims += ",";
  std::string header = "{'descr': '<f8', 'fortran_order': False, 'shape': (" + dims + "), }";
  // Magic (6) + version (2) + header length (2) + header + '\n', padded to a multiple of 64.
  const size_t unpadded = 10 + header.size() + 1;
  header.append((64 - unpadded % 64) % 64, ' ');
  header += '\n';
  std::string out("\x93NUMPY\x01\x00", 8);
  out += static_cast<char>(header.size() & 0xff);
  out += static_cast<char>(header.size() >> 8);
  out += header;
  out.append(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(double));
  return out;
}

bool RenderCapturedSet(const AnalyticCamera& camera, const Board& board,
                       const std::vector<SyntheticView>& views, const RenderSetOptions& options,
                       const std::string& dir, std::string* error) {
  const std::unique_ptr<BoardRenderer> renderer =
      BoardRenderer::Create(camera, board, options.render, error);
  if (renderer == nullptr) return false;
  SourceInfo source;
  source.driver = "render";
  source.device_id = camera.Name();
  source.uri = "render:" + camera.Name() + "?seed=" + std::to_string(options.render.seed);
  source.width = camera.Width();
  source.height = camera.Height();
  source.pixel_format = "Mono8";
  const std::unique_ptr<CapturedSetWriter> writer =
      CapturedSetWriter::Create(dir, source, board.ToSpec(), error);
  if (writer == nullptr) return false;

  const std::string gt = dir + "/gt";
  std::error_code ec;
  if (std::filesystem::create_directories(gt, ec); ec) {
    *error = "cannot create the ground-truth folder '" + gt + "': " + ec.message();
    return false;
  }
  if (!WriteFileAtomically(gt + "/camera.json", CameraJson(camera).dump(2) + "\n", error) ||
      !WriteFileAtomically(gt + "/poses.json", PosesJson(board, views).dump(2) + "\n", error) ||
      !WriteFileAtomically(gt + "/points.json", PointsJson(camera, board, views).dump(1) + "\n",
                           error)) {
    return false;
  }
  if (options.write_rays) {
    if (!WriteFileAtomically(gt + "/rays.npy", RaysNpy(camera), error)) return false;
  } else if (!RemoveFileDurably(gt + "/rays.npy", error)) {
    return false;
  }

  for (size_t i = 0; i < views.size(); ++i) {
    FrameRecord record;
    record.timestamp_ns = static_cast<int64_t>(i) * 100'000'000;  // a synthetic 10 Hz
    record.accept_reason = "rendered";
    if (!writer->AddFrame(renderer->Render(views[i].cam_from_board, static_cast<int>(i)),
                          std::move(record), error)) {
      return false;
    }
    if (writer->set().frames.back().file != views[i].matches.name) {
      *error = "the captured set named frame " + std::to_string(i) + " '" +
               writer->set().frames.back().file + "', the ground truth calls it '" +
               views[i].matches.name + "'";
      return false;
    }
    if (options.progress) options.progress(static_cast<int>(i) + 1, static_cast<int>(views.size()));
  }
  return true;
}

}  // namespace raycal
