// The calibration job's rules (acquire/calibration_job.h): image sizes, output paths, inputs that
// are refused naming the file, what is missing when there is too little to calibrate, and held-out
// images chosen among the usable ones.
#include "acquire/calibration_job.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "acquire/testing/synthetic_corners.h"
#include "calib/synthetic/analytic_camera.h"
#include "calib/synthetic/synthetic_rig.h"

namespace raycal {
namespace {

namespace fs = std::filesystem;

// A fresh empty folder for the test.
std::string Folder(const std::string& name) {
  const fs::path dir = fs::path(::testing::TempDir()) / ("raycal_job_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

void WriteText(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

TEST(ParseImageSize, NamesTheBadValue) {
  int w = 0, h = 0;
  std::string error;
  EXPECT_TRUE(ParseImageSize("--image-size", "640x480", &w, &h, &error)) << error;
  EXPECT_EQ(w, 640);
  EXPECT_EQ(h, 480);
  for (const std::string bad :
       {"640x", "0x0", "1x1", "x480", "640x480x3", "-640x480", "640 x480", "99999x10", ""}) {
    EXPECT_FALSE(ParseImageSize("--image-size", bad, &w, &h, &error)) << bad;
    EXPECT_NE(error.find("--image-size '" + bad + "'"), std::string::npos) << error;
  }
}

TEST(CheckOutputPath, RefusesInputsAndNonRegularFiles) {
  const std::string dir = Folder("outputs");
  const std::string input = dir + "/session.json";
  WriteText(input, "{}");
  std::string resolved, error;
  // A new file in an existing folder, and an existing regular file that is not an input.
  EXPECT_TRUE(CheckOutputPath("-o", dir + "/model.json", false, {input}, &resolved, &error))
      << error;
  EXPECT_EQ(resolved, dir + "/model.json");
  WriteText(dir + "/old.json", "old");
  EXPECT_TRUE(CheckOutputPath("-o", dir + "/old.json", false, {input}, &resolved, &error)) << error;

  // The input itself, also through a relative path with "..".
  EXPECT_FALSE(CheckOutputPath("-o", input, false, {input}, &resolved, &error));
  EXPECT_NE(error.find("is an input"), std::string::npos) << error;
  EXPECT_FALSE(CheckOutputPath("-o",
                               dir + "/../" + fs::path(dir).filename().string() + "/session.json",
                               false, {input}, &resolved, &error));
  EXPECT_NE(error.find("is an input"), std::string::npos) << error;

  // A folder, a FIFO, a device.
  EXPECT_FALSE(CheckOutputPath("-o", dir, false, {}, &resolved, &error));
  EXPECT_NE(error.find("is a folder"), std::string::npos) << error;
  const std::string fifo = dir + "/fifo";
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_FALSE(CheckOutputPath("-o", fifo, false, {}, &resolved, &error));
  EXPECT_NE(error.find("not a regular file"), std::string::npos) << error;
  EXPECT_FALSE(CheckOutputPath("-o", "/dev/null", false, {}, &resolved, &error));
  EXPECT_NE(error.find("'/dev/null' is not a regular file"), std::string::npos) << error;

  // A folder that does not exist, a "folder" that is a file.
  EXPECT_FALSE(CheckOutputPath("-o", dir + "/missing/model.json", false, {}, &resolved, &error));
  EXPECT_NE(error.find("the folder '" + dir + "/missing' does not exist"), std::string::npos)
      << error;
  EXPECT_FALSE(CheckOutputPath("-o", input + "/model.json", false, {}, &resolved, &error));
  EXPECT_NE(error.find("is not a folder"), std::string::npos) << error;

  // Standard output where the format allows it.
  EXPECT_TRUE(CheckOutputPath("-o", "-", true, {}, &resolved, &error)) << error;
  EXPECT_EQ(resolved, "-");
  EXPECT_FALSE(CheckOutputPath("-o", "-", false, {}, &resolved, &error));
  EXPECT_NE(error.find("standard output"), std::string::npos) << error;
  // Nothing was created or changed by the checks.
  EXPECT_EQ(ReadText(input), "{}");
  EXPECT_FALSE(fs::exists(dir + "/model.json"));
  fs::remove_all(dir);
}

TEST(CheckOutputPath, FollowsSymbolicLinks) {
  const std::string dir = Folder("links");
  const std::string input = dir + "/0000.png";
  WriteText(input, "pixels");
  fs::create_directories(dir + "/models");
  std::string resolved, error;
  // A link to a file (existing or not) resolves to that file.
  fs::create_symlink("models/latest.json", dir + "/latest.json");
  EXPECT_TRUE(CheckOutputPath("-o", dir + "/latest.json", false, {input}, &resolved, &error))
      << error;
  EXPECT_EQ(fs::path(resolved), fs::path(dir) / "models/latest.json");
  // A link to an input, a link to a device, a loop.
  fs::create_symlink(input, dir + "/to_input");
  EXPECT_FALSE(CheckOutputPath("-o", dir + "/to_input", false, {input}, &resolved, &error));
  EXPECT_NE(error.find("is an input"), std::string::npos) << error;
  fs::create_symlink("/dev/null", dir + "/to_device");
  EXPECT_FALSE(CheckOutputPath("-o", dir + "/to_device", false, {}, &resolved, &error));
  EXPECT_NE(error.find("not a regular file"), std::string::npos) << error;
  fs::create_symlink(dir + "/loop", dir + "/loop");
  EXPECT_FALSE(CheckOutputPath("-o", dir + "/loop", false, {}, &resolved, &error));
  EXPECT_NE(error.find("loop"), std::string::npos) << error;
  EXPECT_EQ(ReadText(input), "pixels");
  fs::remove_all(dir);
}

TEST(CheckOutputPath, RefusesAFolderThatTakesNoFiles) {
  std::string resolved, error;
  // /proc takes no new files, even from the superuser.
  EXPECT_FALSE(CheckOutputPath("-o", "/proc/raycal_model.json", false, {}, &resolved, &error));
  EXPECT_NE(error.find("cannot create files in the folder '/proc'"), std::string::npos) << error;
  // A folder without write permission, for users other than the superuser (who may write there).
  if (geteuid() != 0) {
    const std::string dir = Folder("read_only");
    fs::permissions(dir, fs::perms::owner_read | fs::perms::owner_exec);
    EXPECT_FALSE(CheckOutputPath("-o", dir + "/model.json", false, {}, &resolved, &error));
    EXPECT_NE(error.find("cannot create files in the folder"), std::string::npos) << error;
    fs::permissions(dir, fs::perms::owner_all);
    fs::remove_all(dir);
  }
}

TEST(CalibrationJob, RefusesMixedSizesAndUnreadableImagesNamingThem) {
  const std::string dir = Folder("mixed");
  ASSERT_TRUE(cv::imwrite(dir + "/0000.png", cv::Mat(48, 64, CV_8UC1, cv::Scalar(128))));
  ASSERT_TRUE(cv::imwrite(dir + "/0001.png", cv::Mat(40, 64, CV_8UC1, cv::Scalar(128))));
  CalibrationInput input;
  input.set_dir = dir;
  input.board_spec = "checkerboard:9x6:0.03";
  CalibrationJob job;
  std::string error;
  EXPECT_FALSE(job.Open(input, &error));
  EXPECT_NE(error.find(dir + "/0001.png"), std::string::npos) << error;
  EXPECT_NE(error.find("one size"), std::string::npos) << error;
  fs::remove(dir + "/0001.png");
  WriteText(dir + "/0002.jpg", "not a jpeg");
  EXPECT_FALSE(job.Open(input, &error));
  EXPECT_NE(error.find(dir + "/0002.jpg"), std::string::npos) << error;
  fs::remove(dir + "/0002.jpg");
  // Without a board: say so.
  input.board_spec.clear();
  EXPECT_FALSE(job.Open(input, &error));
  EXPECT_NE(error.find("--board"), std::string::npos) << error;
  fs::remove_all(dir);
}

TEST(CalibrationJob, SaysWhatIsMissing) {
  const std::string dir = Folder("missing");
  Board board;
  std::string error;
  ASSERT_TRUE(ParseBoardSpec("checkerboard:9x6:0.03", &board, &error));
  CalibrationInput input;
  input.corners_path = dir + "/corners.vnl";
  input.board_spec = board.ToSpec();
  input.width = 640;
  input.height = 480;
  CalibrationJob job;
  CalibrationOutcome outcome;
  // An empty corners file.
  WriteText(input.corners_path, "# filename x y level\n");
  ASSERT_TRUE(job.Open(input, &error)) << error;
  ASSERT_TRUE(job.Detect(nullptr, &error)) << error;
  EXPECT_FALSE(job.Calibrate({}, &outcome, &error));
  EXPECT_NE(error.find("lists no image"), std::string::npos) << error;
  EXPECT_EQ(error.find("--holdout"), std::string::npos) << error;
  // Two images with the board, one without.
  WriteSyntheticCornersVnl(dir, board, 3, {1});
  ASSERT_TRUE(job.Open(input, &error)) << error;
  ASSERT_TRUE(job.Detect(nullptr, &error)) << error;
  EXPECT_FALSE(job.Calibrate({}, &outcome, &error));
  EXPECT_NE(error.find("only 2 of the 3 images"), std::string::npos) << error;
  EXPECT_NE(error.find("0001.png: board not found"), std::string::npos) << error;
  EXPECT_EQ(error.find("--holdout"), std::string::npos) << error;
  // corners.vnl without the image size or the board.
  input.width = 0;
  EXPECT_FALSE(job.Open(input, &error));
  EXPECT_NE(error.find("--image-size"), std::string::npos) << error;
  fs::remove_all(dir);
}

TEST(CalibrationJob, HoldsOutUsableImagesOnly) {
  const std::string dir = Folder("holdout");
  Board board;
  std::string error;
  ASSERT_TRUE(ParseBoardSpec("checkerboard:9x6:0.03", &board, &error));
  // Views 4 and 7 show no board: four picks spread over all 12 views (1, 4, 7, 10) would hold
  // out both; the job spreads them over the 10 usable ones.
  CalibrationInput input;
  input.corners_path = WriteSyntheticCornersVnl(dir, board, 12, {4, 7});
  input.board_spec = board.ToSpec();
  input.width = 640;
  input.height = 480;
  CalibrationJob job;
  ASSERT_TRUE(job.Open(input, &error)) << error;
  ASSERT_TRUE(job.Detect(nullptr, &error)) << error;
  CalibrationJobOptions options;
  options.holdout = 4;
  CalibrationOutcome outcome;
  ASSERT_TRUE(job.Calibrate(options, &outcome, &error)) << error;
  ASSERT_EQ(outcome.held_out.size(), 4u);
  for (int i : outcome.held_out) {
    EXPECT_TRUE(job.Usable(i)) << i;
    EXPECT_EQ(outcome.statistics.images[i].role, "held out")
        << i << ": " << outcome.statistics.images[i].reason;
  }
  ASSERT_EQ(outcome.statistics.images.size(), 12u);
  EXPECT_EQ(outcome.statistics.images[4].role, "unused");
  EXPECT_EQ(outcome.statistics.images[4].reason, "board not found");
  EXPECT_EQ(outcome.statistics.num_images_used, 6);
  EXPECT_EQ(outcome.provenance.images.size(), 12u);
  // Too many held out: what is left is said.
  options.holdout = 8;
  EXPECT_FALSE(job.Calibrate(options, &outcome, &error));
  EXPECT_NE(error.find("only 10 of the 12 images"), std::string::npos) << error;
  EXPECT_NE(error.find("--holdout 8 would leave fewer than three of them to calibrate from"),
            std::string::npos)
      << error;
  fs::remove_all(dir);
}

}  // namespace
}  // namespace raycal
