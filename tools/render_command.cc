// raycal render CAMERA OUT_DIR: the synthetic rig, a captured set with exact ground truth.
#include <chrono>
#include <iostream>

#include "acquire/calibration_job.h"
#include "acquire/render/render_rig.h"
#include "acquire/render/renderer.h"
#include "tools/command.h"

namespace raycal {
namespace {

// A checkerboard whose squares stay large enough to detect in each camera's default image: wide
// cameras squeeze a board of the same angular size into fewer pixels.
std::string DefaultBoard(const std::string& camera) {
  if (camera == "pinhole" || camera == "wavy" || camera == "window" || camera == "rig3" ||
      camera == "rig") {
    return "checkerboard:9x6:0.03";
  }
  return "checkerboard:7x5:0.04";
}

// raycal render rig OUT_DIR: the rig of MakeRenderRig as a rig set.
int RenderRig(const std::string& out_dir, const std::string& board_spec, int images, uint64_t seed,
              const RenderSetOptions& options) {
  std::string error;
  Board board;
  if (!ParseBoardSpec(board_spec, &board, &error)) return Fail("render", error);
  const std::vector<RenderRigCamera> rig = MakeRenderRig();
  SyntheticRigOptions plan;
  plan.num_images = images;
  plan.seed = seed;
  std::vector<std::vector<SyntheticView>> views;
  std::vector<SyntheticRigInstant> instants;
  if (!MakeSyntheticRigViews(SyntheticRigCameras(rig), board, plan, &views, &instants, &error))
    return Fail("render", error);
  const auto start = std::chrono::steady_clock::now();
  if (!RenderRigSet(rig, board, instants, options, out_dir, &error)) {
    std::cerr << "\n";
    return Fail("render", error);
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  int shared = 0;
  for (const SyntheticRigInstant& instant : instants) shared += instant.cameras.size() > 1;
  std::cerr << "\rraycal render: rig of " << rig.size() << " cameras, " << instants.size()
            << " instants (" << shared << " planned for two cameras or more) of " << board.ToSpec()
            << " in " << seconds << " s\n";
  std::cout << "rig set: " << out_dir << " (";
  for (size_t c = 0; c < rig.size(); ++c)
    std::cout << (c ? ", " : "") << rig[c].name << "/ " << rig[c].camera->Name();
  std::cout << "; " << instants.size() << " frames each)\n"
            << "ground truth: " << out_dir << "/gt/rig.json and each camera's gt/\n";
  return 0;
}

}  // namespace

int RunRender(int argc, char** argv) {
  auto app = MakeApp(
      "render",
      "Renders a synthetic calibration set with exact ground truth: the images as a captured set "
      "in OUT_DIR and, under OUT_DIR/gt/, the camera, the board poses, the exact image positions "
      "of the board points and the ray of every pixel (docs/ground-truth.md).");
  std::string camera_name, out_dir, board_spec, plan = "chains", size;
  int images = 20, supersample = 3;
  uint64_t seed = 1;
  double noise = 0.5, blur = 0.5, vignetting = 0.0;
  bool no_rays = false;
  app->add_option(
         "CAMERA", camera_name,
         "pinhole (Brown-Conrady distortion), wavy (the pinhole with a non-radial wavy "
         "ripple, docs/evaluation.md), window (the pinhole behind a tilted flat window, "
         "slightly non-central), fisheye (equidistant, 195 degrees), "
         "hypercata (central catadioptric, 210 degrees), spherecata (non-central "
         "spherical mirror, 230 degrees), rig3 (three pinholes side by side in one image) or rig "
         "(a rig set of three cameras, two pinholes and a fisheye, with boards seen by "
         "two or three at once: docs/rig-set.md)")
      ->required();
  app->add_option("OUT_DIR", out_dir, "new or empty folder for the set")->required();
  app->add_option("--board", board_spec,
                  "board SPEC (default: checkerboard:9x6:0.03 for pinhole, wavy, window and rig3, "
                  "checkerboard:7x5:0.04 for the wide cameras)");
  app->add_option("--images", images, "number of images (rig: board poses planned per camera)")
      ->capture_default_str();
  app->add_option("--seed", seed, "seed of the pose plan and the noise")->capture_default_str();
  app->add_option("--noise-grey,--noise", noise,
                  "Gaussian noise sigma added to the images, grey levels of 0..255")
      ->capture_default_str();
  app->add_option("--blur", blur, "Gaussian blur sigma, pixels")->capture_default_str();
  app->add_option("--supersample", supersample, "K: K x K rays per pixel")->capture_default_str();
  app->add_option("--vignetting", vignetting, "brightness lost at the image corners, 0..1")
      ->capture_default_str();
  app->add_option("--plan", plan,
                  "chains: random poses over the field of view, each overlapping an earlier one; "
                  "turntable: one axis, evenly spaced angles")
      ->check(CLI::IsMember({"chains", "turntable"}))
      ->capture_default_str();
  app->add_option("--image-size,--size", size,
                  "image size WxH in pixels (default 640x480; rig3 1920x480)");
  app->add_flag("--no-rays", no_rays, "skip gt/rays.npy (W x H x 48 bytes)");
  if (int code = ParseCommandLine(*app, argc, argv); code >= 0) return code;

  RenderSetOptions options;
  options.render.supersample = supersample;
  options.render.noise_sigma = noise;
  options.render.blur_sigma_px = blur;
  options.render.vignetting = vignetting;
  options.render.seed = seed;
  options.write_rays = !no_rays;
  options.progress = [](int done, int all) {
    std::cerr << "\rraycal render: image " << done << "/" << all << std::flush;
  };
  int width = 0, height = 0;
  std::string error;
  if (camera_name == "rig") {
    if (!size.empty() || plan != "chains")
      return Fail("render", "rig: --image-size and --plan are fixed by the rig (docs/rig-set.md)");
    return RenderRig(out_dir, board_spec.empty() ? DefaultBoard("rig") : board_spec, images, seed,
                     options);
  }
  if (!size.empty() && !ParseImageSize("--image-size", size, &width, &height, &error))
    return Fail("render", error);
  const std::unique_ptr<AnalyticCamera> camera =
      MakeAnalyticCamera(camera_name, width, height, &error);
  if (camera == nullptr) return Fail("render", error);
  Board board;
  if (board_spec.empty()) board_spec = DefaultBoard(camera_name);
  if (!ParseBoardSpec(board_spec, &board, &error)) return Fail("render", error);

  SyntheticRigOptions rig;
  rig.num_images = images;
  rig.seed = seed;
  rig.plan = plan == "turntable" ? PosePlan::kTurntable : PosePlan::kOverlappingChains;
  std::vector<SyntheticView> views;
  const auto start = std::chrono::steady_clock::now();
  if (!MakeSyntheticViews(*camera, board, rig, &views, &error)) return Fail("render", error);

  if (!RenderCapturedSet(*camera, board, views, options, out_dir, &error)) {
    std::cerr << "\n";
    return Fail("render", error);
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::cerr << "\rraycal render: " << views.size() << " images of " << board.ToSpec() << " seen by "
            << camera_name << " (" << camera->Width() << "x" << camera->Height() << ") in "
            << seconds << " s\n";
  // What was written, one path per line: the set, then the ground truth (docs/ground-truth.md).
  std::cout << "captured set: " << out_dir << " (" << views.size() << " images, " << out_dir
            << "/session.json)\n"
            << "ground truth: " << out_dir << "/gt/camera.json, " << out_dir << "/gt/poses.json, "
            << out_dir << "/gt/points.json";
  if (!no_rays) std::cout << ", " << out_dir << "/gt/rays.npy";
  std::cout << "\n";
  return 0;
}

}  // namespace raycal
