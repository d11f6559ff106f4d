#include <ceres/version.h>

#include <Eigen/Core>
#include <iostream>
#include <opencv2/core/version.hpp>

#include "tools/command.h"

namespace raycal {

int RunVersion(int argc, char** argv) {
  auto app = MakeApp("version", "Prints the version of raycal and of the libraries it uses.");
  if (int code = ParseCommandLine(*app, argc, argv); code >= 0) return code;
  std::cout << "raycal " << RAYCAL_VERSION << "\n"
            << "OpenCV " << CV_VERSION << ", Ceres " << CERES_VERSION_STRING << ", Eigen "
            << EIGEN_WORLD_VERSION << "." << EIGEN_MAJOR_VERSION << "." << EIGEN_MINOR_VERSION
            << "\n";
  return 0;
}

}  // namespace raycal
