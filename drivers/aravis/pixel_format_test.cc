#include "drivers/aravis/pixel_format.h"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>

namespace raycal {
namespace {

cv::Mat RandomImage(int type, int seed) {
  cv::Mat image(37, 53, type);  // odd sizes catch Bayer phase and stride mistakes
  cv::RNG rng(seed);
  rng.fill(image, cv::RNG::UNIFORM, 0, type == CV_16UC1 ? 65536 : 256);
  return image;
}

bool Equal(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

std::vector<uint8_t> ToWire(const cv::Mat& image, WireFormat format) {
  std::vector<uint8_t> wire(image.total() * WireBytesPerPixel(format));
  EXPECT_TRUE(ImageToWire(image, cv::Rect(0, 0, image.cols, image.rows), format, wire.data(),
                          wire.size())
                  .ok());
  return wire;
}

TEST(PixelFormat, NamesAndCodesRoundTrip) {
  for (WireFormat format : SupportedWireFormats()) {
    WireFormat parsed;
    ASSERT_TRUE(ParseWireFormat(WireFormatName(format), &parsed));
    EXPECT_EQ(parsed, format);
    ASSERT_TRUE(WireFormatFromCode(WireFormatCode(format), &parsed));
    EXPECT_EQ(parsed, format);
  }
  WireFormat unused;
  EXPECT_FALSE(ParseWireFormat("Mono12Packed", &unused));
  EXPECT_FALSE(WireFormatFromCode(0x010C0006, &unused));  // Mono12Packed
}

TEST(PixelFormat, MonoAndRgbAreExactRoundTrips) {
  const struct {
    int type;
    WireFormat format;
  } cases[] = {{CV_8UC1, WireFormat::kMono8},
               {CV_16UC1, WireFormat::kMono16},
               {CV_8UC3, WireFormat::kRgb8}};
  for (const auto& c : cases) {
    const cv::Mat image = RandomImage(c.type, 1);
    const std::vector<uint8_t> wire = ToWire(image, c.format);
    cv::Mat back;
    ASSERT_TRUE(WireToImage(wire.data(), wire.size(), image.cols, image.rows, c.format, &back).ok());
    EXPECT_TRUE(Equal(image, back)) << WireFormatName(c.format);
  }
}

TEST(PixelFormat, Mono16IsLittleEndianOnTheWire) {
  cv::Mat image(1, 1, CV_16UC1, cv::Scalar(0x1234));
  const std::vector<uint8_t> wire = ToWire(image, WireFormat::kMono16);
  EXPECT_EQ(wire[0], 0x34);
  EXPECT_EQ(wire[1], 0x12);
}

TEST(PixelFormat, RgbWireOrderIsRedFirst) {
  cv::Mat image(1, 1, CV_8UC3, cv::Scalar(10, 20, 30));  // B, G, R
  const std::vector<uint8_t> wire = ToWire(image, WireFormat::kRgb8);
  EXPECT_EQ(wire, (std::vector<uint8_t>{30, 20, 10}));
}

// Demosaicing keeps every sample in the channel its pattern names, so on interior pixels the
// channel sampled there must come back exactly; this pins the pattern of each Bayer format.
TEST(PixelFormat, BayerSamplesComeBackInTheirChannel) {
  const cv::Mat image = RandomImage(CV_8UC3, 2);
  const struct {
    WireFormat format;
    int channel[2][2];  // BGR channel at (row % 2, col % 2)
  } cases[] = {{WireFormat::kBayerRg8, {{2, 1}, {1, 0}}},
               {WireFormat::kBayerGr8, {{1, 2}, {0, 1}}},
               {WireFormat::kBayerGb8, {{1, 0}, {2, 1}}},
               {WireFormat::kBayerBg8, {{0, 1}, {1, 2}}}};
  for (const auto& c : cases) {
    const std::vector<uint8_t> wire = ToWire(image, c.format);
    cv::Mat back;
    ASSERT_TRUE(WireToImage(wire.data(), wire.size(), image.cols, image.rows, c.format, &back).ok());
    ASSERT_EQ(back.type(), CV_8UC3);
    int mismatches = 0;
    for (int y = 1; y + 1 < image.rows; ++y) {
      for (int x = 1; x + 1 < image.cols; ++x) {
        const int channel = c.channel[y % 2][x % 2];
        EXPECT_EQ(wire[y * image.cols + x], image.at<cv::Vec3b>(y, x)[channel]);
        mismatches += back.at<cv::Vec3b>(y, x)[channel] != image.at<cv::Vec3b>(y, x)[channel];
      }
    }
    EXPECT_EQ(mismatches, 0) << WireFormatName(c.format);
  }
}

TEST(PixelFormat, RegionIsCutFromTheImage) {
  const cv::Mat image = RandomImage(CV_8UC1, 3);
  const cv::Rect roi(5, 7, 20, 11);
  std::vector<uint8_t> wire(roi.area());
  ASSERT_TRUE(ImageToWire(image, roi, WireFormat::kMono8, wire.data(), wire.size()).ok());
  cv::Mat back;
  ASSERT_TRUE(WireToImage(wire.data(), wire.size(), roi.width, roi.height, WireFormat::kMono8,
                          &back)
                  .ok());
  EXPECT_TRUE(Equal(image(roi), back));
}

TEST(PixelFormat, BadInputIsRefused) {
  std::vector<uint8_t> wire(10);
  cv::Mat out;
  EXPECT_EQ(WireToImage(wire.data(), wire.size(), 4, 4, WireFormat::kMono8, &out).code(),
            StatusCode::kIncompleteFrame);
  const cv::Mat deep = RandomImage(CV_16UC1, 4);
  std::vector<uint8_t> big(deep.total() * 3);
  EXPECT_EQ(ImageToWire(deep, cv::Rect(0, 0, deep.cols, deep.rows), WireFormat::kMono8, big.data(),
                        big.size())
                .code(),
            StatusCode::kUnsupported);
  EXPECT_EQ(ImageToWire(deep, cv::Rect(40, 0, 20, 5), WireFormat::kMono16, big.data(), big.size())
                .code(),
            StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace raycal
