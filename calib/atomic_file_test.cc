#include "calib/atomic_file.h"

#include <gtest/gtest.h>

#include <filesystem>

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

}  // namespace
}  // namespace raycal
