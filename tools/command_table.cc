#include "tools/command.h"

namespace raycal {

// One declaration and one table row per subcommand, in the order `raycal --help` lists them.
int RunVersion(int argc, char** argv);
int RunRender(int argc, char** argv);
int RunDevices(int argc, char** argv);
int RunCapture(int argc, char** argv);
int RunServeGige(int argc, char** argv);
int RunDetect(int argc, char** argv);
int RunEvalDetect(int argc, char** argv);
int RunEvaluate(int argc, char** argv);
int RunCalibrate(int argc, char** argv);
int RunProject(int argc, char** argv);
int RunUnproject(int argc, char** argv);
int RunUndistort(int argc, char** argv);
int RunExport(int argc, char** argv);
int RunReport(int argc, char** argv);

namespace {

const Command kCommands[] = {
    {"version", "print the version of raycal and of the libraries it was built with", RunVersion},
    {"devices", "list the cameras of every backend with their source URIs and formats", RunDevices},
    {"capture", "guided capture session: live coverage feedback, then calibration", RunCapture},
    {"serve-gige", "serve a recorded set as a GigE Vision camera", RunServeGige},
    {"detect", "detect the board in every image of a set; write mrcal's corners.vnl", RunDetect},
    {"eval-detect", "measure the board detectors against ground truth and OpenCV", RunEvalDetect},
    {"evaluate", "measure raycal's accuracy against OpenCV's calibrations (synthetic and real)",
     RunEvaluate},
    {"calibrate", "calibrate a generic camera from a set or corners.vnl; write the model file",
     RunCalibrate},
    {"unproject", "pixels on stdin to rays of a model file", RunUnproject},
    {"project", "camera-frame points on stdin to pixels of a model file", RunProject},
    {"undistort",
     "images of a virtual pinhole, equirect, cylindrical or cube-map camera; cv::remap maps",
     RunUndistort},
    {"export", "the best parametric camera for OpenCV, ROS, mrcal, COLMAP or Kalibr", RunExport},
    {"report", "HTML report of a model: coverage, residuals, uncertainty, rays", RunReport},
    {"render", "synthetic rig: render a captured set with exact ground truth", RunRender},
};

}  // namespace

std::span<const Command> Commands() { return kCommands; }

}  // namespace raycal
