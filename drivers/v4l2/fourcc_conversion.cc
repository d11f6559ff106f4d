#include "drivers/v4l2/fourcc_conversion.h"

#include <algorithm>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace raycal {
namespace {

constexpr uint32_t kGrey = MakeFourcc('G', 'R', 'E', 'Y');
constexpr uint32_t kYuyv = MakeFourcc('Y', 'U', 'Y', 'V');
constexpr uint32_t kRgb24 = MakeFourcc('R', 'G', 'B', '3');
constexpr uint32_t kBgr24 = MakeFourcc('B', 'G', 'R', '3');
constexpr uint32_t kNv12 = MakeFourcc('N', 'V', '1', '2');
constexpr uint32_t kMjpeg = MakeFourcc('M', 'J', 'P', 'G');
constexpr uint32_t kBayerBggr = MakeFourcc('B', 'A', '8', '1');
constexpr uint32_t kBayerGbrg = MakeFourcc('G', 'B', 'R', 'G');
constexpr uint32_t kBayerGrbg = MakeFourcc('G', 'R', 'B', 'G');
constexpr uint32_t kBayerRggb = MakeFourcc('R', 'G', 'G', 'B');

// Bytes per pixel of the first plane, and how many rows of that pitch the layout spans.
struct Layout {
  uint32_t fourcc;
  int bytes_per_pixel;
  int rows_num, rows_den;  // plane rows = height * rows_num / rows_den
};
constexpr Layout kLayouts[] = {
    {kGrey, 1, 1, 1},       {kYuyv, 2, 1, 1},       {kRgb24, 3, 1, 1},
    {kBgr24, 3, 1, 1},      {kNv12, 1, 3, 2},       {kBayerBggr, 1, 1, 1},
    {kBayerGbrg, 1, 1, 1},  {kBayerGrbg, 1, 1, 1},  {kBayerRggb, 1, 1, 1},
};

const Layout* FindLayout(uint32_t fourcc) {
  for (const Layout& layout : kLayouts)
    if (layout.fourcc == fourcc) return &layout;
  return nullptr;
}

int BayerToBgrCode(uint32_t fourcc) {
  switch (fourcc) {
    case kBayerBggr: return cv::COLOR_BayerBGGR2BGR;
    case kBayerGbrg: return cv::COLOR_BayerGBRG2BGR;
    case kBayerGrbg: return cv::COLOR_BayerGRBG2BGR;
    default: return cv::COLOR_BayerRGGB2BGR;
  }
}

Status DecodeJpeg(const uint8_t* data, size_t bytes_used, int width, int height,
                  OutputColor output, cv::Mat* image) {
  // libjpeg decodes a truncated stream "successfully", padding it with grey: a frame cut short
  // on the bus must be caught before, by its missing end-of-image marker (FF D9; the entropy
  // coded data never holds that pair, and drivers may pad the buffer after it).
  const uint8_t* end = data + bytes_used;
  const uint8_t kEndOfImage[] = {0xFF, 0xD9};
  const bool starts = bytes_used >= 4 && data[0] == 0xFF && data[1] == 0xD8;
  if (!starts || std::find_end(data, end, kEndOfImage, kEndOfImage + 2) == end) {
    return Status(StatusCode::kIncompleteFrame,
                  "an MJPEG frame of " + std::to_string(bytes_used) +
                      " bytes is cut short (no JPEG start or end marker)");
  }
  const cv::Mat encoded(1, static_cast<int>(bytes_used), CV_8UC1, const_cast<uint8_t*>(data));
  cv::Mat decoded;
  try {
    decoded = cv::imdecode(encoded, output == OutputColor::kMono ? cv::IMREAD_GRAYSCALE
                                                                 : cv::IMREAD_COLOR);
  } catch (const cv::Exception&) {
    decoded.release();  // OpenCV reports some corrupt streams by throwing, others by an empty Mat
  }
  if (decoded.empty()) {
    return Status(StatusCode::kIncompleteFrame,
                  "an MJPEG frame of " + std::to_string(bytes_used) + " bytes does not decode");
  }
  if (decoded.cols != width || decoded.rows != height) {
    return Status(StatusCode::kIncompleteFrame,
                  "an MJPEG frame decodes to " + std::to_string(decoded.cols) + "x" +
                      std::to_string(decoded.rows) + " instead of the negotiated " +
                      std::to_string(width) + "x" + std::to_string(height));
  }
  *image = decoded;
  return Status::Ok();
}

}  // namespace

std::string FourccName(uint32_t fourcc) {
  std::string name(4, '?');
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((fourcc >> (8 * i)) & 0xff);
    if (c >= 0x20 && c < 0x7f) name[i] = c;
  }
  return name;
}

uint32_t FourccFromName(const std::string& name) {
  if (name == "RGB24") return kRgb24;
  if (name == "BGR24") return kBgr24;
  if (name == "MJPEG") return kMjpeg;
  if (name.size() != 4) return 0;
  return MakeFourcc(name[0], name[1], name[2], name[3]);
}

bool IsConvertibleFourcc(uint32_t fourcc) { return fourcc == kMjpeg || FindLayout(fourcc); }

Status ConvertFourccFrame(uint32_t fourcc, const uint8_t* data, size_t bytes_used, int width,
                          int height, size_t bytes_per_line, OutputColor output, cv::Mat* image) {
  if (width <= 0 || height <= 0) {
    return Status(StatusCode::kInvalidArgument, "a frame of " + std::to_string(width) + "x" +
                                                    std::to_string(height) + " pixels is empty");
  }
  if (fourcc == kMjpeg) return DecodeJpeg(data, bytes_used, width, height, output, image);
  const Layout* layout = FindLayout(fourcc);
  if (layout == nullptr) {
    return Status(StatusCode::kUnsupported,
                  "pixel format " + FourccName(fourcc) +
                      " cannot be converted; use GREY, YUYV, RGB3, BGR3, NV12, MJPG or 8-bit Bayer");
  }
  const size_t row_bytes = static_cast<size_t>(width) * layout->bytes_per_pixel;
  if (bytes_per_line < row_bytes) {
    return Status(StatusCode::kInvalidArgument,
                  "a row pitch of " + std::to_string(bytes_per_line) + " bytes is shorter than " +
                      std::to_string(row_bytes) + " bytes of " + FourccName(fourcc) + " pixels");
  }
  const int plane_rows = height * layout->rows_num / layout->rows_den;
  // The last row needs only its pixels, not its padding.
  const size_t needed = bytes_per_line * (plane_rows - 1) + row_bytes;
  if (bytes_used < needed) {
    return Status(StatusCode::kIncompleteFrame,
                  "a " + FourccName(fourcc) + " frame holds " + std::to_string(bytes_used) +
                      " bytes where " + std::to_string(width) + "x" + std::to_string(height) +
                      " pixels need " + std::to_string(needed));
  }
  const int cv_type = CV_MAKETYPE(CV_8U, layout->bytes_per_pixel);
  const cv::Mat plane(plane_rows, width, cv_type, const_cast<uint8_t*>(data), bytes_per_line);
  const bool mono = output == OutputColor::kMono;
  cv::Mat converted;
  switch (fourcc) {
    case kGrey:
      if (mono) converted = plane.clone();
      else cv::cvtColor(plane, converted, cv::COLOR_GRAY2BGR);
      break;
    case kYuyv:
      cv::cvtColor(plane, converted, mono ? cv::COLOR_YUV2GRAY_YUYV : cv::COLOR_YUV2BGR_YUYV);
      break;
    case kRgb24:
      cv::cvtColor(plane, converted, mono ? cv::COLOR_RGB2GRAY : cv::COLOR_RGB2BGR);
      break;
    case kBgr24:
      if (mono) cv::cvtColor(plane, converted, cv::COLOR_BGR2GRAY);
      else converted = plane.clone();
      break;
    case kNv12:
      if (mono) converted = plane.rowRange(0, height).clone();
      else cv::cvtColor(plane, converted, cv::COLOR_YUV2BGR_NV12);
      break;
    default:  // Bayer
      cv::cvtColor(plane, converted, BayerToBgrCode(fourcc));
      if (mono) cv::cvtColor(converted, converted, cv::COLOR_BGR2GRAY);
      break;
  }
  *image = converted;
  return Status::Ok();
}

}  // namespace raycal
