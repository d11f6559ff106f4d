#include "drivers/replay/image_folder.h"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <opencv2/core/check.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <system_error>

namespace raycal {
namespace {

bool IsDigit(char c) { return std::isdigit(static_cast<unsigned char>(c)) != 0; }

size_t DigitRunEnd(const std::string& s, size_t begin) {
  while (begin < s.size() && IsDigit(s[begin])) ++begin;
  return begin;
}

// What a file that is not a regular one is, for messages; "" for regular files and folders.
std::string NonRegularKind(std::filesystem::file_type type) {
  switch (type) {
    case std::filesystem::file_type::regular:
    case std::filesystem::file_type::directory:
      return "";
    case std::filesystem::file_type::fifo:
      return "a FIFO";
    case std::filesystem::file_type::socket:
      return "a socket";
    case std::filesystem::file_type::character:
      return "a character device";
    case std::filesystem::file_type::block:
      return "a block device";
    case std::filesystem::file_type::not_found:
      return "a symbolic link to nothing";
    default:
      return "not a regular file";
  }
}

Status NotAFrame(const std::string& path, const std::string& kind) {
  return Status(StatusCode::kIoError, "image '" + path + "' is " + kind +
                                          ", not a regular file; only regular files are frames: "
                                          "remove it or replace it with the image file");
}

// The file name's extension in lower case, with its dot (".png").
std::string LowerExtension(const std::string& name) {
  std::string extension = std::filesystem::path(name).extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return extension;
}

}  // namespace

bool IsImageFileName(const std::string& name) {
  const std::string extension = LowerExtension(name);
  return extension == ".png" || extension == ".jpg" || extension == ".jpeg" || extension == ".pgm";
}

bool FileNameLess(const std::string& a, const std::string& b) {
  size_t i = 0;
  size_t j = 0;
  while (i < a.size() && j < b.size()) {
    if (IsDigit(a[i]) && IsDigit(b[j])) {
      const size_t a_end = DigitRunEnd(a, i);
      const size_t b_end = DigitRunEnd(b, j);
      while (i + 1 < a_end && a[i] == '0') ++i;
      while (j + 1 < b_end && b[j] == '0') ++j;
      if (a_end - i != b_end - j) return a_end - i < b_end - j;
      if (const int c = a.compare(i, a_end - i, b, j, b_end - j); c != 0) return c < 0;
      i = a_end;
      j = b_end;
    } else {
      if (a[i] != b[j]) return static_cast<unsigned char>(a[i]) < static_cast<unsigned char>(b[j]);
      ++i;
      ++j;
    }
  }
  if (i == a.size() && j == b.size()) return a < b;
  return i == a.size();
}

Status ListImageFiles(const std::string& dir, std::vector<std::string>* names) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) {
    return Status(StatusCode::kNotFound, "'" + dir + "' is not a folder");
  }
  std::vector<std::string> found;
  std::filesystem::directory_iterator it(dir, ec);
  for (; !ec && it != std::filesystem::directory_iterator(); it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (!IsImageFileName(name)) continue;
    // The type of what a symbolic link points to; a subfolder named like an image is not a frame.
    std::error_code type_ec;
    const std::filesystem::file_type type = it->status(type_ec).type();
    if (type == std::filesystem::file_type::directory) continue;
    if (const std::string kind = NonRegularKind(type); !kind.empty()) {
      return NotAFrame(it->path().string(), kind);
    }
    found.push_back(name);
  }
  if (ec) {
    return Status(StatusCode::kIoError, "cannot list folder '" + dir + "': " + ec.message());
  }
  std::sort(found.begin(), found.end(), FileNameLess);
  *names = std::move(found);
  return Status::Ok();
}

namespace {

// Whether the file's first bytes are those of the format its extension names (IsImageFileName):
// PNG's 8-byte signature, JPEG's FF D8 FF, or a binary or text PGM's "P5" / "P2".
bool SignatureMatchesName(const std::string& path) {
  const std::string extension = LowerExtension(path);
  unsigned char head[8] = {};
  std::FILE* file = std::fopen(path.c_str(), "rb");
  if (file == nullptr) return false;
  const size_t n = std::fread(head, 1, sizeof head, file);
  std::fclose(file);
  if (extension == ".png") {
    static const unsigned char kPng[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    return n == 8 && std::equal(head, head + 8, kPng);
  }
  if (extension == ".jpg" || extension == ".jpeg") {
    return n >= 3 && head[0] == 0xff && head[1] == 0xd8 && head[2] == 0xff;
  }
  if (extension == ".pgm") return n >= 2 && head[0] == 'P' && (head[1] == '5' || head[1] == '2');
  return false;
}

}  // namespace

Status ReadFrameImage(const std::string& path, cv::Mat* image) {
  std::error_code ec;
  const std::filesystem::file_status status = std::filesystem::status(path, ec);
  if (!std::filesystem::exists(status)) {
    return Status(StatusCode::kNotFound, "image '" + path + "' does not exist");
  }
  // Reading a FIFO would wait for a writer forever, a device could deliver without end.
  if (!std::filesystem::is_regular_file(status)) {
    const std::string kind = NonRegularKind(status.type());
    return NotAFrame(path, kind.empty() ? "a folder" : kind);
  }
  // OpenCV picks its decoder by the file's first bytes, not its name, among every format it was
  // built with: a file named .png that starts like a DICOM file went to GDCM, which allocated
  // 2.9 GB for it (found by fuzz/fuzz_image_folder). Only the formats the name promises are read.
  if (!SignatureMatchesName(path)) {
    return Status(StatusCode::kIoError,
                  "image '" + path +
                      "' is not the PNG, JPEG or PGM file its name says (its first bytes are "
                      "another format's); replace or delete it");
  }
  cv::Mat raw;
  // OpenCV's decoders report most damage by returning an empty image, a few by throwing; both
  // become the same Status, as no exception may leave a driver.
  try {
    raw = cv::imread(path, cv::IMREAD_UNCHANGED);
  } catch (const std::exception&) {
    raw.release();
  }
  if (raw.empty()) {
    return Status(StatusCode::kIoError, "image '" + path +
                                            "' is unreadable or corrupt (not a whole PNG, JPEG "
                                            "or PGM file); replace or delete it");
  }
  const int type = raw.type();
  if (type == CV_8UC1 || type == CV_16UC1 || type == CV_8UC3) {
    *image = raw;
  } else if (type == CV_8UC4) {
    cv::cvtColor(raw, *image, cv::COLOR_BGRA2BGR);
  } else {
    return Status(StatusCode::kUnsupported,
                  "image '" + path + "' has pixels of type " + cv::typeToString(type) +
                      "; raycal reads 8-bit grey, 16-bit grey and 8-bit colour: convert it");
  }
  return Status::Ok();
}

}  // namespace raycal
