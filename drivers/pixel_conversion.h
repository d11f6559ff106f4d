// The one converter between cameras' memory layouts and the images raycal's consumers take
// (drivers/frame_source.h Frame: CV_8UC1, CV_16UC1 or CV_8UC3 BGR), used by every backend.
//
// Layouts are named by what lies in memory, not by any one API's codes: each backend maps its own
// names to them (V4L2 fourccs in drivers/v4l2, libcamera's DRM fourccs in drivers/libcamera,
// GenICam PFNC names and codes in drivers/aravis/genicam_format.h). One plane, rows
// `bytes_per_line` apart, which may exceed the pixels of a row (0: rows without padding):
//   kMono8     8-bit luma.                  kMono16  16-bit luma, little-endian.
//   kRgb8      R G B bytes per pixel.       kBgr8    B G R bytes per pixel.
//   kYuyv      Y0 U Y1 V per pixel pair (BT.601, limited range).
//   kNv12      luma plane, then interleaved U V at half resolution, same row pitch.
//   kBayer*8   one 8-bit sample per pixel, the pattern named from the top-left 2x2 block
//              (kBayerRggb8: R G / G B); demosaiced by OpenCV's bilinear method, which keeps
//              every sample in its own colour channel.
//   kJpeg      one JPEG image in `bytes_used` bytes (MJPEG streams); one without its end marker
//              is a frame cut short, kIncompleteFrame.
#ifndef RAYCAL_DRIVERS_PIXEL_CONVERSION_H_
#define RAYCAL_DRIVERS_PIXEL_CONVERSION_H_

#include <cstddef>
#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>
#include <string>

#include "drivers/status.h"

namespace raycal {

enum class PixelLayout {
  kMono8,
  kMono16,
  kRgb8,
  kBgr8,
  kYuyv,
  kNv12,
  kBayerRggb8,
  kBayerGrbg8,
  kBayerGbrg8,
  kBayerBggr8,
  kJpeg,
};

// What a conversion delivers.
enum class OutputColor {
  kNative,  // what the layout holds: Mono8 CV_8UC1, Mono16 CV_16UC1, every colour layout BGR
  kMono,    // CV_8UC1: the Y samples themselves for YUYV and NV12 (exact), OpenCV's BGR->grey
            // weights for the other colour layouts; Mono16 is refused (it would lose bits)
  kBgr,     // CV_8UC3 B G R; grey replicated; Mono16 is refused
};

// "Mono8", "BayerRGGB8", "JPEG", ... for messages.
const char* PixelLayoutName(PixelLayout layout);
// Bytes per pixel of the first plane; 0 for kJpeg, whose size varies.
size_t PixelLayoutBytesPerPixel(PixelLayout layout);

// A four-character code as V4L2 and DRM (libcamera) name formats: 'a' in the lowest byte.
constexpr uint32_t MakeFourcc(char a, char b, char c, char d) {
  return static_cast<uint32_t>(static_cast<uint8_t>(a)) |
         static_cast<uint32_t>(static_cast<uint8_t>(b)) << 8 |
         static_cast<uint32_t>(static_cast<uint8_t>(c)) << 16 |
         static_cast<uint32_t>(static_cast<uint8_t>(d)) << 24;
}
// "YUYV" for MakeFourcc('Y','U','Y','V'); non-printable bytes as '?'.
std::string FourccName(uint32_t fourcc);

// Converts the frame at `data` (`bytes_used` valid bytes) of `width` x `height` pixels into a new
// *image that owns its pixels (the buffer may go back to the camera at once). kInvalidArgument
// for an empty size or a row pitch shorter than a row; kIncompleteFrame when `bytes_used` is too
// short for the layout, or a JPEG is cut short, does not decode or has another size; kUnsupported
// for Mono16 asked as kMono or kBgr.
[[nodiscard]] Status ConvertToImage(PixelLayout layout, const uint8_t* data, size_t bytes_used,
                                    int width, int height, size_t bytes_per_line,
                                    OutputColor output, cv::Mat* image);

// The inverse, for serving recorded frames as a camera (drivers/aravis/gige_server.h): writes the
// `roi` of `image` (CV_8UC1, CV_16UC1 or CV_8UC3 BGR) as `layout` into `data` (`size` bytes, at
// least roi.area() * bytes per pixel), rows without padding. Mono8 from BGR takes the grey level;
// Mono16 from 8 bit scales by 257 (so 255 maps to 65535); RGB8 and Bayer from grey replicate it;
// Bayer from BGR keeps the pattern's channel per pixel. kUnsupported for a 16-bit image as an
// 8-bit layout (it would lose bits silently) and for the layouts no camera is served in (BGR8,
// YUYV, NV12, JPEG); kInvalidArgument for a region outside the image or a short buffer.
[[nodiscard]] Status ImageToLayout(const cv::Mat& image, const cv::Rect& roi, PixelLayout layout,
                                   void* data, size_t size);

}  // namespace raycal

#endif  // RAYCAL_DRIVERS_PIXEL_CONVERSION_H_
