// `raycal capture --headless` end to end on replays of captured sets: the board from the replayed
// set's manifest, the handoff (model, coverage image, summary), and Ctrl-C in the middle of a
// never-ending replay leaving a valid set.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <thread>

#include "acquire/captured_set.h"
#include "drivers/replay/image_folder.h"
#include "tests/capture_test_scene.h"
#include "tools/command.h"
#include "tools/testing/run_raycal.h"

namespace raycal {
namespace {

using testing::DefaultScene;
using testing::PinholeScene;
using testing::TemporaryPath;

std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// A captured set of `scene` frames at varied poses, recording its board.
std::string WriteInputSet(const PinholeScene& scene, const std::string& name) {
  const std::string dir = TemporaryPath(name);
  std::string error;
  SourceInfo source;
  source.driver = "test";
  auto writer = CapturedSetWriter::Create(dir, source, scene.board.ToSpec(), &error);
  EXPECT_NE(writer, nullptr) << error;
  for (size_t i = 0; i < 9; ++i) {
    const auto& p = testing::VariedPoses()[i];
    FrameRecord record;
    record.accept_reason = "test scene";
    EXPECT_TRUE(
        writer->AddFrame(scene.Render(scene.Pose(p[0], p[1], p[2], p[3], p[4])), record, &error))
        << error;
  }
  return dir;
}

TEST(CaptureCommandTest, HeadlessReplayHandsOffToCalibration) {
  const PinholeScene scene = DefaultScene();
  const std::string input = WriteInputSet(scene, "command_input");
  const std::string output = TemporaryPath("command_output");
  // No --board: the replayed set records it.
  ASSERT_EQ(RunRaycalCode({"capture", "--source", "replay:" + input, "-o", output, "--headless"}),
            0);
  CapturedSet set;
  std::string error;
  ASSERT_TRUE(ReadCapturedSet(output, &set, &error)) << error;
  EXPECT_EQ(set.board_spec, scene.board.ToSpec());
  EXPECT_EQ(set.frames.size(), 9u);
  for (const FrameRecord& frame : set.frames)
    EXPECT_EQ(frame.accept_reason.rfind("auto: still shot", 0), 0u);
  EXPECT_TRUE(std::filesystem::exists(output + "/capture/coverage.png"));
  // The set's folder holds only the set (and its model): a replay of it serves its frames alone.
  for (const auto& entry : std::filesystem::directory_iterator(output)) {
    const std::string name = entry.path().filename().string();
    const bool listed = std::any_of(set.frames.begin(), set.frames.end(),
                                    [&](const FrameRecord& f) { return f.file == name; });
    EXPECT_TRUE(listed || name == "session.json" || name == "model.json" ||
                (name == "capture" && entry.is_directory()))
        << name;
  }
  std::vector<std::string> replayed;
  ASSERT_TRUE(ListImageFiles(output, &replayed).ok());
  EXPECT_EQ(replayed.size(), set.frames.size());
  // The background calibration, as the summary records it once it took every frame: the nine
  // boards calibrate a third of the image (the union of their regions), to a few hundredths of a
  // pixel (exact renders of an ideal pinhole).
  const nlohmann::json summary = nlohmann::json::parse(ReadText(output + "/capture/capture.json"));
  ASSERT_TRUE(summary.contains("rms_px")) << summary.dump();
  // Measured: calibrated 0.319 of the image, RMS 0.023 px; allowed 0.27 and 0.07 px.
  EXPECT_GT(summary["calibrated_fraction"].get<double>(), 0.27) << summary.dump();
  EXPECT_LT(summary["rms_px"].get<double>(), 0.07) << summary.dump();
  // The handoff's model: every frame used, the region and RMS of a good calibration.
  const std::string model_text = ReadText(output + "/model.json");
  const nlohmann::json model = nlohmann::json::parse(model_text);
  const nlohmann::json& statistics = model["statistics"];
  EXPECT_EQ(statistics["num_images_used"], 9) << statistics.dump();
  // Measured: calibrated 0.334 of the image, RMS 0.034 px; allowed 0.28 and 0.1 px.
  EXPECT_GT(statistics["calibrated_fraction"].get<double>(), 0.28) << statistics.dump();
  EXPECT_LT(statistics["rms_reprojection_px"].get<double>(), 0.1) << statistics.dump();

  // `raycal calibrate` of the same set makes the same model (acquire/calibration_job.h).
  const std::string again = TemporaryPath("command_again.json");
  ASSERT_EQ(RunRaycalCode({"calibrate", output, "-o", again}), 0);
  EXPECT_EQ(ReadText(again), model_text);
  std::filesystem::remove(again);
  // Its stored detections are reused (nothing detected: no per-image line), unless --redetect.
  const std::string corners = TemporaryPath("command_corners.vnl");
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(RunRaycalCode({"detect", output, "-o", corners}), 0);
  EXPECT_EQ(::testing::internal::GetCapturedStderr().find("points (1/9)"), std::string::npos);
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(RunRaycalCode({"detect", output, "--redetect", "-o", corners}), 0);
  EXPECT_NE(::testing::internal::GetCapturedStderr().find("0000.png: 54 of 54 points (1/9)"),
            std::string::npos);
  std::filesystem::remove(corners);
  // The set's manifest is an input: refused as the output, left as it was.
  const std::string manifest = ReadText(output + "/session.json");
  EXPECT_EQ(RunRaycalCode({"calibrate", output, "-o", output + "/session.json"}), 1);
  EXPECT_EQ(ReadText(output + "/session.json"), manifest);
  std::filesystem::remove_all(input);
  std::filesystem::remove_all(output);
}

TEST(CaptureCommandTest, WithoutADisplayFailsBeforeCreatingTheSet) {
  const PinholeScene scene = DefaultScene();
  const std::string input = WriteInputSet(scene, "display_input");
  const std::string output = TemporaryPath("display_output");
  const char* display = std::getenv("DISPLAY");
  const std::string saved_display = display ? display : "";
  const char* wayland = std::getenv("WAYLAND_DISPLAY");
  const std::string saved_wayland = wayland ? wayland : "";
  unsetenv("DISPLAY");
  unsetenv("WAYLAND_DISPLAY");
  const int code = RunRaycalCode({"capture", "--source", "replay:" + input, "-o", output});
  if (display) setenv("DISPLAY", saved_display.c_str(), 1);
  if (wayland) setenv("WAYLAND_DISPLAY", saved_wayland.c_str(), 1);
  EXPECT_EQ(code, 1);
  EXPECT_FALSE(std::filesystem::exists(output)) << "a failed start leaves nothing behind";
  // A folder that is not empty is refused before the source is opened.
  std::filesystem::create_directories(output);
  std::ofstream(output + "/note.txt") << "mine";
  EXPECT_EQ(RunRaycalCode({"capture", "--source", "replay:" + input, "-o", output, "--headless"}),
            1);
  EXPECT_FALSE(std::filesystem::exists(output + "/session.json"));
  std::filesystem::remove_all(input);
  std::filesystem::remove_all(output);
}

TEST(CaptureCommandTest, ClearErrors) {
  const std::string plain = TemporaryPath("plain_folder");
  std::filesystem::create_directories(plain);
  const PinholeScene scene = DefaultScene();
  // No board recorded anywhere.
  EXPECT_EQ(
      RunRaycalCode({"capture", "--source", "replay:" + plain, "-o", plain + "_out", "--headless"}),
      1);
  EXPECT_EQ(RunRaycalCode({"capture", "--source", "replay:" + plain, "--board",
                           "checkerboard:9x6:0.03", "-o", plain + "_out", "--headless"}),
            1);  // an empty folder is no source
  EXPECT_EQ(RunRaycalCode({"capture", "--source", "replay:" + plain, "--board", "chess:9", "-o",
                           plain + "_out"}),
            1);
  EXPECT_EQ(RunRaycalCode({"capture", "--board", "checkerboard:9x6:0.03"}), 2);  // usage
  EXPECT_FALSE(std::filesystem::exists(plain + "_out/session.json"));
  std::filesystem::remove_all(plain);
}

// The camera options reach the source, which refuses what it cannot do, before any set is made.
TEST(CaptureCommandTest, CameraOptionsTheSourceCannotHonourAreRefusedNamingThem) {
  const PinholeScene scene = DefaultScene();
  const std::string input = WriteInputSet(scene, "options_input");
  const std::string output = TemporaryPath("options_output");
  const auto refused = [&](std::vector<std::string> extra, const std::string& expected) {
    std::vector<std::string> args = {"capture", "--source", "replay:" + input,
                                     "-o",      output,     "--headless"};
    args.insert(args.end(), extra.begin(), extra.end());
    ::testing::internal::CaptureStderr();
    const int code = RunRaycalCode(args);
    const std::string err = ::testing::internal::GetCapturedStderr();
    EXPECT_EQ(code, 1) << err;
    EXPECT_NE(err.find(expected), std::string::npos) << err;
    EXPECT_FALSE(std::filesystem::exists(output)) << "a refused start made the set folder";
  };
  refused({"--exposure-us", "5000"}, "a replay cannot set exposure or gain");
  refused({"--size", "320x"}, "--size '320x' is not WIDTHxHEIGHT in pixels");
  refused({"--size", "320x240"}, "cannot deliver 320x240: its frames are 640x480");
  refused({"--auto-exposure", "lock"}, "has neither automatic exposure nor automatic gain");
  refused({"--trigger", "software"}, "has no software trigger");
  refused({"--trigger", "Line0"}, "has no hardware trigger input 'Line0': it has none");
  EXPECT_EQ(RunRaycalCode({"capture", "--source", "replay:" + input, "-o", output,
                           "--auto-exposure", "sometimes"}),
            2);  // usage
  std::filesystem::remove_all(input);
}

// With several --source, a camera setting goes to every camera, NAME=VALUE to that camera only,
// and each camera's session.json records what its source applied.
TEST(CaptureCommandTest, RigCameraSettingsGoToEveryCameraOrToTheOneNamed) {
  const PinholeScene scene = DefaultScene();
  const std::string input = WriteInputSet(scene, "rig_settings_input");
  const std::string output = TemporaryPath("rig_settings_output");
  // Four sets of two cameras keep it short; the rig calibrates from them.
  std::vector<std::string> rig = {"capture", "-o", output, "--headless", "--max-frames", "4"};
  for (const char* name : {"left", "right"})
    rig.insert(rig.end(), {"--source", "replay:" + input, "--name", name});
  const auto with = [&](std::vector<std::string> extra) {
    std::vector<std::string> args = rig;
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  };
  const Output run = RunRaycal(with({"--fps", "200", "--fps", "right=100"}));
  ASSERT_EQ(run.code, 0) << run.err;
  const std::map<std::string, double> wanted = {{"left", 200.0}, {"right", 100.0}};
  for (const auto& [name, fps] : wanted) {
    CapturedSet set;
    std::string error;
    ASSERT_TRUE(ReadCapturedSet(output + "/" + name, &set, &error)) << error;
    EXPECT_EQ(set.source.frames_per_second, fps) << name;
    EXPECT_EQ(set.frames.size(), 4u) << name;
  }
  std::filesystem::remove_all(output);

  // Refused before any folder is made, naming the option, the value and the camera.
  const auto refused = [&](std::vector<std::string> args, const std::string& expected) {
    const Output result = RunRaycal(args);
    EXPECT_EQ(result.code, 1) << result.err;
    EXPECT_NE(result.err.find(expected), std::string::npos) << result.err;
    EXPECT_FALSE(std::filesystem::exists(output)) << "a refused start made the set folder";
  };
  refused(with({"--fps", "cam1=30"}),
          "--fps 'cam1=30' names no camera of the rig (they are left, right;");
  refused(with({"--fps", "30", "--fps", "40"}), "--fps is given twice for every camera");
  refused(with({"--fps", "left=30", "left=40"}), "--fps is given twice for camera 'left'");
  refused(with({"--exposure-us", "right=5000"}),
          "camera 'right': cannot open the source replay:" + input +
              ": unsupported: a replay cannot set exposure or gain");
  refused(
      {"capture", "--source", "replay:" + input, "-o", output, "--headless", "--fps", "cam0=30"},
      "--fps 'cam0=30' names a camera of a rig; with one --source give the value alone");
  // A value that is no number is a usage error, whichever camera it is for.
  EXPECT_EQ(RunRaycal(with({"--gain-db", "right=-3"})).code, 2);
  EXPECT_EQ(RunRaycal(with({"--auto-exposure", "=on"})).code, 2);
  EXPECT_FALSE(std::filesystem::exists(output));
  std::filesystem::remove_all(input);
}

TEST(CaptureCommandTest, MaxFramesEndsAScriptedSessionOnANeverEndingSource) {
  const PinholeScene scene = DefaultScene();
  const std::string input = WriteInputSet(scene, "max_frames_input");
  const std::string output = TemporaryPath("max_frames_output");
  ::testing::internal::CaptureStderr();
  const int code = RunRaycalCode({"capture", "--source", "replay:" + input + "?loop=1", "-o",
                                  output, "--headless", "--max-frames", "12", "--fps", "200"});
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(code, 0) << err;
  EXPECT_NE(err.find("ended after --max-frames 12"), std::string::npos) << err;
  EXPECT_NE(err.find("frames 12 |"), std::string::npos) << err;
  CapturedSet set;
  std::string error;
  ASSERT_TRUE(ReadCapturedSet(output, &set, &error)) << error;
  EXPECT_EQ(set.frames.size(), 9u);  // every pose once; the loop's repeats add nothing
  EXPECT_EQ(set.source.frames_per_second, 200.0);
  std::filesystem::remove_all(input);
  std::filesystem::remove_all(output);
}

TEST(CaptureCommandTest, SigintLeavesAValidSetAndHandsOff) {
  const char* binary_dir = std::getenv("RAYCAL_BINARY_DIR");
  if (binary_dir == nullptr) GTEST_SKIP() << "RAYCAL_BINARY_DIR is not set (run through ctest)";
  const std::string raycal = std::string(binary_dir) + "/bin/raycal";
  const PinholeScene scene = DefaultScene();
  const std::string input = WriteInputSet(scene, "sigint_input");
  const std::string output = TemporaryPath("sigint_output");
  // A looping replay never ends by itself.
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    const std::string source = "replay:" + input + "?fps=20&loop=1";
    execl(raycal.c_str(), "raycal", "capture", "--source", source.c_str(), "-o", output.c_str(),
          "--headless", static_cast<char*>(nullptr));
    _exit(127);
  }
  // Wait for the first accepted frames, at most a minute (slow sanitizer builds).
  CapturedSet set;
  std::string error;
  for (int i = 0; i < 600; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    if (ReadCapturedSet(output, &set, &error) && set.frames.size() >= 3) break;
  }
  kill(child, SIGINT);
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status));
  ASSERT_TRUE(ReadCapturedSet(output, &set, &error)) << error;
  EXPECT_GE(set.frames.size(), 3u);
  // Interrupted is a normal end: the session hands off; the calibration may or may not succeed on
  // the frames taken by then, but the set stays valid either way.
  EXPECT_TRUE(WEXITSTATUS(status) == 0 || WEXITSTATUS(status) == 1) << WEXITSTATUS(status);
  EXPECT_TRUE(std::filesystem::exists(output + "/capture/capture.json"));
  std::filesystem::remove_all(input);
  std::filesystem::remove_all(output);
}

}  // namespace
}  // namespace raycal
