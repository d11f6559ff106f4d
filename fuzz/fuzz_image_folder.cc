// Fuzz target: an image of a plain image folder (drivers/replay/image_folder.h through
// acquire/captured_set.h): the bytes are written as img.png, img.pgm or img.jpg (by the first
// byte) in a folder without session.json, which ReadCapturedSet lists and decodes.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "acquire/captured_set.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string dir = [] {
    std::string pattern = "/tmp/raycal_fuzz_images.XXXXXX";
    if (::mkdtemp(pattern.data()) == nullptr) std::abort();
    static const std::string removed_at_exit = pattern;  // the folder is removed when the run ends
    std::atexit([] { std::filesystem::remove_all(removed_at_exit); });
    return pattern;
  }();
  if (size == 0) return 0;
  static const char* const kNames[] = {"/img.png", "/img.pgm", "/img.jpg"};
  for (const char* name : kNames) std::filesystem::remove(dir + name);
  const std::string path = dir + kNames[data[0] % 3];
  FILE* file = std::fopen(path.c_str(), "wb");
  if (file == nullptr) std::abort();
  if (size > 1 && std::fwrite(data + 1, 1, size - 1, file) != size - 1) std::abort();
  std::fclose(file);
  raycal::CapturedSet set;
  std::string error;
  if (!raycal::ReadCapturedSet(dir, &set, &error)) {
    if (error.find(path) == std::string::npos) {
      std::fprintf(stderr, "error without the image's name: '%s'\n", error.c_str());
      std::abort();
    }
    return 0;
  }
  cv::Mat image;
  if (set.frames.size() != 1 || !raycal::LoadFrame(set, 0, &image, &error)) std::abort();
  return 0;
}
