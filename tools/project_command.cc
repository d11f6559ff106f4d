#include <cstdio>
#include <iostream>
#include <sstream>
#include <string>

#include "calib/model_io.h"
#include "calib/rig_model_io.h"
#include "tools/command.h"

namespace raycal {

int RunProject(int argc, char** argv) {
  auto app =
      MakeApp("project",
              "Reads lines 'x y z' (metres, camera frame) on stdin and writes one line per "
              "input: 'u v' (pixels, integer values at pixel centres), or 'nan nan' where no "
              "pixel of the model sees the point or the line cannot be read. Beyond the "
              "calibrated region a model with a parametric base answers with it "
              "(docs/model-file.md, \"Reach\"); --calibrated-only answers only inside the "
              "calibrated region.");
  std::string model_path;
  bool calibrated_only = false;
  std::string camera_name;
  app->add_option("MODEL", model_path, "model file written by raycal calibrate")->required();
  app->add_flag("--calibrated-only", calibrated_only,
                "nan where the pixel would be outside the calibrated region");
  app->add_option(
      "--camera", camera_name,
      "for a rig model: the camera NAME; points are in the rig frame (docs/model-file.md, "
      "\"Rig model\")");
  if (int code = ParseCommandLine(*app, argc, argv); code >= 0) return code;
  GenericCamera camera;
  // rig_from_camera for --camera; identity otherwise.
  Eigen::Isometry3d rig_from_camera = Eigen::Isometry3d::Identity();
  std::string error;
  if (!ReadModelCamera(model_path, camera_name, &camera, &rig_from_camera, &error))
    return Fail("project", error);
  GenericCamera::ProjectOptions options;
  options.reach = calibrated_only ? Reach::kCalibrated : Reach::kExtended;
  std::string line;
  while (std::getline(std::cin, line)) {
    std::istringstream in(line);
    Eigen::Vector3d x_in_cam;  // or x_in_rig with --camera
    Eigen::Vector2d pixel;
    if (!(in >> x_in_cam.x() >> x_in_cam.y() >> x_in_cam.z()) ||
        !camera.Project(rig_from_camera.inverse() * x_in_cam, options, &pixel)) {
      std::printf("nan nan\n");
      continue;
    }
    std::printf("%.6f %.6f\n", pixel.x(), pixel.y());
  }
  return 0;
}

}  // namespace raycal
