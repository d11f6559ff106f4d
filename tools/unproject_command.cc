#include <cstdio>
#include <iostream>
#include <sstream>
#include <string>

#include "calib/model_io.h"
#include "calib/rig_model_io.h"
#include "tools/command.h"

namespace raycal {

int RunUnproject(int argc, char** argv) {
  auto app =
      MakeApp("unproject",
              "Reads lines 'u v' (pixels, integer values at pixel centres) on stdin and "
              "writes one line per input: 'ox oy oz dx dy dz' (ray origin in metres and unit "
              "direction, camera frame), or a line starting with 'nan' where the model has no "
              "ray or the line cannot be read. Beyond the calibrated region a model with a "
              "parametric base answers with it (docs/model-file.md, \"Reach\"); "
              "--calibrated-only answers only inside the calibrated region.");
  std::string model_path;
  bool calibrated_only = false;
  std::string camera_name;
  app->add_option("MODEL", model_path, "model file written by raycal calibrate")->required();
  app->add_flag("--calibrated-only", calibrated_only,
                "nan outside the calibrated region (only measured rays)");
  app->add_option(
      "--camera", camera_name,
      "for a rig model: the camera NAME; rays are in the rig frame (docs/model-file.md, "
      "\"Rig model\")");
  if (int code = ParseCommandLine(*app, argc, argv); code >= 0) return code;
  GenericCamera camera;
  // rig_from_camera for --camera; identity otherwise.
  Eigen::Isometry3d rig_from_camera = Eigen::Isometry3d::Identity();
  std::string error;
  if (!ReadModelCamera(model_path, camera_name, &camera, &rig_from_camera, &error))
    return Fail("unproject", error);
  std::string line;
  while (std::getline(std::cin, line)) {
    std::istringstream in(line);
    Eigen::Vector2d pixel;
    Ray ray;
    if (!(in >> pixel.x() >> pixel.y()) ||
        !camera.Unproject(pixel, &ray, calibrated_only ? Reach::kCalibrated : Reach::kExtended)) {
      std::printf("nan nan nan nan nan nan\n");
      continue;
    }
    ray.origin = rig_from_camera * ray.origin;
    ray.direction = rig_from_camera.linear() * ray.direction;
    std::printf("%.9g %.9g %.9g %.12g %.12g %.12g\n", ray.origin.x(), ray.origin.y(),
                ray.origin.z(), ray.direction.x(), ray.direction.y(), ray.direction.z());
  }
  return 0;
}

}  // namespace raycal
