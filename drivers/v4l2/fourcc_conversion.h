// Converts one frame in a camera's native memory layout, named by its V4L2 fourcc, to the images
// the detectors take (drivers/frame_source.h Frame: CV_8UC1 mono or CV_8UC3 BGR).
//
// Shared by the V4L2 backend and the libcamera backend: libcamera's PixelFormat codes are DRM
// fourccs, which that backend maps to the V4L2 code of the same memory layout before calling here.
//
// Layouts (V4L2 names; one plane, rows `bytes_per_line` apart, which may exceed the pixel row):
//   GREY  8-bit luma.                  YUYV  Y0 U Y1 V per pixel pair (BT.601, limited range).
//   RGB3  R G B bytes (V4L2 RGB24).    BGR3  B G R bytes (V4L2 BGR24).
//   NV12  luma plane, then interleaved U V at half resolution, same row pitch.
//   MJPG  one JPEG image in `bytes_used` bytes (cv::imdecode); one without its end marker is
//         a frame cut short, kIncompleteFrame.
//   BA81 GBRG GRBG RGGB  8-bit Bayer mosaics (debayered by OpenCV's bilinear demosaic).
// Mono output of a colour format is its luma: the Y samples themselves for YUYV and NV12 (exact,
// no round trip through BGR), OpenCV's BGR->grey weights otherwise.
#ifndef RAYCAL_DRIVERS_V4L2_FOURCC_CONVERSION_H_
#define RAYCAL_DRIVERS_V4L2_FOURCC_CONVERSION_H_

#include <cstddef>
#include <cstdint>
#include <string>

#include <opencv2/core/mat.hpp>

#include "drivers/status.h"

namespace raycal {

enum class OutputColor {
  kMono,  // CV_8UC1
  kBgr,   // CV_8UC3, B G R
};

constexpr uint32_t MakeFourcc(char a, char b, char c, char d) {
  return static_cast<uint32_t>(static_cast<uint8_t>(a)) |
         static_cast<uint32_t>(static_cast<uint8_t>(b)) << 8 |
         static_cast<uint32_t>(static_cast<uint8_t>(c)) << 16 |
         static_cast<uint32_t>(static_cast<uint8_t>(d)) << 24;
}

// "YUYV" for MakeFourcc('Y','U','Y','V'); non-printable bytes as '?'.
std::string FourccName(uint32_t fourcc);
// The inverse for four-character names; also accepts the aliases "RGB24", "BGR24" and "MJPEG".
// Returns 0 for anything else.
uint32_t FourccFromName(const std::string& name);

// True when ConvertFourccFrame handles `fourcc`.
bool IsConvertibleFourcc(uint32_t fourcc);

// Converts the frame at `data` (`bytes_used` valid bytes) of `width` x `height` pixels into a new
// *image that owns its pixels. Fails with kUnsupported for an unknown fourcc, kIncompleteFrame
// when `bytes_used` is too short for the layout or a JPEG does not decode or has another size.
Status ConvertFourccFrame(uint32_t fourcc, const uint8_t* data, size_t bytes_used, int width,
                          int height, size_t bytes_per_line, OutputColor output, cv::Mat* image);

}  // namespace raycal

#endif  // RAYCAL_DRIVERS_V4L2_FOURCC_CONVERSION_H_
