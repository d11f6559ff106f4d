#include "calib/atomic_file.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <vector>

#include "calib/testing/dead_pid.h"

namespace raycal {
namespace {

TEST(AtomicFile, WritesReplacesAndReads) {
  const std::string dir = testing::TempDir() + "/atomic_file_test";
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/a.txt";
  std::string error;
  ASSERT_TRUE(WriteFileAtomically(path, "first", &error)) << error;
  ASSERT_TRUE(WriteFileAtomically(path, "second", &error)) << error;
  std::string content;
  ASSERT_TRUE(ReadFile(path, &content, &error)) << error;
  EXPECT_EQ(content, "second");
  for (const auto& entry : std::filesystem::directory_iterator(dir))
    EXPECT_EQ(entry.path().filename(), "a.txt") << "temporary file left behind";
  ASSERT_TRUE(RemoveFileDurably(path, &error)) << error;
  EXPECT_FALSE(std::filesystem::exists(path));
  EXPECT_TRUE(RemoveFileDurably(path, &error)) << "a missing file is not an error";
}

TEST(AtomicFile, NamesTheFileOnFailure) {
  std::string error;
  EXPECT_FALSE(WriteFileAtomically("/nonexistent-folder/x.txt", "x", &error));
  EXPECT_NE(error.find("/nonexistent-folder/x.txt"), std::string::npos) << error;
  std::string content;
  EXPECT_FALSE(ReadFile("/nonexistent-folder/y.txt", &content, &error));
  EXPECT_NE(error.find("/nonexistent-folder/y.txt"), std::string::npos) << error;
}

TEST(AtomicFile, AWriteRemovesTheTemporaryFilesOfDeadWritersOfItsTarget) {
  const std::string dir = testing::TempDir() + "/atomic_file_stale_" + std::to_string(::getpid());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/model.json";
  const pid_t dead = DeadPid();
  ASSERT_NE(::kill(dead, 0), 0);
  const std::string stale = path + ".tmp." + std::to_string(dead);
  const std::vector<std::string> kept = {
      path + ".tmp." + std::to_string(::getppid()),     // a live writer's
      path + ".tmp.12ab",                               // not a PID
      dir + "/other.json.tmp." + std::to_string(dead),  // another target's
      path + ".tmp.",
  };
  for (const std::string& file : kept) std::ofstream(file) << "x";
  std::ofstream(stale) << "half a model";
  std::string error;
  ASSERT_TRUE(WriteFileAtomically(path, "whole", &error)) << error;
  EXPECT_FALSE(std::filesystem::exists(stale));
  for (const std::string& file : kept) EXPECT_TRUE(std::filesystem::exists(file)) << file;
  std::string content;
  ASSERT_TRUE(ReadFile(path, &content, &error)) << error;
  EXPECT_EQ(content, "whole");
  std::filesystem::remove_all(dir);
}

TEST(AtomicFile, ReadsRegularFilesWithinTheBoundOnly) {
  const std::string dir = testing::TempDir() + "/atomic_file_read_" + std::to_string(::getpid());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  std::string content, error;
  EXPECT_FALSE(ReadFile("/dev/zero", &content, &error));
  EXPECT_EQ(error,
            "cannot read '/dev/zero': it is a character device, not a regular file; give the path "
            "of a file");
  EXPECT_FALSE(ReadFile(dir, &content, &error));
  EXPECT_NE(error.find("it is a folder"), std::string::npos) << error;
  const std::string fifo = dir + "/fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0644), 0);
  EXPECT_FALSE(ReadFile(fifo, &content, &error));  // returns at once: no writer is waited for
  EXPECT_NE(error.find("it is a FIFO"), std::string::npos) << error;
  const std::string path = dir + "/ten.txt";
  ASSERT_TRUE(WriteFileAtomically(path, "0123456789", &error)) << error;
  ASSERT_TRUE(ReadFile(path, &content, &error, 10)) << error;
  EXPECT_EQ(content, "0123456789");
  EXPECT_FALSE(ReadFile(path, &content, &error, 9));
  EXPECT_EQ(error, "cannot read '" + path +
                       "': it is 10 bytes, more than the 9 bytes raycal reads from one file");
  // A file whose size stat does not know (procfs reports 0) is read to its end.
  ASSERT_TRUE(ReadFile("/proc/self/status", &content, &error)) << error;
  EXPECT_NE(content.find("Pid:"), std::string::npos);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace raycal
