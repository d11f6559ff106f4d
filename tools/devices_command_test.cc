#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "drivers/frame_source.h"
#include "tools/command.h"

namespace raycal {

int RunDevices(int argc, char** argv);

namespace {

int RunDevicesCommand(std::vector<std::string> args, std::string* out) {
  std::vector<char*> argv;
  for (std::string& arg : args) argv.push_back(arg.data());
  testing::internal::CaptureStdout();
  const int code = RunDevices(static_cast<int>(argv.size()), argv.data());
  *out = testing::internal::GetCapturedStdout();
  return code;
}

TEST(ListDevices, NetworkDiscoveryOnlyOnRequest) {
  std::vector<std::string> warnings;
  std::vector<BackendSearch> searches;
  ListDevices(&warnings, {}, &searches);
  bool saw_aravis = false, saw_v4l2 = false;
  for (const BackendSearch& search : searches) {
    if (search.scheme == "aravis") {
      saw_aravis = true;
      EXPECT_FALSE(search.searched);  // never broadcast by default
      EXPECT_FALSE(search.why_not.empty());
    }
    if (search.scheme == "v4l2") saw_v4l2 = true;
  }
  EXPECT_TRUE(saw_aravis);
  EXPECT_TRUE(saw_v4l2);
}

// On a machine with cameras as on one without: the cameras are listed on stdout and the summary
// (what was searched, and that GigE Vision needs --gige) follows, on stdout when nothing was found.
TEST(DevicesCommand, SaysWhatItSearchedAndThatGigeNeedsTheFlag) {
  std::vector<std::string> warnings;
  const std::vector<DeviceInfo> devices = ListDevices(&warnings);
  std::string out;
  testing::internal::CaptureStderr();
  const int code = RunDevicesCommand({"devices"}, &out);
  const std::string err = testing::internal::GetCapturedStderr();
  ASSERT_EQ(code, 0) << out << err;
  const std::string& summary = devices.empty() ? out : err;
  if (devices.empty()) {
    EXPECT_NE(out.find("No cameras found."), std::string::npos) << out;
  } else {
    EXPECT_EQ(out.find("No cameras found."), std::string::npos) << out;
    for (const DeviceInfo& device : devices)
      EXPECT_NE(out.find(device.uri), std::string::npos) << out;
  }
  EXPECT_NE(summary.find("Searched: "), std::string::npos) << summary;
  EXPECT_NE(summary.find("v4l2"), std::string::npos) << summary;
  EXPECT_NE(summary.find("aravis ("), std::string::npos) << summary;
  EXPECT_NE(summary.find("--gige"), std::string::npos) << summary;
}

TEST(DevicesCommand, OneSourceIsOpenedAndItsControlsListed) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("raycal_devices_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  ASSERT_TRUE(cv::imwrite((dir / "0000.png").string(), cv::Mat(48, 64, CV_8UC1, cv::Scalar(9))));
  std::string out;
  const int code = RunDevicesCommand({"devices", "--source", "replay:" + dir.string()}, &out);
  std::filesystem::remove_all(dir);
  ASSERT_EQ(code, 0) << out;
  EXPECT_NE(out.find("    controls:\n      format Mono8 64x48\n"), std::string::npos) << out;
  EXPECT_NE(out.find("      exposure_us -\n"), std::string::npos) << out;
  EXPECT_NE(out.find("      trigger - (free-running)\n"), std::string::npos) << out;

  testing::internal::CaptureStderr();
  EXPECT_EQ(RunDevicesCommand({"devices", "--source", "replay:" + dir.string()}, &out), 1);
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("raycal devices: error: cannot open replay:" + dir.string()),
            std::string::npos)
      << err;
}

TEST(DevicesCommand, HelpWarnsThatGigeBroadcasts) {
  std::string out;
  ASSERT_EQ(RunDevicesCommand({"devices", "--help"}, &out), 0);
  EXPECT_NE(out.find("--gige"), std::string::npos);
  EXPECT_NE(out.find("BROADCASTS"), std::string::npos);
  EXPECT_EQ(RunDevicesCommand({"devices", "--no-such-flag"}, &out), 2);
}

}  // namespace
}  // namespace raycal
