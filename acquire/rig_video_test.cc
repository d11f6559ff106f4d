// Video rigs (acquire/rig_video.h): the timestamp table and the rig set made from the videos.
#include "acquire/rig_video.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

#include "acquire/rig_set.h"

namespace raycal {
namespace {

namespace fs = std::filesystem;

std::string Folder(const std::string& name) {
  const fs::path dir = fs::path(::testing::TempDir()) / ("raycal_rig_video_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

void WriteText(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

// `count` 64x48 frames whose grey level is 10 * index + offset (MJPEG in AVI).
void WriteVideo(const std::string& path, int count, int offset) {
  cv::VideoWriter writer(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10.0, cv::Size(64, 48));
  ASSERT_TRUE(writer.isOpened());
  for (int i = 0; i < count; ++i)
    writer.write(cv::Mat(48, 64, CV_8UC3, cv::Scalar::all(10 * i + offset)));
}

TEST(RigVideoTest, PairsFramesBySyncIndex) {
  const std::string dir = Folder("pair");
  WriteVideo(dir + "/cam_0.avi", 4, 0);
  WriteVideo(dir + "/cam_1.avi", 5, 100);
  // Camera 0's recording starts at its frame_index 10 (video frame k = frame_index 10 + k), its
  // last video frame is not in the table; camera 1's frame 0 is instant 3, its frame 4 unlisted.
  WriteText(dir + "/timestamps.csv",
            "sync_index,cam_id,frame_index,frame_time\n"
            "1,0,10,0.1\n2,0,11,0.2\n3,0,12,0.3\n"
            "1,1,2,0.1\n2,1,3,0.2\n3,1,0,0.3\r\n");
  ASSERT_TRUE(IsVideoRigFolder(dir));
  const std::string out = Folder("pair_out") + "/rig";
  std::string error;
  ASSERT_TRUE(WriteRigSetFromVideos(dir, out, nullptr, &error)) << error;
  RigSet rig;
  ASSERT_TRUE(ReadRigSet(out, &rig, &error)) << error;
  ASSERT_EQ(rig.cameras.size(), 2u);
  EXPECT_EQ(rig.cameras[0].name, "cam_0");
  EXPECT_EQ(rig.num_shared_instants, 3);
  cv::Mat image;
  ASSERT_TRUE(LoadFrame(rig.cameras[1].set, 0, &image, &error)) << error;
  EXPECT_EQ(rig.cameras[1].set.frames[0].file, "0001.png");
  EXPECT_NEAR(cv::mean(image)[0], 120.0, 3.0);  // camera 1's frame 2
  ASSERT_TRUE(LoadFrame(rig.cameras[1].set, 2, &image, &error)) << error;
  EXPECT_NEAR(cv::mean(image)[0], 100.0, 3.0);  // camera 1's frame 0 at sync index 3
  ASSERT_TRUE(LoadFrame(rig.cameras[0].set, 0, &image, &error)) << error;
  EXPECT_NEAR(cv::mean(image)[0], 0.0, 3.0);  // camera 0's video frame 0 = frame_index 10
  // The folder must be new or empty.
  EXPECT_FALSE(WriteRigSetFromVideos(dir, out, nullptr, &error));
  EXPECT_NE(error.find("new or empty folder"), std::string::npos) << error;
}

TEST(RigVideoTest, RefusesBadTablesAndMissingFrames) {
  const std::string dir = Folder("bad");
  std::vector<SyncRow> rows;
  std::string error;
  struct Case {
    std::string text, expected;
  };
  for (const Case& c : std::vector<Case>{
           {"a,b,c,d\n", "expected the header"},
           {"sync_index,cam_id,frame_index,frame_time\n1,0,x,0.1\n", "line 2 is '1,0,x,0.1'"},
           {"sync_index,cam_id,frame_index,frame_time\n1,-1,0,0.1\n", "line 2"},
           {"sync_index,cam_id,frame_index,frame_time\n1,0,0,0.1\n1,0,1,0.2\n",
            "line 3 gives camera 0 a second frame"},
           {"sync_index,cam_id,frame_index,frame_time\n", "has no rows"}}) {
    WriteText(dir + "/t.csv", c.text);
    EXPECT_FALSE(ReadSyncCsv(dir + "/t.csv", &rows, &error)) << c.text;
    EXPECT_NE(error.find(c.expected), std::string::npos) << error;
  }
  WriteVideo(dir + "/cam_0.avi", 2, 0);
  WriteText(dir + "/timestamps.csv",
            "sync_index,cam_id,frame_index,frame_time\n0,0,0,0\n1,0,5,0.5\n0,1,0,0\n");
  EXPECT_FALSE(WriteRigSetFromVideos(dir, dir + "/out1", nullptr, &error));
  EXPECT_NE(error.find("no cam_1.mp4"), std::string::npos) << error;
  WriteText(dir + "/timestamps.csv",
            "sync_index,cam_id,frame_index,frame_time\n0,0,0,0\n1,0,5,0.5\n");  // 2 frames
  EXPECT_FALSE(WriteRigSetFromVideos(dir, dir + "/out2", nullptr, &error));
  EXPECT_NE(error.find("lists frames 0 to 5 but its frame 2 (frame_index 2) cannot be read"),
            std::string::npos)
      << error;
  EXPECT_FALSE(fs::exists(dir + "/out2"));  // no partial rig set
}

}  // namespace
}  // namespace raycal
