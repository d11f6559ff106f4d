// `raycal undistort`: images of a virtual camera at a central model's centre (docs/undistort.md).
//
// Frames: the model's camera frame (calib/generic_camera.h) and the virtual camera's, whose z axis
// is the viewing direction, x the model's x made orthogonal to it, y = z x x; model_from_virtual
// turns virtual-frame directions into the model's frame. Pixels have integer values at pixel
// centres in both images (OpenCV).
#include <Eigen/Geometry>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <string>
#include <vector>

#include "acquire/calibration_job.h"
#include "calib/atomic_file.h"
#include "calib/model_io.h"
#include "tools/command.h"

namespace raycal {
namespace {

namespace fs = std::filesystem;

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
// The value of a map where the model has no pixel: outside the image, so cv::remap with
// BORDER_CONSTANT gives black there.
constexpr float kNoPixel = -1.0f;

enum class Projection { kPinhole, kEquirect, kCylindrical, kCubemap };

const char* ProjectionName(Projection projection) {
  switch (projection) {
    case Projection::kPinhole:
      return "pinhole";
    case Projection::kEquirect:
      return "equirect";
    case Projection::kCylindrical:
      return "cylindrical";
    case Projection::kCubemap:
      return "cubemap";
  }
  return "pinhole";
}

// The cube map's faces, left to right in the output strip, in the virtual frame: the face's
// forward, right and down axes (each r x d = f, so no face is mirrored).
struct CubeFace {
  const char* name;
  Eigen::Vector3d forward, right, down;
};
const CubeFace kCubeFaces[6] = {
    {"front (+z)", Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY()},
    {"right (+x)", Eigen::Vector3d::UnitX(), -Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitY()},
    {"back (-z)", -Eigen::Vector3d::UnitZ(), -Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY()},
    {"left (-x)", -Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitY()},
    {"up (-y)", -Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitZ()},
    {"down (+y)", Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitX(), -Eigen::Vector3d::UnitZ()},
};

// The virtual camera: its image size (pixels), projection, horizontal field of view (radians) and
// model_from_virtual.
struct VirtualCamera {
  int width = 0;
  int height = 0;
  Projection projection = Projection::kPinhole;
  double fov_rad = 0.0;
  Eigen::Matrix3d model_from_virtual = Eigen::Matrix3d::Identity();
  // Non-central models: the distance (metres, from the model's origin) of the scene point each
  // pixel shows along its direction; 0 for a central model, where only directions matter.
  double depth_m = 0.0;

  double cx() const { return (width - 1) / 2.0; }
  double cy() const { return (height - 1) / 2.0; }
  // Pinhole: focal length in pixels, the horizontal field of view over the image's W pixels.
  double focal_px() const { return 0.5 * width / std::tan(0.5 * fov_rad); }
  // Equirect and cylindrical: radians of longitude per pixel (equirect: of latitude too).
  double step_rad() const { return fov_rad / width; }
  // Cubemap: the side of a face, pixels (the strip is 6 faces wide).
  int face_px() const { return height; }

  // The direction (virtual camera frame; unit, but for the cube map) of `pixel`.
  Eigen::Vector3d Direction(double u, double v) const {
    switch (projection) {
      case Projection::kPinhole:
        return Eigen::Vector3d((u - cx()) / focal_px(), (v - cy()) / focal_px(), 1.0).normalized();
      case Projection::kEquirect: {
        const double longitude = (u - cx()) * step_rad();
        const double latitude = (v - cy()) * step_rad();
        return Eigen::Vector3d(std::sin(longitude) * std::cos(latitude), std::sin(latitude),
                               std::cos(longitude) * std::cos(latitude));
      }
      case Projection::kCylindrical: {
        // A unit cylinder about y, unrolled: longitude along u, height (v - cy) * step along v.
        const double longitude = (u - cx()) * step_rad();
        return Eigen::Vector3d(std::sin(longitude), (v - cy()) * step_rad(), std::cos(longitude))
            .normalized();
      }
      case Projection::kCubemap: {
        const int face = std::clamp(static_cast<int>(u) / face_px(), 0, 5);
        const double half = 0.5 * face_px();
        const double x = (u - face * face_px() - (face_px() - 1) / 2.0) / half;
        const double y = (v - (face_px() - 1) / 2.0) / half;
        const CubeFace& f = kCubeFaces[face];
        return (f.forward + x * f.right + y * f.down).normalized();
      }
    }
    return Eigen::Vector3d::UnitZ();
  }
};

// model_from_virtual for a viewing direction (unit, model frame): x is the model's x made
// orthogonal to it, or where the direction is along the model's x, x = y' x z with y' the model's
// y made orthogonal to it.
Eigen::Matrix3d ModelFromVirtual(const Eigen::Vector3d& z) {
  Eigen::Vector3d x = Eigen::Vector3d::UnitX() - z.x() * z;
  if (x.norm() < 1e-6) {
    const Eigen::Vector3d y = (Eigen::Vector3d::UnitY() - z.y() * z).normalized();
    x = y.cross(z);
  }
  x.normalize();
  Eigen::Matrix3d r;
  r.col(0) = x;
  r.col(1) = z.cross(x);
  r.col(2) = z;
  return r;
}

bool ParseDirection(const std::string& text, Eigen::Vector3d* direction, std::string* error) {
  double x, y, z;
  char tail;
  if (std::sscanf(text.c_str(), "%lf,%lf,%lf%c", &x, &y, &z, &tail) != 3 ||
      !Eigen::Vector3d(x, y, z).allFinite() || !(Eigen::Vector3d(x, y, z).norm() > 0.0)) {
    *error = "--direction '" + text +
             "' is not X,Y,Z (a non-zero vector in the model's camera frame, e.g. 0,0,1)";
    return false;
  }
  *direction = Eigen::Vector3d(x, y, z).normalized();
  return true;
}

// The model with one calibrated ray per block of kStartBlockPx x kStartBlockPx pixels (the first
// in the model's order). GenericCamera::Project starts its search at the calibrated ray closest to
// the point, found by a scan over all rays; from the closest of these fewer rays it converges to
// the same pixel (on a 640x480 model of 3936 rays: the same pixels seen, 6e-5 px apart at most)
// in a third of the time.
constexpr int kStartBlockPx = 16;
GenericCamera WithFewerStartRays(const GenericCamera& camera) {
  GenericCamera fewer = camera;
  fewer.samples.clear();
  std::set<std::pair<int, int>> blocks;
  for (const RaySample& sample : camera.samples) {
    const Eigen::Vector2d block = ((sample.pixel.array() + 0.5) / kStartBlockPx).floor();
    if (blocks.emplace(static_cast<int>(block.x()), static_cast<int>(block.y())).second) {
      fewer.samples.push_back(sample);
    }
  }
  return fewer;
}

// The maps of the virtual camera into the model's image (CV_32FC1, kNoPixel where the model has
// no pixel for the ray). Rows in parallel (cv::parallel_for_): GenericCamera::Project is const.
// Each search starts at the answer of the pixel to the left, or above at a row's start
// (ProjectOptions::start_pixel): on the benchmark's 1200x900 fisheye that took the maps from
// 11.6 s to 1.9 s (tools/undistort_command_benchmark.cc).
void BuildMaps(const GenericCamera& camera, const GenericCamera::ProjectOptions& options,
               const VirtualCamera& view, cv::Mat* map_x, cv::Mat* map_y) {
  map_x->create(view.height, view.width, CV_32FC1);
  map_y->create(view.height, view.width, CV_32FC1);
  cv::parallel_for_(cv::Range(0, view.height), [&](const cv::Range& rows) {
    GenericCamera::ProjectOptions from = options;
    for (int v = rows.start; v < rows.end; ++v) {
      float* mx = map_x->ptr<float>(v);
      float* my = map_y->ptr<float>(v);
      const float* above_x = v > rows.start ? map_x->ptr<float>(v - 1) : nullptr;
      const float* above_y = v > rows.start ? map_y->ptr<float>(v - 1) : nullptr;
      from.start_pixel = options.start_pixel;
      if (above_x != nullptr && above_x[0] != kNoPixel) from.start_pixel = {above_x[0], above_y[0]};
      for (int u = 0; u < view.width; ++u) {
        // Central: the direction (any scale); non-central: the point at depth_m along it.
        const Eigen::Vector3d x_in_model = view.model_from_virtual * view.Direction(u, v) *
                                           (view.depth_m > 0.0 ? view.depth_m : 1.0);
        Eigen::Vector2d pixel;
        if (camera.Project(x_in_model, from, &pixel)) {
          mx[u] = static_cast<float>(pixel.x());
          my[u] = static_cast<float>(pixel.y());
          from.start_pixel = pixel;
        } else {
          mx[u] = kNoPixel;
          my[u] = kNoPixel;
          from.start_pixel = options.start_pixel;
        }
      }
    }
  });
}

// The maps file (docs/undistort.md), YAML or XML by the path's extension.
bool WriteMaps(const std::string& path, const std::string& format, const VirtualCamera& view,
               const GenericCamera& camera, bool calibrated_only, const cv::Mat& map_x,
               const cv::Mat& map_y, std::string* error) {
  cv::FileStorage storage(format, cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
  storage << "projection" << ProjectionName(view.projection);
  storage << "image_width" << view.width << "image_height" << view.height;
  storage << "fov_deg" << view.fov_rad / kDeg;
  if (view.projection == Projection::kPinhole) storage << "focal_px" << view.focal_px();
  if (view.projection == Projection::kCubemap) {
    storage << "face_px" << view.face_px() << "faces"
            << "[:";
    for (const CubeFace& face : kCubeFaces) storage << face.name;
    storage << "]";
  }
  storage << "cx" << view.cx() << "cy" << view.cy();
  cv::Mat rotation(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) rotation.at<double>(r, c) = view.model_from_virtual(r, c);
  }
  storage << "model_from_virtual" << rotation;
  storage << "model_width" << camera.width << "model_height" << camera.height;
  storage << "reach" << (calibrated_only ? "calibrated" : "extended");
  if (view.depth_m > 0.0) storage << "depth_m" << view.depth_m;
  storage << "map_x" << map_x << "map_y" << map_y;
  return WriteFileAtomically(path, storage.releaseAndGetString(), error);
}

}  // namespace

int RunUndistort(int argc, char** argv) {
  auto app = MakeApp(
      "undistort",
      "Images of a virtual camera at the centre of a central model (docs/undistort.md): for each "
      "output pixel its ray is projected into the model's image (for a non-central model the "
      "point at --depth along it: an approximation, exact only for scene points at that depth), "
      "then every IMAGE is resampled "
      "(bilinear) and written as DIR/<IMAGE's stem>.png. Pixels (u, v) have integer values at "
      "pixel centres. Output pixels whose ray no model pixel sees are black. Frames: the model's "
      "camera frame (docs/calibration.md, \"Camera frame\"); the virtual camera looks along its z "
      "axis or --direction, its x axis is the model's x made orthogonal to the direction, y = z "
      "x x (down in the image). pinhole: principal point at the image centre ((W-1)/2, (H-1)/2), "
      "focal length in pixels W / (2 tan(fov/2)). equirect: longitude (right) and latitude (down) "
      "about the same axes, fov/W radians per pixel along both, so the vertical span is fov * H / "
      "W (at most 180 degrees). cylindrical: longitude (right) as equirect, and along v the "
      "height on the unit cylinder about y, (v - cy) fov/W (straight vertical lines stay "
      "straight). cubemap: six 90-degree pinhole faces side by side in a (6F)xF strip, front (+z), "
      "right (+x), back (-z), left (-x), up (-y), down (+y) of the virtual frame.");
  std::string model_path, output_dir, size_text, direction_text, maps_path;
  std::string projection_name = "pinhole";
  std::vector<std::string> images;
  double fov_deg = 0.0, depth_m = 0.0;
  bool calibrated_only = false;
  app->add_option("MODEL", model_path, "model file written by raycal calibrate")->required();
  app->add_option("IMAGE", images, "images of the model's camera, each of the model's size");
  app->add_option("-o", output_dir, "existing folder for the output images (PNG)");
  app->add_option("--size", size_text,
                  "WxH of the output images in pixels (default: the model's image size; for "
                  "cubemap W = 6 H, default 6F x F with F half the model's height)");
  app->add_option("--fov", fov_deg,
                  "horizontal field of view in degrees (default 90 for pinhole, < 180; 360 for "
                  "equirect and cylindrical, <= 360; not for cubemap, whose faces are 90)");
  app->add_option("--direction", direction_text,
                  "X,Y,Z viewing direction in the model's camera frame (any length; default "
                  "0,0,1)");
  app->add_option("--projection", projection_name,
                  "pinhole (default), equirect, cylindrical or cubemap")
      ->check(CLI::IsMember({"pinhole", "equirect", "cylindrical", "cubemap"}));
  app->add_option("--maps", maps_path,
                  "also write the maps map_x, map_y (pixels of the model's image, -1 where none; "
                  "OpenCV FileStorage, .yml, .yaml or .xml) for cv::remap");
  app->add_option("--depth", depth_m,
                  "metres; needed for a non-central model: each output pixel shows the scene "
                  "point at this distance from the model's origin along its ray (points nearer or "
                  "farther are displaced by the rays' parallax); not for central models")
      ->check(CLI::PositiveNumber);
  app->add_flag("--calibrated-only", calibrated_only,
                "use only the model's calibrated region, not its parametric extension");
  if (int code = ParseCommandLine(*app, argc, argv); code >= 0) return code;
  const auto fail = [](const std::string& message) { return Fail("undistort", message); };

  if (images.empty() && maps_path.empty()) {
    return fail("nothing to do: give images and -o DIR, or --maps FILE");
  }
  if (!images.empty() && output_dir.empty()) return fail("-o DIR is needed for the images");
  if (!output_dir.empty()) {
    std::error_code ec;
    if (!fs::is_directory(output_dir, ec)) {
      return fail("-o '" + output_dir + "' is not an existing folder; create it first");
    }
  }
  GenericCamera camera;
  std::string error;
  if (!ReadModel(model_path, &camera, nullptr, &error)) return fail(error);
  const bool central = camera.kind == CameraKind::kCentral && camera.origins.empty();
  if (!central && app->count("--depth") == 0) {
    return fail("'" + model_path + "' is a " + CameraKindName(camera.kind) +
                " model: its rays do not meet in one centre, so a view needs the distance of the "
                "scene it shows; give --depth M (metres, docs/undistort.md)");
  }
  if (central && app->count("--depth") > 0) {
    return fail("--depth is for non-central models; '" + model_path +
                "' is central, where every depth gives the same view");
  }

  VirtualCamera view;
  for (Projection p : {Projection::kPinhole, Projection::kEquirect, Projection::kCylindrical,
                       Projection::kCubemap}) {
    if (projection_name == ProjectionName(p)) view.projection = p;
  }
  view.width = camera.width;
  view.height = camera.height;
  if (view.projection == Projection::kCubemap) {
    view.height = std::max(16, camera.height / 2);
    view.width = 6 * view.height;
  }
  if (!size_text.empty() &&
      !ParseImageSize("--size", size_text, &view.width, &view.height, &error)) {
    return fail(error);
  }
  if (app->count("--fov") == 0) fov_deg = view.projection == Projection::kPinhole ? 90.0 : 360.0;
  if (view.projection == Projection::kPinhole && !(fov_deg > 0.0 && fov_deg < 180.0)) {
    return fail("--fov " + std::to_string(fov_deg) +
                ": a pinhole view's field of view is between 0 and 180 degrees (exclusive); use "
                "--projection equirect, cylindrical or cubemap for wider views");
  }
  if (view.projection == Projection::kEquirect || view.projection == Projection::kCylindrical) {
    if (!(fov_deg > 0.0 && fov_deg <= 360.0)) {
      return fail("--fov " + std::to_string(fov_deg) + ": an " + ProjectionName(view.projection) +
                  " view's horizontal span is between 0 and 360 degrees");
    }
  }
  if (view.projection == Projection::kEquirect &&
      fov_deg * view.height / view.width > 180.0 + 1e-9) {
    return fail("--fov " + std::to_string(fov_deg) + " with --size " + std::to_string(view.width) +
                "x" + std::to_string(view.height) +
                ": the vertical span fov * H / W exceeds 180 degrees; lower H or --fov");
  }
  if (view.projection == Projection::kCubemap) {
    if (app->count("--fov") > 0) {
      return fail("--fov does not apply to --projection cubemap (every face spans 90 degrees)");
    }
    if (view.width != 6 * view.height) {
      return fail("--size " + size_text +
                  ": a cube map is a strip of six square faces, W = 6 H (e.g. " +
                  std::to_string(6 * view.height) + "x" + std::to_string(view.height) + ")");
    }
    fov_deg = 90.0;
  }
  view.fov_rad = fov_deg * kDeg;
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();
  if (!direction_text.empty() && !ParseDirection(direction_text, &direction, &error)) {
    return fail(error);
  }
  view.model_from_virtual = ModelFromVirtual(direction);
  view.depth_m = central ? 0.0 : depth_m;

  // Every check before any output: the maps file, then each image (readable, the model's size,
  // 8 or 16 bits) and its output file, which must not be an input nor a second output.
  std::vector<std::string> inputs = images;
  inputs.push_back(model_path);
  std::string maps_format;
  std::string maps_resolved;
  if (!maps_path.empty()) {
    const std::string extension = fs::path(maps_path).extension().string();
    if (extension == ".yml" || extension == ".yaml") {
      maps_format = ".yml";
    } else if (extension == ".xml") {
      maps_format = ".xml";
    } else {
      return fail("--maps '" + maps_path + "': the name must end in .yml, .yaml or .xml");
    }
    if (!CheckOutputPath("--maps", maps_path, false, inputs, &maps_resolved, &error)) {
      return fail(error);
    }
  }
  std::vector<std::string> outputs;
  std::map<std::string, std::string> input_of_output;
  for (const std::string& image_path : images) {
    const cv::Mat image = cv::imread(image_path, cv::IMREAD_UNCHANGED);
    if (image.empty()) return fail("cannot read the image '" + image_path + "'");
    if (image.cols != camera.width || image.rows != camera.height) {
      return fail("the image '" + image_path + "' is " + std::to_string(image.cols) + "x" +
                  std::to_string(image.rows) + " pixels, the model's images " +
                  std::to_string(camera.width) + "x" + std::to_string(camera.height));
    }
    if (image.depth() != CV_8U && image.depth() != CV_16U) {
      return fail("the image '" + image_path +
                  "' is neither 8 nor 16 bits per channel; PNG output holds only those");
    }
    const std::string output =
        (fs::path(output_dir) / fs::path(image_path).stem()).string() + ".png";
    std::string resolved;
    if (!CheckOutputPath("-o", output, false, inputs, &resolved, &error)) return fail(error);
    if (!input_of_output.emplace(resolved, image_path).second) {
      return fail("the images '" + input_of_output[resolved] + "' and '" + image_path +
                  "' would both be written to '" + resolved + "'; rename one");
    }
    outputs.push_back(resolved);
  }

  GenericCamera::ProjectOptions options;
  options.reach = calibrated_only ? Reach::kCalibrated : Reach::kExtended;
  const auto start = std::chrono::steady_clock::now();
  cv::Mat map_x, map_y;
  BuildMaps(WithFewerStartRays(camera), options, view, &map_x, &map_y);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const int seen = cv::countNonZero(map_x != kNoPixel);
  std::fprintf(stderr, "raycal undistort: maps %dx%d built in %.2f s, %.1f%% of the pixels seen\n",
               view.width, view.height, seconds, 100.0 * seen / (view.width * view.height));
  if (!maps_path.empty()) {
    if (!WriteMaps(maps_resolved, maps_format, view, camera, calibrated_only, map_x, map_y,
                   &error)) {
      return fail(error);
    }
    std::fprintf(stderr, "raycal undistort: wrote %s\n", maps_resolved.c_str());
  }
  for (size_t i = 0; i < images.size(); ++i) {
    const cv::Mat image = cv::imread(images[i], cv::IMREAD_UNCHANGED);
    if (image.cols != camera.width || image.rows != camera.height) {
      return fail("the image '" + images[i] + "' changed while undistorting");
    }
    cv::Mat undistorted;
    cv::remap(image, undistorted, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT,
              cv::Scalar::all(0));
    std::vector<uchar> png;
    if (!cv::imencode(".png", undistorted, png)) {
      return fail("cannot encode '" + outputs[i] + "' as PNG");
    }
    if (!WriteFileAtomically(
            outputs[i], std::string_view(reinterpret_cast<const char*>(png.data()), png.size()),
            &error)) {
      return fail(error);
    }
    std::fprintf(stderr, "raycal undistort: [%zu/%zu] %s -> %s\n", i + 1, images.size(),
                 images[i].c_str(), outputs[i].c_str());
  }
  return 0;
}

}  // namespace raycal
