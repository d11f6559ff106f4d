// GigE Vision pixel formats (GenICam PFNC names) and their conversion to and from the images that
// raycal's consumers take (drivers/frame_source.h: CV_8UC1, CV_16UC1 or CV_8UC3 BGR).
//
// Wire layouts, as GigE Vision sends them: rows top to bottom without padding; Mono16 is 16-bit
// little-endian; RGB8 is R, G, B per pixel; Bayer*8 is one 8-bit sample per pixel whose colour is
// given by the pattern named from the top-left 2x2 block (BayerRG8: R G / G B).
#ifndef RAYCAL_DRIVERS_ARAVIS_PIXEL_FORMAT_H_
#define RAYCAL_DRIVERS_ARAVIS_PIXEL_FORMAT_H_

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "drivers/status.h"

namespace raycal {

enum class WireFormat { kMono8, kMono16, kRgb8, kBayerRg8, kBayerGr8, kBayerGb8, kBayerBg8 };

// The GenICam name ("Mono8", "BayerRG8", ...).
const char* WireFormatName(WireFormat format);
// False for names raycal cannot convert (packed 10/12-bit, YUV, ...).
bool ParseWireFormat(const std::string& name, WireFormat* format);
// The PFNC code (ArvPixelFormat) of `format`, and back; false for codes not listed above.
uint32_t WireFormatCode(WireFormat format);
bool WireFormatFromCode(uint32_t code, WireFormat* format);
// Every format raycal converts, in the order the driver prefers them when the caller names none.
std::vector<WireFormat> SupportedWireFormats();

size_t WireBytesPerPixel(WireFormat format);

// Converts `width` x `height` wire pixels at `data` (`size` bytes) into a consumer image: Mono8 to
// CV_8UC1, Mono16 to CV_16UC1, RGB8 and Bayer to CV_8UC3 BGR (Bayer by OpenCV's bilinear
// demosaicing, which keeps each sample in its own colour channel). kIncompleteFrame if `size` is
// short of the image.
Status WireToImage(const void* data, size_t size, int width, int height, WireFormat format,
                   cv::Mat* image);

// The inverse, for serving recorded frames: writes the `roi` of `image` (CV_8UC1, CV_16UC1 or
// CV_8UC3 BGR) as `format` into `data` (`size` bytes, at least roi.area() * bytes per pixel).
// Mono8 from BGR takes the grey level; Mono16 from 8 bit scales by 257 (so 255 maps to 65535);
// RGB8 and Bayer from grey replicate it; Bayer from BGR keeps the pattern's channel per pixel.
// kUnsupported for a 16-bit image served as an 8-bit format (it would lose bits silently).
Status ImageToWire(const cv::Mat& image, const cv::Rect& roi, WireFormat format, void* data,
                   size_t size);

}  // namespace raycal

#endif  // RAYCAL_DRIVERS_ARAVIS_PIXEL_FORMAT_H_
