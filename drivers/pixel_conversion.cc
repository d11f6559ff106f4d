#include "drivers/pixel_conversion.h"

#include <algorithm>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace raycal {
namespace {

struct LayoutRow {
  PixelLayout layout;
  const char* name;
  int bytes_per_pixel;     // of the first plane; 0: compressed
  int rows_num, rows_den;  // rows of that pitch the layout spans: height * rows_num / rows_den
  // Bayer only: OpenCV's demosaic code, and the BGR channel (0 B, 1 G, 2 R) sampled at
  // (row % 2, col % 2).
  int demosaic;
  int channel[2][2];
};

constexpr LayoutRow kLayouts[] = {
    {PixelLayout::kMono8, "Mono8", 1, 1, 1, 0, {}},
    {PixelLayout::kMono16, "Mono16", 2, 1, 1, 0, {}},
    {PixelLayout::kRgb8, "RGB8", 3, 1, 1, 0, {}},
    {PixelLayout::kBgr8, "BGR8", 3, 1, 1, 0, {}},
    {PixelLayout::kYuyv, "YUYV", 2, 1, 1, 0, {}},
    {PixelLayout::kNv12, "NV12", 1, 3, 2, 0, {}},
    {PixelLayout::kBayerRggb8, "BayerRGGB8", 1, 1, 1, cv::COLOR_BayerRGGB2BGR, {{2, 1}, {1, 0}}},
    {PixelLayout::kBayerGrbg8, "BayerGRBG8", 1, 1, 1, cv::COLOR_BayerGRBG2BGR, {{1, 2}, {0, 1}}},
    {PixelLayout::kBayerGbrg8, "BayerGBRG8", 1, 1, 1, cv::COLOR_BayerGBRG2BGR, {{1, 0}, {2, 1}}},
    {PixelLayout::kBayerBggr8, "BayerBGGR8", 1, 1, 1, cv::COLOR_BayerBGGR2BGR, {{0, 1}, {1, 2}}},
    {PixelLayout::kJpeg, "JPEG", 0, 1, 1, 0, {}},
};

const LayoutRow& Row(PixelLayout layout) {
  for (const LayoutRow& row : kLayouts)
    if (row.layout == layout) return row;
  return kLayouts[0];  // unreachable: every enumerator has a row
}

bool IsBayer(PixelLayout layout) { return Row(layout).demosaic != 0; }

std::string SizeText(int width, int height) {
  return std::to_string(width) + "x" + std::to_string(height);
}

Status DecodeJpeg(const uint8_t* data, size_t bytes_used, int width, int height, OutputColor output,
                  cv::Mat* image) {
  // libjpeg decodes a truncated stream "successfully", padding it with grey: a frame cut short
  // on the bus must be caught before, by its missing end-of-image marker (FF D9; the entropy
  // coded data never holds that pair, and drivers may pad the buffer after it).
  const uint8_t* end = data + bytes_used;
  const uint8_t kEndOfImage[] = {0xFF, 0xD9};
  const bool starts = data != nullptr && bytes_used >= 4 && data[0] == 0xFF && data[1] == 0xD8;
  if (!starts || std::find_end(data, end, kEndOfImage, kEndOfImage + 2) == end) {
    return Status(StatusCode::kIncompleteFrame,
                  "an MJPEG frame of " + std::to_string(bytes_used) +
                      " bytes is cut short (no JPEG start or end marker)");
  }
  const cv::Mat encoded(1, static_cast<int>(bytes_used), CV_8UC1, const_cast<uint8_t*>(data));
  cv::Mat decoded;
  try {
    decoded = cv::imdecode(encoded,
                           output == OutputColor::kMono ? cv::IMREAD_GRAYSCALE : cv::IMREAD_COLOR);
  } catch (const cv::Exception&) {
    decoded.release();  // OpenCV reports some corrupt streams by throwing, others by an empty Mat
  }
  if (decoded.empty()) {
    return Status(StatusCode::kIncompleteFrame,
                  "an MJPEG frame of " + std::to_string(bytes_used) + " bytes does not decode");
  }
  if (decoded.cols != width || decoded.rows != height) {
    return Status(StatusCode::kIncompleteFrame,
                  "an MJPEG frame decodes to " + SizeText(decoded.cols, decoded.rows) +
                      " instead of the negotiated " + SizeText(width, height));
  }
  *image = decoded;
  return Status::Ok();
}

// Any consumer image as 8-bit BGR, for the colour layouts.
cv::Mat AsBgr8(const cv::Mat& image) {
  if (image.type() == CV_8UC3) return image;
  cv::Mat bgr;
  cv::cvtColor(image, bgr, cv::COLOR_GRAY2BGR);
  return bgr;
}

}  // namespace

const char* PixelLayoutName(PixelLayout layout) { return Row(layout).name; }

size_t PixelLayoutBytesPerPixel(PixelLayout layout) {
  return static_cast<size_t>(Row(layout).bytes_per_pixel);
}

std::string FourccName(uint32_t fourcc) {
  std::string name(4, '?');
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((fourcc >> (8 * i)) & 0xff);
    if (c >= 0x20 && c < 0x7f) name[i] = c;
  }
  return name;
}

Status ConvertToImage(PixelLayout layout, const uint8_t* data, size_t bytes_used, int width,
                      int height, size_t bytes_per_line, OutputColor output, cv::Mat* image) {
  if (width <= 0 || height <= 0) {
    return Status(StatusCode::kInvalidArgument,
                  "a frame of " + SizeText(width, height) + " pixels is empty");
  }
  if (data == nullptr) bytes_used = 0;
  if (layout == PixelLayout::kJpeg)
    return DecodeJpeg(data, bytes_used, width, height, output, image);
  const LayoutRow& row = Row(layout);
  if (layout == PixelLayout::kMono16 && output != OutputColor::kNative) {
    return Status(StatusCode::kUnsupported,
                  "Mono16 frames are delivered as 16-bit grey only; converting them to 8 bits "
                  "would lose bits");
  }
  const size_t row_bytes = static_cast<size_t>(width) * row.bytes_per_pixel;
  if (bytes_per_line == 0) bytes_per_line = row_bytes;
  if (bytes_per_line < row_bytes) {
    return Status(StatusCode::kInvalidArgument,
                  "a row pitch of " + std::to_string(bytes_per_line) + " bytes is shorter than " +
                      std::to_string(row_bytes) + " bytes of " + row.name + " pixels");
  }
  const int plane_rows = height * row.rows_num / row.rows_den;
  // The last row needs only its pixels, not its padding.
  const size_t needed = bytes_per_line * (plane_rows - 1) + row_bytes;
  if (bytes_used < needed) {
    return Status(StatusCode::kIncompleteFrame, std::string("a ") + row.name + " frame holds " +
                                                    std::to_string(bytes_used) + " bytes where " +
                                                    SizeText(width, height) + " pixels need " +
                                                    std::to_string(needed));
  }
  const int cv_type =
      layout == PixelLayout::kMono16 ? CV_16UC1 : CV_MAKETYPE(CV_8U, row.bytes_per_pixel);
  // Every path below copies: the buffer goes back to the camera after this call.
  const cv::Mat plane(plane_rows, width, cv_type, const_cast<uint8_t*>(data), bytes_per_line);
  const bool mono = output == OutputColor::kMono;
  cv::Mat converted;
  switch (layout) {
    case PixelLayout::kMono8:
      if (output == OutputColor::kBgr)
        cv::cvtColor(plane, converted, cv::COLOR_GRAY2BGR);
      else
        converted = plane.clone();
      break;
    case PixelLayout::kMono16:
      // Little-endian on the wire, as this host stores uint16.
      converted = plane.clone();
      break;
    case PixelLayout::kYuyv:
      cv::cvtColor(plane, converted, mono ? cv::COLOR_YUV2GRAY_YUYV : cv::COLOR_YUV2BGR_YUYV);
      break;
    case PixelLayout::kRgb8:
      cv::cvtColor(plane, converted, mono ? cv::COLOR_RGB2GRAY : cv::COLOR_RGB2BGR);
      break;
    case PixelLayout::kBgr8:
      if (mono)
        cv::cvtColor(plane, converted, cv::COLOR_BGR2GRAY);
      else
        converted = plane.clone();
      break;
    case PixelLayout::kNv12:
      if (mono)
        converted = plane.rowRange(0, height).clone();
      else
        cv::cvtColor(plane, converted, cv::COLOR_YUV2BGR_NV12);
      break;
    default:  // Bayer
      cv::cvtColor(plane, converted, row.demosaic);
      if (mono) cv::cvtColor(converted, converted, cv::COLOR_BGR2GRAY);
      break;
  }
  *image = converted;
  return Status::Ok();
}

Status ImageToLayout(const cv::Mat& image, const cv::Rect& roi, PixelLayout layout, void* data,
                     size_t size) {
  const LayoutRow& row = Row(layout);
  if (layout != PixelLayout::kMono8 && layout != PixelLayout::kMono16 &&
      layout != PixelLayout::kRgb8 && !IsBayer(layout)) {
    return Status(StatusCode::kUnsupported,
                  std::string("frames are not served as ") + row.name +
                      "; use Mono8, Mono16, RGB8 or an 8-bit Bayer layout");
  }
  if (image.type() != CV_8UC1 && image.type() != CV_16UC1 && image.type() != CV_8UC3) {
    return Status(StatusCode::kUnsupported,
                  "frames must be 8-bit grey, 16-bit grey or 8-bit colour to be served");
  }
  if ((roi & cv::Rect(0, 0, image.cols, image.rows)) != roi || roi.empty()) {
    return Status(StatusCode::kInvalidArgument, "the requested region lies outside the frame");
  }
  if (data == nullptr || size < static_cast<size_t>(roi.area()) * row.bytes_per_pixel) {
    return Status(StatusCode::kInvalidArgument,
                  std::string("the outgoing buffer is smaller than one ") + row.name + " frame");
  }
  if (image.type() == CV_16UC1 && layout != PixelLayout::kMono16) {
    return Status(StatusCode::kUnsupported,
                  std::string("a 16-bit frame can only be served as Mono16, not as ") + row.name);
  }
  const cv::Mat source = image(roi);
  switch (layout) {
    case PixelLayout::kMono8: {
      cv::Mat out(roi.height, roi.width, CV_8UC1, data);
      if (source.type() == CV_8UC3)
        cv::cvtColor(source, out, cv::COLOR_BGR2GRAY);
      else
        source.copyTo(out);
      break;
    }
    case PixelLayout::kMono16: {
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
    case PixelLayout::kRgb8: {
      cv::Mat out(roi.height, roi.width, CV_8UC3, data);
      cv::cvtColor(AsBgr8(source), out, cv::COLOR_BGR2RGB);
      break;
    }
    default: {  // Bayer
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
