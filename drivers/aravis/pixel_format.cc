#include "drivers/aravis/pixel_format.h"

#include <arv.h>

#include <cstring>

#include <opencv2/imgproc.hpp>

namespace raycal {
namespace {

struct FormatRow {
  WireFormat format;
  const char* name;
  uint32_t code;
  size_t bytes_per_pixel;
  // Bayer only: the BGR channel (0 B, 1 G, 2 R) sampled at (row % 2, col % 2), and OpenCV's code.
  int channel[2][2];
  int demosaic;
};

const FormatRow kFormats[] = {
    {WireFormat::kMono8, "Mono8", ARV_PIXEL_FORMAT_MONO_8, 1, {}, 0},
    {WireFormat::kMono16, "Mono16", ARV_PIXEL_FORMAT_MONO_16, 2, {}, 0},
    {WireFormat::kRgb8, "RGB8", ARV_PIXEL_FORMAT_RGB_8_PACKED, 3, {}, 0},
    {WireFormat::kBayerRg8, "BayerRG8", ARV_PIXEL_FORMAT_BAYER_RG_8, 1, {{2, 1}, {1, 0}},
     cv::COLOR_BayerRGGB2BGR},
    {WireFormat::kBayerGr8, "BayerGR8", ARV_PIXEL_FORMAT_BAYER_GR_8, 1, {{1, 2}, {0, 1}},
     cv::COLOR_BayerGRBG2BGR},
    {WireFormat::kBayerGb8, "BayerGB8", ARV_PIXEL_FORMAT_BAYER_GB_8, 1, {{1, 0}, {2, 1}},
     cv::COLOR_BayerGBRG2BGR},
    {WireFormat::kBayerBg8, "BayerBG8", ARV_PIXEL_FORMAT_BAYER_BG_8, 1, {{0, 1}, {1, 2}},
     cv::COLOR_BayerBGGR2BGR},
};

const FormatRow& Row(WireFormat format) {
  for (const FormatRow& row : kFormats)
    if (row.format == format) return row;
  return kFormats[0];  // unreachable: every enumerator has a row
}

// Any consumer image as 8-bit BGR, for the colour wire formats.
cv::Mat AsBgr8(const cv::Mat& image) {
  if (image.type() == CV_8UC3) return image;
  cv::Mat bgr;
  cv::cvtColor(image, bgr, cv::COLOR_GRAY2BGR);
  return bgr;
}

}  // namespace

const char* WireFormatName(WireFormat format) { return Row(format).name; }

bool ParseWireFormat(const std::string& name, WireFormat* format) {
  for (const FormatRow& row : kFormats) {
    if (name == row.name) {
      *format = row.format;
      return true;
    }
  }
  return false;
}

uint32_t WireFormatCode(WireFormat format) { return Row(format).code; }

bool WireFormatFromCode(uint32_t code, WireFormat* format) {
  for (const FormatRow& row : kFormats) {
    if (code == row.code) {
      *format = row.format;
      return true;
    }
  }
  return false;
}

std::vector<WireFormat> SupportedWireFormats() {
  std::vector<WireFormat> formats;
  for (const FormatRow& row : kFormats) formats.push_back(row.format);
  return formats;
}

size_t WireBytesPerPixel(WireFormat format) { return Row(format).bytes_per_pixel; }

Status WireToImage(const void* data, size_t size, int width, int height, WireFormat format,
                   cv::Mat* image) {
  const FormatRow& row = Row(format);
  const size_t needed = static_cast<size_t>(width) * height * row.bytes_per_pixel;
  if (width <= 0 || height <= 0 || data == nullptr || size < needed) {
    return Status(StatusCode::kIncompleteFrame,
                  "a " + std::string(row.name) + " frame of " + std::to_string(width) + "x" +
                      std::to_string(height) + " pixels needs " + std::to_string(needed) +
                      " bytes but " + std::to_string(size) + " arrived");
  }
  // The wire buffer goes back to the stream after this call, so every path below copies.
  void* pixels = const_cast<void*>(data);
  switch (format) {
    case WireFormat::kMono8:
      *image = cv::Mat(height, width, CV_8UC1, pixels).clone();
      break;
    case WireFormat::kMono16:
      // GigE Vision sends Mono16 little-endian, as this host stores uint16.
      *image = cv::Mat(height, width, CV_16UC1, pixels).clone();
      break;
    case WireFormat::kRgb8:
      cv::cvtColor(cv::Mat(height, width, CV_8UC3, pixels), *image, cv::COLOR_RGB2BGR);
      break;
    default:
      cv::cvtColor(cv::Mat(height, width, CV_8UC1, pixels), *image, row.demosaic);
      break;
  }
  return Status::Ok();
}

Status ImageToWire(const cv::Mat& image, const cv::Rect& roi, WireFormat format, void* data,
                   size_t size) {
  const FormatRow& row = Row(format);
  if (image.type() != CV_8UC1 && image.type() != CV_16UC1 && image.type() != CV_8UC3) {
    return Status(StatusCode::kUnsupported,
                  "frames must be 8-bit grey, 16-bit grey or 8-bit colour to be served");
  }
  if ((roi & cv::Rect(0, 0, image.cols, image.rows)) != roi || roi.empty()) {
    return Status(StatusCode::kInvalidArgument, "the requested region lies outside the frame");
  }
  if (size < static_cast<size_t>(roi.area()) * row.bytes_per_pixel) {
    return Status(StatusCode::kInvalidArgument,
                  "the outgoing buffer is smaller than one " + std::string(row.name) + " frame");
  }
  if (image.type() == CV_16UC1 && format != WireFormat::kMono16) {
    return Status(StatusCode::kUnsupported,
                  "a 16-bit frame can only be served as Mono16, not as " + std::string(row.name));
  }
  const cv::Mat source = image(roi);
  switch (format) {
    case WireFormat::kMono8: {
      cv::Mat out(roi.height, roi.width, CV_8UC1, data);
      if (source.type() == CV_8UC3)
        cv::cvtColor(source, out, cv::COLOR_BGR2GRAY);
      else
        source.copyTo(out);
      break;
    }
    case WireFormat::kMono16: {
      cv::Mat out(roi.height, roi.width, CV_16UC1, data);
      if (source.type() == CV_16UC1) {
        source.copyTo(out);
      } else {
        cv::Mat grey = source;
        if (source.type() == CV_8UC3) cv::cvtColor(source, grey, cv::COLOR_BGR2GRAY);
        grey.convertTo(out, CV_16U, 257.0);
      }
      break;
    }
    case WireFormat::kRgb8: {
      cv::Mat out(roi.height, roi.width, CV_8UC3, data);
      cv::cvtColor(AsBgr8(source), out, cv::COLOR_BGR2RGB);
      break;
    }
    default: {
      const cv::Mat bgr = AsBgr8(source);
      auto* out = static_cast<uint8_t*>(data);
      for (int y = 0; y < roi.height; ++y) {
        const cv::Vec3b* in = bgr.ptr<cv::Vec3b>(y);
        const int* channel = row.channel[y % 2];
        for (int x = 0; x < roi.width; ++x) out[x] = in[x][channel[x % 2]];
        out += roi.width;
      }
      break;
    }
  }
  return Status::Ok();
}

}  // namespace raycal
