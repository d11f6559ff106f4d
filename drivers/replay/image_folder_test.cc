#include "drivers/replay/image_folder.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <stdlib.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <future>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

namespace raycal {
namespace {

class ImageFolderTest : public testing::Test {
 protected:
  void SetUp() override {
    std::string pattern = testing::TempDir() + "/image_folder_test.XXXXXX";
    ASSERT_NE(::mkdtemp(pattern.data()), nullptr);
    dir_ = pattern;
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  void WriteBytes(const std::string& name, const std::string& bytes) {
    std::ofstream(dir_ + "/" + name, std::ios::binary) << bytes;
  }

  std::string dir_;
};

TEST(ImageFileName, KnowsTheImageExtensionsInAnyCase) {
  EXPECT_TRUE(IsImageFileName("0000.png"));
  EXPECT_TRUE(IsImageFileName("left01.JPG"));
  EXPECT_TRUE(IsImageFileName("a.jpeg"));
  EXPECT_TRUE(IsImageFileName("frame.Pgm"));
  EXPECT_FALSE(IsImageFileName("session.json"));
  EXPECT_FALSE(IsImageFileName("0003.png.tmp.4242"));
  EXPECT_FALSE(IsImageFileName("png"));
  EXPECT_FALSE(IsImageFileName("notes.txt"));
}

TEST(ImageFileName, OrdersDigitRunsAsNumbers) {
  std::vector<std::string> names = {"img10.png", "10000.png", "img2.png", "9999.png",
                                    "b.png",     "img02.png", "a10b.png", "a9b.png",
                                    "0001.png",  "0000.png",  "a.png"};
  std::sort(names.begin(), names.end(), FileNameLess);
  const std::vector<std::string> expected = {"0000.png",  "0001.png", "9999.png", "10000.png",
                                             "a.png",     "a9b.png",  "a10b.png", "b.png",
                                             "img02.png", "img2.png", "img10.png"};
  EXPECT_EQ(names, expected);
  EXPECT_FALSE(FileNameLess("x.png", "x.png"));
  EXPECT_NE(FileNameLess("img02.png", "img2.png"), FileNameLess("img2.png", "img02.png"));
}

TEST_F(ImageFolderTest, ListsOnlyImagesDirectlyInTheFolderInOrder) {
  for (const char* name : {"img10.png", "img2.jpg", "img1.pgm", "session.json", "x.png.tmp.7"})
    WriteBytes(name, "x");
  std::filesystem::create_directories(dir_ + "/gt");
  WriteBytes("gt/img0.png", "x");
  std::filesystem::create_directories(dir_ + "/folder.png");
  std::vector<std::string> names;
  ASSERT_TRUE(ListImageFiles(dir_, &names).ok());
  EXPECT_EQ(names, (std::vector<std::string>{"img1.pgm", "img2.jpg", "img10.png"}));
}

TEST_F(ImageFolderTest, ListingAMissingFolderIsNotFound) {
  std::vector<std::string> names;
  const Status status = ListImageFiles(dir_ + "/absent", &names);
  EXPECT_EQ(status.code(), StatusCode::kNotFound);
  EXPECT_NE(status.message().find(dir_ + "/absent"), std::string::npos) << status.message();
}

TEST_F(ImageFolderTest, DropsAlphaAndKeepsColourExactly) {
  cv::Mat bgra(5, 7, CV_8UC4);
  cv::randu(bgra, 0, 256);
  ASSERT_TRUE(cv::imwrite(dir_ + "/bgra.png", bgra));
  cv::Mat image;
  ASSERT_TRUE(ReadFrameImage(dir_ + "/bgra.png", &image).ok());
  ASSERT_EQ(image.type(), CV_8UC3);
  for (int c = 0; c < 3; ++c) {
    cv::Mat expected, got;
    cv::extractChannel(bgra, expected, c);
    cv::extractChannel(image, got, c);
    EXPECT_EQ(cv::norm(expected, got, cv::NORM_INF), 0.0) << "channel " << c;
  }
}

TEST_F(ImageFolderTest, RefusesSixteenBitColourNamingTheFile) {
  cv::Mat colour16(4, 4, CV_16UC3, cv::Scalar(1000, 2000, 3000));
  ASSERT_TRUE(cv::imwrite(dir_ + "/deep.png", colour16));
  cv::Mat image;
  const Status status = ReadFrameImage(dir_ + "/deep.png", &image);
  EXPECT_EQ(status.code(), StatusCode::kUnsupported);
  EXPECT_NE(status.message().find("deep.png"), std::string::npos) << status.message();
}

TEST_F(ImageFolderTest, CorruptTruncatedAndMissingImagesNameTheFile) {
  WriteBytes("garbage.png", "this is not a PNG file at all");
  cv::Mat grey(64, 64, CV_8UC1);
  cv::randu(grey, 0, 256);
  std::vector<uchar> png;
  ASSERT_TRUE(cv::imencode(".png", grey, png));
  WriteBytes("truncated.png", std::string(png.begin(), png.begin() + png.size() / 2));
  cv::Mat image;
  for (const char* name : {"garbage.png", "truncated.png"}) {
    const Status status = ReadFrameImage(dir_ + "/" + name, &image);
    EXPECT_EQ(status.code(), StatusCode::kIoError) << name;
    EXPECT_NE(status.message().find(name), std::string::npos) << status.message();
  }
  const Status missing = ReadFrameImage(dir_ + "/absent.png", &image);
  EXPECT_EQ(missing.code(), StatusCode::kNotFound);
  EXPECT_NE(missing.message().find("absent.png"), std::string::npos) << missing.message();
}

TEST_F(ImageFolderTest, ListingRefusesAFifoNamedLikeAnImage) {
  WriteBytes("0000.png", "x");
  const std::string fifo = dir_ + "/0001.png";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  std::vector<std::string> names;
  const Status status = ListImageFiles(dir_, &names);
  EXPECT_EQ(status.code(), StatusCode::kIoError);
  EXPECT_NE(status.message().find(fifo), std::string::npos) << status.message();
  EXPECT_NE(status.message().find("FIFO"), std::string::npos) << status.message();
  EXPECT_TRUE(names.empty());
}

TEST_F(ImageFolderTest, ReadingAFifoIsRefusedWithoutWaitingForAWriter) {
  const std::string fifo = dir_ + "/frame.png";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  auto read = std::async(std::launch::async, [&] {
    cv::Mat image;
    return ReadFrameImage(fifo, &image);
  });
  if (read.wait_for(std::chrono::seconds(20)) != std::future_status::ready) {
    // A reader blocked in open(2) waits for a writer: be that writer, so that the test fails
    // instead of hanging.
    const int fd = ::open(fifo.c_str(), O_WRONLY | O_NONBLOCK);
    if (fd >= 0) ::close(fd);
    ADD_FAILURE() << "ReadFrameImage waited on a FIFO";
  }
  const Status status = read.get();
  EXPECT_EQ(status.code(), StatusCode::kIoError);
  EXPECT_NE(status.message().find(fifo), std::string::npos) << status.message();
  EXPECT_NE(status.message().find("regular file"), std::string::npos) << status.message();
}

TEST_F(ImageFolderTest, SymbolicLinksToImagesAreFrames) {
  WriteBytes("target.bin", "x");
  std::filesystem::create_symlink(dir_ + "/target.bin", dir_ + "/0000.png");
  std::vector<std::string> names;
  ASSERT_TRUE(ListImageFiles(dir_, &names).ok());
  EXPECT_EQ(names, std::vector<std::string>{"0000.png"});
}

// OpenCV chooses its decoder by a file's first bytes: a file named like a PNG, JPEG or PGM that
// is another format (here a real image of another format, and the DICOM-like bytes with which
// GDCM allocated 2.9 GB, found by fuzz/fuzz_image_folder) is refused before any decoder runs;
// the same images under their right names are read.
TEST_F(ImageFolderTest, AnImageWhoseBytesAreAnotherFormatThanItsNameIsRefused) {
  const cv::Mat grey(8, 8, CV_8UC1, cv::Scalar(128));
  std::vector<uchar> png, jpeg;
  ASSERT_TRUE(cv::imencode(".png", grey, png));
  ASSERT_TRUE(cv::imencode(".jpg", grey, jpeg));
  WriteBytes("jpeg.png", std::string(jpeg.begin(), jpeg.end()));
  WriteBytes("png.jpg", std::string(png.begin(), png.end()));
  WriteBytes("dicom.pgm", std::string(128, '\x07') + "DICM");
  for (const char* name : {"jpeg.png", "png.jpg", "dicom.pgm"}) {
    cv::Mat image;
    const Status status = ReadFrameImage(dir_ + "/" + name, &image);
    EXPECT_FALSE(status.ok()) << name;
    EXPECT_NE(status.message().find("is not the PNG, JPEG or PGM file its name says"),
              std::string::npos)
        << status.message();
  }
  WriteBytes("right.png", std::string(png.begin(), png.end()));
  WriteBytes("right.jpg", std::string(jpeg.begin(), jpeg.end()));
  for (const char* name : {"right.png", "right.jpg"}) {
    cv::Mat image;
    EXPECT_TRUE(ReadFrameImage(dir_ + "/" + name, &image).ok()) << name;
    EXPECT_EQ(image.size(), grey.size()) << name;
  }
}

}  // namespace
}  // namespace raycal
