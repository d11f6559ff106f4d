// Fuzz target: a captured set's session.json (acquire/captured_set.h, docs/captured-set.md), read
// by ReadCapturedSet from a folder holding two valid 40x30 frames, 0000.png and 0001.png.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "acquire/captured_set.h"

namespace {

// The folder is removed when the run ends.
std::string MakeSetFolder() {
  std::string pattern = "/tmp/raycal_fuzz_session.XXXXXX";
  if (::mkdtemp(pattern.data()) == nullptr) std::abort();
  static const std::string removed_at_exit = pattern;
  std::atexit([] { std::filesystem::remove_all(removed_at_exit); });
  for (const char* name : {"/0000.png", "/0001.png"})
    if (!cv::imwrite(pattern + name, cv::Mat(30, 40, CV_8UC1, cv::Scalar(90)))) std::abort();
  return pattern;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string dir = MakeSetFolder();
  const std::string manifest = dir + "/session.json";
  FILE* file = std::fopen(manifest.c_str(), "wb");
  if (file == nullptr) std::abort();
  if (size > 0 && std::fwrite(data, 1, size, file) != size) std::abort();
  std::fclose(file);
  raycal::CapturedSet set;
  std::string error;
  if (!raycal::ReadCapturedSet(dir, &set, &error)) {
    // The manifest or a frame of the set is named.
    if (error.find(dir + "/") == std::string::npos) {
      std::fprintf(stderr, "error without the file's name: '%s'\n", error.c_str());
      std::abort();
    }
    return 0;
  }
  // What was read is usable: every frame loads, stored detections lie on the image.
  for (size_t i = 0; i < set.frames.size(); ++i) {
    cv::Mat image;
    if (!raycal::LoadFrame(set, i, &image, &error)) std::abort();
    if (set.frames[i].detection)
      for (const raycal::DetectedPoint& p : set.frames[i].detection->points)
        if (!raycal::PixelOnImage(p.pixel, set.width, set.height)) std::abort();
  }
  return 0;
}
