#include "acquire/captured_set.h"

#include <gtest/gtest.h>
#include <stdlib.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "calib/atomic_file.h"
#include "calib/testing/dead_pid.h"

namespace raycal {
namespace {

namespace fs = std::filesystem;

class CapturedSetTest : public testing::Test {
 protected:
  void SetUp() override {
    std::string pattern = testing::TempDir() + "/captured_set_test.XXXXXX";
    ASSERT_NE(::mkdtemp(pattern.data()), nullptr);
    root_ = pattern;
    dir_ = root_ + "/set";
  }
  void TearDown() override { fs::remove_all(root_); }

  static cv::Mat RandomImage(int type, int width = 40, int height = 30) {
    cv::Mat image(height, width, type);
    cv::randu(image, 0, CV_MAT_DEPTH(type) == CV_16U ? 65536 : 256);
    return image;
  }

  static SourceInfo Camera() {
    SourceInfo source;
    source.driver = "v4l2";
    source.device_id = "/dev/video0";
    source.uri = "v4l2:/dev/video0";
    source.width = 40;
    source.height = 30;
    source.pixel_format = "GREY";
    source.exposure_us = 8000.0;  // gain stays unknown (NaN)
    source.frames_per_second = 30.0;
    source.exposure_mode = kExposureLocked;
    return source;
  }

  // A set of `count` random grey frames with detections; returns the images written.
  std::vector<cv::Mat> WriteSet(int count) {
    std::string error;
    auto writer = CapturedSetWriter::Create(dir_, Camera(), "checkerboard:4x3:0.02", &error);
    EXPECT_NE(writer, nullptr) << error;
    std::vector<cv::Mat> images;
    for (int i = 0; i < count; ++i) {
      images.push_back(RandomImage(CV_8UC1));
      FrameRecord record;
      record.timestamp_ns = 1'000'000'000LL * i + 17;
      record.accept_reason = "key";
      if (i % 2 == 1) record.detection = Detection{{{0, {1.25, 2.5}}, {11, {39.0, 29.0}}}};
      EXPECT_TRUE(writer->AddFrame(images.back(), record, &error)) << error;
    }
    return images;
  }

  std::string ReadError(const std::string& dir) {
    CapturedSet set;
    std::string error;
    EXPECT_FALSE(ReadCapturedSet(dir, &set, &error)) << "read a bad set";
    return error;
  }

  nlohmann::json Manifest() {
    std::string content, error;
    EXPECT_TRUE(ReadFile(dir_ + "/session.json", &content, &error)) << error;
    return nlohmann::json::parse(content);
  }

  void WriteManifest(const nlohmann::json& manifest) {
    std::string error;
    ASSERT_TRUE(WriteFileAtomically(dir_ + "/session.json", manifest.dump(), &error)) << error;
  }

  std::string root_;
  std::string dir_;
};

bool SameBytes(const cv::Mat& a, const cv::Mat& b) {
  return a.type() == b.type() && a.size() == b.size() && cv::norm(a, b, cv::NORM_INF) == 0.0;
}

#define EXPECT_MENTIONS(text, part) \
  EXPECT_NE(std::string(text).find(part), std::string::npos) << (text)

// Sets written before the frame rate, exposure mode and trigger were recorded stay readable.
TEST_F(CapturedSetTest, ASetWithoutTheLaterSourceFieldsReadsThemAsUnknown) {
  WriteSet(1);
  nlohmann::json manifest = Manifest();
  for (const char* key : {"frames_per_second", "exposure_mode", "trigger"}) {
    ASSERT_TRUE(manifest["source"].contains(key)) << key;
    manifest["source"].erase(key);
  }
  WriteManifest(manifest);
  CapturedSet set;
  std::string error;
  ASSERT_TRUE(ReadCapturedSet(dir_, &set, &error)) << error;
  EXPECT_TRUE(std::isnan(set.source.frames_per_second));
  EXPECT_EQ(set.source.exposure_mode, "");
  EXPECT_EQ(set.source.exposure_us, 8000.0);

  manifest["source"]["exposure_mode"] = "sometimes";
  WriteManifest(manifest);
  EXPECT_MENTIONS(ReadError(dir_), "source.exposure_mode is 'sometimes', expected \"manual\"");
}

TEST_F(CapturedSetTest, WritesAndReadsBackEveryField) {
  const std::vector<cv::Mat> images = WriteSet(3);
  CapturedSet set;
  std::string error;
  ASSERT_TRUE(ReadCapturedSet(dir_, &set, &error)) << error;
  EXPECT_FALSE(set.is_plain_folder);
  EXPECT_EQ(set.version, kCapturedSetVersion);
  EXPECT_EQ(set.board_spec, "checkerboard:4x3:0.02");
  EXPECT_EQ(set.width, 40);
  EXPECT_EQ(set.height, 30);
  EXPECT_EQ(set.source.driver, "v4l2");
  EXPECT_EQ(set.source.device_id, "/dev/video0");
  EXPECT_EQ(set.source.uri, "v4l2:/dev/video0");
  EXPECT_EQ(set.source.pixel_format, "GREY");
  EXPECT_EQ(set.source.width, 40);
  EXPECT_EQ(set.source.exposure_us, 8000.0);
  EXPECT_TRUE(std::isnan(set.source.gain_db));
  EXPECT_EQ(set.source.frames_per_second, 30.0);
  EXPECT_EQ(set.source.exposure_mode, kExposureLocked);
  EXPECT_EQ(set.source.trigger, "");
  ASSERT_EQ(set.frames.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(set.frames[i].file, "000" + std::to_string(i) + ".png");
    EXPECT_EQ(set.frames[i].timestamp_ns, 1'000'000'000LL * static_cast<int64_t>(i) + 17);
    EXPECT_EQ(set.frames[i].accept_reason, "key");
    EXPECT_EQ(set.frames[i].detection.has_value(), i == 1);
    cv::Mat image;
    ASSERT_TRUE(LoadFrame(set, i, &image, &error)) << error;
    EXPECT_TRUE(SameBytes(image, images[i])) << i;
  }
  const Detection& detection = *set.frames[1].detection;
  ASSERT_EQ(detection.points.size(), 2u);
  EXPECT_EQ(detection.points[1].point_id, 11);
  EXPECT_EQ(detection.points[0].pixel, Eigen::Vector2d(1.25, 2.5));
  cv::Mat image;
  EXPECT_FALSE(LoadFrame(set, 3, &image, &error));
  EXPECT_MENTIONS(error, "no frame 3");

  const nlohmann::json manifest = Manifest();
  EXPECT_EQ(manifest["format"], "raycal-captured-set");
  EXPECT_EQ(manifest["version"], 1);
  EXPECT_TRUE(manifest["source"]["gain_db"].is_null());
  EXPECT_EQ(manifest["image_size"], nlohmann::json::array({40, 30}));
  EXPECT_TRUE(manifest["frames"][0]["detection"].is_null());
  EXPECT_EQ(manifest["frames"][1]["detection"]["points"][1],
            nlohmann::json::array({11, 39.0, 29.0}));
}

TEST_F(CapturedSetTest, KeepsSixteenBitAndColourFramesExactly) {
  for (int type : {CV_16UC1, CV_8UC3}) {
    dir_ = root_ + "/type" + std::to_string(type);
    std::string error;
    auto writer = CapturedSetWriter::Create(dir_, {}, "", &error);
    ASSERT_NE(writer, nullptr) << error;
    const cv::Mat written = RandomImage(type);
    ASSERT_TRUE(writer->AddFrame(written, {}, &error)) << error;
    CapturedSet set;
    ASSERT_TRUE(ReadCapturedSet(dir_, &set, &error)) << error;
    EXPECT_TRUE(set.board_spec.empty());
    EXPECT_TRUE(set.source.driver.empty());
    EXPECT_TRUE(Manifest()["source"].is_null()) << "no source is written as null";
    cv::Mat image;
    ASSERT_TRUE(LoadFrame(set, 0, &image, &error)) << error;
    EXPECT_TRUE(SameBytes(image, written)) << type;
  }
}

TEST_F(CapturedSetTest, OpenResumesASet) {
  WriteSet(2);
  std::string error;
  auto writer = CapturedSetWriter::Open(dir_, &error);
  ASSERT_NE(writer, nullptr) << error;
  EXPECT_EQ(writer->set().frames.size(), 2u);
  EXPECT_EQ(writer->set().board_spec, "checkerboard:4x3:0.02");
  const cv::Mat third = RandomImage(CV_8UC1);
  FrameRecord resumed;
  resumed.accept_reason = "resumed";
  ASSERT_TRUE(writer->AddFrame(third, resumed, &error)) << error;
  EXPECT_EQ(writer->set().frames.back().file, "0002.png");
  CapturedSet set;
  ASSERT_TRUE(ReadCapturedSet(dir_, &set, &error)) << error;
  ASSERT_EQ(set.frames.size(), 3u);
  EXPECT_EQ(set.frames[2].accept_reason, "resumed");
  EXPECT_EQ(set.source.driver, "v4l2");
  cv::Mat image;
  ASSERT_TRUE(LoadFrame(set, 2, &image, &error)) << error;
  EXPECT_TRUE(SameBytes(image, third));
}

// Temporary files follow atomic_file's rule: a dead writer's are removed, a live one's are kept.
TEST_F(CapturedSetTest, OpenRemovesWhatAnInterruptedWriteLeftAndNothingElse) {
  WriteSet(2);
  const cv::Mat orphan = RandomImage(CV_8UC1);
  ASSERT_TRUE(cv::imwrite(dir_ + "/0002.png", orphan));  // image written, manifest not yet
  const std::string dead = std::to_string(DeadPid()), live = std::to_string(::getppid());
  std::ofstream(dir_ + "/0002.png.tmp." + dead) << "part";
  std::ofstream(dir_ + "/session.json.tmp." + dead) << "{\"for";
  std::ofstream(dir_ + "/0002.png.tmp." + live) << "being written";
  std::ofstream(dir_ + "/session.json.tmp." + live) << "{\"being";
  std::ofstream(dir_ + "/notes.txt") << "the user's";
  ASSERT_TRUE(cv::imwrite(dir_ + "/0007.png", orphan));
  std::string error;
  ASSERT_NE(CapturedSetWriter::Open(dir_, &error), nullptr) << error;
  EXPECT_FALSE(fs::exists(dir_ + "/0002.png"));
  EXPECT_FALSE(fs::exists(dir_ + "/0002.png.tmp." + dead));
  EXPECT_FALSE(fs::exists(dir_ + "/session.json.tmp." + dead));
  EXPECT_TRUE(fs::exists(dir_ + "/0002.png.tmp." + live));
  EXPECT_TRUE(fs::exists(dir_ + "/session.json.tmp." + live));
  EXPECT_TRUE(fs::exists(dir_ + "/notes.txt"));
  EXPECT_TRUE(fs::exists(dir_ + "/0007.png"));
  EXPECT_TRUE(fs::exists(dir_ + "/0001.png"));
}

TEST_F(CapturedSetTest, RemoveLastFrameUndoesAnAddFrame) {
  WriteSet(2);
  std::string error;
  auto writer = CapturedSetWriter::Open(dir_, &error);
  ASSERT_NE(writer, nullptr) << error;
  ASSERT_TRUE(writer->RemoveLastFrame(&error)) << error;
  EXPECT_FALSE(fs::exists(dir_ + "/0001.png"));
  CapturedSet set;
  ASSERT_TRUE(ReadCapturedSet(dir_, &set, &error)) << error;
  ASSERT_EQ(set.frames.size(), 1u);
  // The number of an undone frame is used again.
  ASSERT_TRUE(writer->AddFrame(RandomImage(CV_8UC1), {}, &error)) << error;
  EXPECT_EQ(writer->set().frames.back().file, "0001.png");
  ASSERT_TRUE(writer->RemoveLastFrame(&error)) << error;
  ASSERT_TRUE(writer->RemoveLastFrame(&error)) << error;
  EXPECT_FALSE(writer->RemoveLastFrame(&error));
  EXPECT_MENTIONS(error, "no frame to remove");
  // An emptied set takes a first frame of any size again.
  ASSERT_TRUE(writer->AddFrame(RandomImage(CV_8UC1, 8, 6), {}, &error)) << error;
  ASSERT_TRUE(ReadCapturedSet(dir_, &set, &error)) << error;
  EXPECT_EQ(set.width, 8);
  EXPECT_EQ(set.frames.size(), 1u);
}

TEST_F(CapturedSetTest, AddFrameStoresItsDetectionAndChecksIt) {
  WriteSet(1);
  std::string error;
  auto writer = CapturedSetWriter::Open(dir_, &error);
  ASSERT_NE(writer, nullptr) << error;
  FrameRecord found, not_found, unordered;
  found.detection = Detection{{{3, {5.0, 6.0}}}};
  not_found.detection = Detection{};  // searched, not found
  unordered.detection = Detection{{{5, {1.0, 1.0}}, {5, {2.0, 2.0}}}};
  ASSERT_TRUE(writer->AddFrame(RandomImage(CV_8UC1), found, &error)) << error;
  ASSERT_TRUE(writer->AddFrame(RandomImage(CV_8UC1), not_found, &error)) << error;
  EXPECT_FALSE(writer->AddFrame(RandomImage(CV_8UC1), unordered, &error));
  EXPECT_MENTIONS(error, "order");
  CapturedSet set;
  ASSERT_TRUE(ReadCapturedSet(dir_, &set, &error)) << error;
  ASSERT_EQ(set.frames.size(), 3u) << "a refused detection changed the set";
  EXPECT_FALSE(set.frames[0].detection.has_value());  // WriteSet's first frame: not searched
  ASSERT_TRUE(set.frames[1].detection.has_value());
  EXPECT_EQ(set.frames[1].detection->points[0].point_id, 3);
  ASSERT_TRUE(set.frames[2].detection.has_value());
  EXPECT_FALSE(set.frames[2].detection->found());
  EXPECT_FALSE(fs::exists(dir_ + "/0003.png"));
}

TEST_F(CapturedSetTest, AddFrameRefusesWhatASetCannotHold) {
  WriteSet(1);
  std::string error;
  auto writer = CapturedSetWriter::Open(dir_, &error);
  ASSERT_NE(writer, nullptr) << error;
  EXPECT_FALSE(writer->AddFrame(RandomImage(CV_8UC1, 41, 30), {}, &error));
  EXPECT_MENTIONS(error, "41x30");
  EXPECT_MENTIONS(error, "40x30");
  EXPECT_FALSE(writer->AddFrame(cv::Mat(), {}, &error));
  EXPECT_MENTIONS(error, "empty");
  EXPECT_FALSE(writer->AddFrame(cv::Mat(30, 40, CV_32FC1, cv::Scalar(0.5)), {}, &error));
  EXPECT_MENTIONS(error, "CV_32FC1");
  FrameRecord off_board;
  off_board.detection = Detection{{{99, {1.0, 1.0}}}};
  EXPECT_FALSE(writer->AddFrame(RandomImage(CV_8UC1), off_board, &error));
  EXPECT_MENTIONS(error, "99");
  CapturedSet set;
  ASSERT_TRUE(ReadCapturedSet(dir_, &set, &error)) << error;
  EXPECT_EQ(set.frames.size(), 1u);
  EXPECT_FALSE(fs::exists(dir_ + "/0001.png"));
}

TEST_F(CapturedSetTest, CreateRefusesAUsedFolderAndABadBoard) {
  WriteSet(1);
  std::string error;
  EXPECT_EQ(CapturedSetWriter::Create(dir_, {}, "", &error), nullptr);
  EXPECT_MENTIONS(error, "not empty");
  EXPECT_EQ(CapturedSetWriter::Create(root_ + "/other", {}, "checkerboard:banana", &error),
            nullptr);
  EXPECT_MENTIONS(error, "banana");
  EXPECT_FALSE(fs::exists(root_ + "/other"));
  fs::create_directories(root_ + "/empty");
  EXPECT_NE(CapturedSetWriter::Create(root_ + "/empty", {}, "", &error), nullptr) << error;
}

TEST_F(CapturedSetTest, ReadsAPlainFolderOfImagesInNameOrder) {
  fs::create_directories(dir_ + "/gt");
  const cv::Mat a = RandomImage(CV_8UC1), b = RandomImage(CV_8UC1), c = RandomImage(CV_8UC1);
  ASSERT_TRUE(cv::imwrite(dir_ + "/img10.png", c));
  ASSERT_TRUE(cv::imwrite(dir_ + "/img9.pgm", b));
  ASSERT_TRUE(cv::imwrite(dir_ + "/img1.png", a));
  ASSERT_TRUE(cv::imwrite(dir_ + "/gt/other_size.png", RandomImage(CV_8UC1, 5, 5)));
  std::ofstream(dir_ + "/calibration.yml") << "not an image";
  CapturedSet set;
  std::string error;
  ASSERT_TRUE(ReadCapturedSet(dir_, &set, &error)) << error;
  EXPECT_TRUE(set.is_plain_folder);
  EXPECT_TRUE(set.board_spec.empty());
  EXPECT_TRUE(set.source.driver.empty());
  EXPECT_EQ(set.width, 40);
  EXPECT_EQ(set.height, 30);
  ASSERT_EQ(set.frames.size(), 3u);
  EXPECT_EQ(set.frames[0].file, "img1.png");
  EXPECT_EQ(set.frames[1].file, "img9.pgm");
  EXPECT_EQ(set.frames[2].file, "img10.png");
  EXPECT_FALSE(set.frames[0].detection.has_value());
  cv::Mat image;
  ASSERT_TRUE(LoadFrame(set, 1, &image, &error)) << error;
  EXPECT_TRUE(SameBytes(image, b));
  EXPECT_EQ(CapturedSetWriter::Open(dir_, &error), nullptr);
  EXPECT_MENTIONS(error, "plain image folder");
}

TEST_F(CapturedSetTest, PlainFolderErrorsNameTheProblem) {
  EXPECT_MENTIONS(ReadError(root_ + "/absent"), "is not a folder");
  fs::create_directories(dir_);
  EXPECT_MENTIONS(ReadError(dir_), "neither session.json nor any PNG, JPEG or PGM image");
  ASSERT_TRUE(cv::imwrite(dir_ + "/a.png", RandomImage(CV_8UC1)));
  ASSERT_TRUE(cv::imwrite(dir_ + "/b.png", RandomImage(CV_8UC1, 20, 30)));
  const std::string mixed = ReadError(dir_);
  EXPECT_MENTIONS(mixed, "b.png' is 20x30");
  EXPECT_MENTIONS(mixed, "a.png' is 40x30");
}

TEST_F(CapturedSetTest, ManifestErrorsNameTheFileAndTheProblem) {
  WriteSet(3);
  const nlohmann::json good = Manifest();
  const std::string manifest_path = dir_ + "/session.json";
  std::string error;

  const std::string text = good.dump(2);
  ASSERT_TRUE(WriteFileAtomically(manifest_path, text.substr(0, text.size() / 2), &error));
  std::string problem = ReadError(dir_);
  EXPECT_MENTIONS(problem, manifest_path);
  EXPECT_MENTIONS(problem, "truncated");

  nlohmann::json bad = good;
  bad["version"] = 2;
  WriteManifest(bad);
  problem = ReadError(dir_);
  EXPECT_MENTIONS(problem, manifest_path);
  EXPECT_MENTIONS(problem, "version is 2");

  bad = good;
  bad["format"] = "something-else";
  WriteManifest(bad);
  EXPECT_MENTIONS(ReadError(dir_), "format is 'something-else'");

  bad = good;
  bad["frames"][1].erase("timestamp_ns");
  WriteManifest(bad);
  EXPECT_MENTIONS(ReadError(dir_), "frames[1].timestamp_ns is missing");

  bad = good;
  bad["frames"][2]["detection"]["points"][0] = "corner";
  WriteManifest(bad);
  EXPECT_MENTIONS(ReadError(dir_), "frames[2].detection.points[0] is not [id, u, v]");

  bad = good;
  bad["frames"][0]["file"] = "../escape.png";
  WriteManifest(bad);
  EXPECT_MENTIONS(ReadError(dir_), "frames[0].file '../escape.png'");

  bad = good;
  bad["board"] = "checkerboard:4x3";
  WriteManifest(bad);
  EXPECT_MENTIONS(ReadError(dir_), "board is not a board SPEC");

  WriteManifest(good);
  fs::remove(dir_ + "/0001.png");
  problem = ReadError(dir_);
  EXPECT_MENTIONS(problem, dir_ + "/0001.png");
  EXPECT_MENTIONS(problem, "does not exist");

  std::ofstream(dir_ + "/0001.png", std::ios::binary) << "\x89PNG\r\n\x1a\n broken";
  problem = ReadError(dir_);
  EXPECT_MENTIONS(problem, dir_ + "/0001.png");
  EXPECT_MENTIONS(problem, "corrupt");

  ASSERT_TRUE(cv::imwrite(dir_ + "/0001.png", RandomImage(CV_8UC1, 40, 31)));
  problem = ReadError(dir_);
  EXPECT_MENTIONS(problem, dir_ + "/0001.png' is 40x31");
  EXPECT_MENTIONS(problem, "40x30");

  ASSERT_TRUE(cv::imwrite(dir_ + "/0001.png", RandomImage(CV_8UC1)));
  CapturedSet set;
  EXPECT_TRUE(ReadCapturedSet(dir_, &set, &error)) << error;
}

TEST_F(CapturedSetTest, ManifestNumbersOfTheWrongTypeOrRangeNameTheField) {
  WriteSet(3);
  const std::string manifest_path = dir_ + "/session.json";
  const std::string good = Manifest().dump();
  // Writes the good manifest with `from` replaced by `to`.
  auto write_with = [&](const std::string& from, const std::string& to) {
    std::string text = good, error;
    const size_t at = text.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    if (at != std::string::npos) text.replace(at, from.size(), to);
    EXPECT_TRUE(WriteFileAtomically(manifest_path, text, &error)) << error;
  };
  auto read_with = [&](const std::string& from, const std::string& to) {
    write_with(from, to);
    return ReadError(dir_);
  };
  // A number beyond a double: nlohmann refuses it while parsing, before any field is read.
  std::string problem = read_with("\"exposure_us\":8000.0", "\"exposure_us\":1e999");
  EXPECT_MENTIONS(problem, "captured set manifest '" + manifest_path +
                               "': source.exposure_us is 1e999, a number out of range");
  problem = read_with("\"exposure_us\":8000.0", "\"exposure_us\":\"fast\"");
  EXPECT_MENTIONS(problem, "source.exposure_us is \"fast\", expected a number or null");
  problem = read_with("\"image_size\":[40,30]", "\"image_size\":[10000000000,30]");
  EXPECT_MENTIONS(
      problem, "image_size[0] (width, pixels) is 10000000000, expected an integer from 0 to 65536");
  problem = read_with("\"timestamp_ns\":17", "\"timestamp_ns\":18446744073709551615");
  EXPECT_MENTIONS(problem,
                  "frames[0].timestamp_ns is 18446744073709551615, expected an integer from");
  problem = read_with("\"width\":40", "\"width\":4.5");
  EXPECT_MENTIONS(problem, "source.width is 4.5, expected an integer from 0 to 2147483647");
  problem = read_with("\"image_size\":[40,30]", "\"image_size\":[40.5,30]");
  EXPECT_MENTIONS(problem, "image_size[0] (width, pixels) is 40.5, expected an integer from 0");
  problem = read_with("[0,1.25,2.5]", "[4294967296,1.25,2.5]");
  EXPECT_MENTIONS(
      problem,
      "frames[1].detection.points[0][0] (the point id) is 4294967296, expected an integer");
  problem = read_with("\"frames\":[", "\"frames\":[[[[[");
  EXPECT_MENTIONS(problem, "is not JSON: a syntax error at line 1");
  // Integers written as integral numbers, as writers that keep every number a double do, are
  // those integers.
  write_with("\"image_size\":[40,30]", "\"image_size\":[40.0,3.0e1]");
  CapturedSet set;
  std::string error;
  ASSERT_TRUE(ReadCapturedSet(dir_, &set, &error)) << error;
  EXPECT_EQ(set.width, 40);
  EXPECT_EQ(set.height, 30);
}

TEST_F(CapturedSetTest, StoredDetectionsOffTheImageAreRefused) {
  WriteSet(3);
  nlohmann::json bad = Manifest();
  bad["frames"][1]["detection"]["points"][0] = {0, -50.0, 2.5};
  WriteManifest(bad);
  EXPECT_MENTIONS(
      ReadError(dir_),
      "frames[1].detection has point 0 at (-50.000000, 2.500000) px, off the 40x30 image");
  bad["frames"][1]["detection"]["points"][0] = {0, 39.5, 29.5};  // the far edge of the last pixel
  WriteManifest(bad);
  CapturedSet set;
  std::string error;
  EXPECT_TRUE(ReadCapturedSet(dir_, &set, &error)) << error;
  bad["frames"][1]["detection"]["points"][0] = {0, 39.5, 29.51};
  WriteManifest(bad);
  EXPECT_MENTIONS(ReadError(dir_), "off the 40x30 image");

  fs::remove_all(dir_);
  WriteSet(1);
  auto writer = CapturedSetWriter::Open(dir_, &error);
  ASSERT_NE(writer, nullptr) << error;
  FrameRecord record;
  record.detection = Detection{{{3, {5.0, -1.0}}}};
  EXPECT_FALSE(writer->AddFrame(RandomImage(CV_8UC1), record, &error));
  EXPECT_MENTIONS(error, "off the 40x30 image");
}

TEST_F(CapturedSetTest, AManifestThatIsNotARegularFileOrTooLargeIsRefusedUnread) {
  WriteSet(1);
  const std::string manifest_path = dir_ + "/session.json";
  fs::remove(manifest_path);
  fs::create_symlink("/dev/zero", manifest_path);
  EXPECT_MENTIONS(ReadError(dir_), "cannot read '" + manifest_path +
                                       "': it is a character device, not a regular file");
  fs::remove(manifest_path);
  ASSERT_EQ(::mkfifo(manifest_path.c_str(), 0644), 0);  // opening it must not wait for a writer
  EXPECT_MENTIONS(ReadError(dir_), "it is a FIFO, not a regular file");
  fs::remove(manifest_path);
  std::ofstream(manifest_path).close();
  fs::resize_file(manifest_path, kMaxManifestBytes + 1);  // sparse: nothing is written
  EXPECT_MENTIONS(ReadError(dir_),
                  "cannot read '" + manifest_path +
                      "': it is 67108865 bytes, more than the 64 MiB raycal reads from one file");
}

}  // namespace
}  // namespace raycal
