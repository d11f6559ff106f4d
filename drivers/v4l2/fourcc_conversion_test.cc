#include "drivers/v4l2/fourcc_conversion.h"

#include <cmath>
#include <cstring>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

namespace raycal {
namespace {

constexpr uint32_t kGrey = MakeFourcc('G', 'R', 'E', 'Y');
constexpr uint32_t kYuyv = MakeFourcc('Y', 'U', 'Y', 'V');
constexpr uint32_t kNv12 = MakeFourcc('N', 'V', '1', '2');
constexpr uint32_t kMjpeg = MakeFourcc('M', 'J', 'P', 'G');

// The BT.601 limited-range inverse, written out independently of OpenCV.
cv::Vec3b Bt601ToBgr(int y, int u, int v) {
  auto clamp = [](double x) { return static_cast<uint8_t>(std::clamp(std::lround(x), 0L, 255L)); };
  const double c = 1.164 * (y - 16);
  return cv::Vec3b(clamp(c + 2.018 * (u - 128)), clamp(c - 0.813 * (v - 128) - 0.391 * (u - 128)),
                   clamp(c + 1.596 * (v - 128)));
}

TEST(FourccConversion, NamesRoundTrip) {
  EXPECT_EQ(FourccName(kYuyv), "YUYV");
  EXPECT_EQ(FourccFromName("YUYV"), kYuyv);
  EXPECT_EQ(FourccFromName("RGB24"), MakeFourcc('R', 'G', 'B', '3'));
  EXPECT_EQ(FourccFromName("MJPEG"), kMjpeg);
  EXPECT_EQ(FourccFromName("toolong"), 0u);
  EXPECT_EQ(FourccName(0x01020304), "????");
  EXPECT_TRUE(IsConvertibleFourcc(kNv12));
  EXPECT_FALSE(IsConvertibleFourcc(MakeFourcc('H', '2', '6', '4')));
}

TEST(FourccConversion, GreyIsPixelExactAndIgnoresRowPadding) {
  const int width = 7, height = 5, pitch = 16;
  std::vector<uint8_t> bytes(pitch * height, 0xEE);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) bytes[y * pitch + x] = static_cast<uint8_t>(y * 31 + x * 3);
  cv::Mat image;
  ASSERT_TRUE(ConvertFourccFrame(kGrey, bytes.data(), bytes.size(), width, height, pitch,
                                 OutputColor::kMono, &image).ok());
  ASSERT_EQ(image.type(), CV_8UC1);
  ASSERT_EQ(image.size(), cv::Size(width, height));
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) EXPECT_EQ(image.at<uint8_t>(y, x), y * 31 + x * 3);
  // The copy owns its pixels.
  bytes.assign(bytes.size(), 0);
  EXPECT_EQ(image.at<uint8_t>(4, 6), 4 * 31 + 18);
}

TEST(FourccConversion, YuyvMonoIsTheLumaSamples) {
  const int width = 4, height = 2;
  const uint8_t bytes[] = {16, 90, 100, 240, 235, 128, 50, 128,  // row 0: Y0 U Y1 V ...
                           17, 0, 18, 255, 19, 60, 20, 200};
  cv::Mat image;
  ASSERT_TRUE(ConvertFourccFrame(kYuyv, bytes, sizeof(bytes), width, height, 8, OutputColor::kMono,
                                 &image).ok());
  const uint8_t expected[2][4] = {{16, 100, 235, 50}, {17, 18, 19, 20}};
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) EXPECT_EQ(image.at<uint8_t>(y, x), expected[y][x]) << x << "," << y;
}

TEST(FourccConversion, YuyvBgrFollowsBt601) {
  // Pixel pairs share U and V; pick samples across the gamut.
  const int samples[][3] = {{16, 128, 128}, {235, 128, 128}, {81, 90, 240},  {145, 54, 34},
                            {41, 240, 110}, {126, 128, 128}, {200, 60, 180}, {60, 200, 60}};
  const int width = 2 * std::size(samples);
  std::vector<uint8_t> bytes;
  for (const auto& [y, u, v] : samples) {
    for (int value : {y, u, y, v}) bytes.push_back(static_cast<uint8_t>(value));
  }
  cv::Mat image;
  ASSERT_TRUE(ConvertFourccFrame(kYuyv, bytes.data(), bytes.size(), width, 1, bytes.size(),
                                 OutputColor::kBgr, &image).ok());
  ASSERT_EQ(image.type(), CV_8UC3);
  for (size_t i = 0; i < std::size(samples); ++i) {
    const cv::Vec3b expected = Bt601ToBgr(samples[i][0], samples[i][1], samples[i][2]);
    for (int k = 0; k < 2; ++k)
      for (int c = 0; c < 3; ++c)
        EXPECT_NEAR(image.at<cv::Vec3b>(0, 2 * i + k)[c], expected[c], 2) << "sample " << i;
  }
}

TEST(FourccConversion, Rgb24BecomesBgrExactly) {
  const uint8_t bytes[] = {10, 20, 30, 40, 50, 60};
  cv::Mat image;
  ASSERT_TRUE(ConvertFourccFrame(MakeFourcc('R', 'G', 'B', '3'), bytes, 6, 2, 1, 6,
                                 OutputColor::kBgr, &image).ok());
  EXPECT_EQ(image.at<cv::Vec3b>(0, 0), cv::Vec3b(30, 20, 10));
  EXPECT_EQ(image.at<cv::Vec3b>(0, 1), cv::Vec3b(60, 50, 40));
}

TEST(FourccConversion, Nv12MonoIsTheLumaPlane) {
  const int width = 4, height = 2;
  std::vector<uint8_t> bytes = {1, 2, 3, 4, 5, 6, 7, 8, 128, 128, 128, 128};
  cv::Mat mono, bgr;
  ASSERT_TRUE(ConvertFourccFrame(kNv12, bytes.data(), bytes.size(), width, height, width,
                                 OutputColor::kMono, &mono).ok());
  EXPECT_EQ(mono.at<uint8_t>(1, 3), 8);
  EXPECT_EQ(mono.at<uint8_t>(0, 1), 2);
  // One byte short of the chroma plane is a damaged frame.
  EXPECT_EQ(ConvertFourccFrame(kNv12, bytes.data(), bytes.size() - 1, width, height, width,
                               OutputColor::kBgr, &bgr).code(),
            StatusCode::kIncompleteFrame);
}

TEST(FourccConversion, BayerRggbOfAUniformColourDemosaicsToIt) {
  const int width = 8, height = 8;
  const uint8_t r = 200, g = 100, b = 40;
  std::vector<uint8_t> bytes(width * height);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) bytes[y * width + x] = (y % 2 == 0) ? (x % 2 == 0 ? r : g) : (x % 2 == 0 ? g : b);
  cv::Mat image;
  ASSERT_TRUE(ConvertFourccFrame(MakeFourcc('R', 'G', 'G', 'B'), bytes.data(), bytes.size(), width,
                                 height, width, OutputColor::kBgr, &image).ok());
  EXPECT_EQ(image.at<cv::Vec3b>(4, 4), cv::Vec3b(b, g, r));
  EXPECT_EQ(image.at<cv::Vec3b>(3, 5), cv::Vec3b(b, g, r));
}

TEST(FourccConversion, MjpegDecodesAndRejectsDamage) {
  cv::Mat original(48, 64, CV_8UC1);
  for (int y = 0; y < original.rows; ++y)
    for (int x = 0; x < original.cols; ++x) original.at<uint8_t>(y, x) = static_cast<uint8_t>((x / 8 + y / 8) % 2 ? 220 : 30);
  std::vector<uint8_t> jpeg;
  ASSERT_TRUE(cv::imencode(".jpg", original, jpeg, {cv::IMWRITE_JPEG_QUALITY, 95}));
  cv::Mat decoded;
  ASSERT_TRUE(ConvertFourccFrame(kMjpeg, jpeg.data(), jpeg.size(), 64, 48, 0, OutputColor::kMono,
                                 &decoded).ok());
  EXPECT_LT(cv::norm(decoded, original, cv::NORM_L1) / original.total(), 3.0);
  ASSERT_TRUE(ConvertFourccFrame(kMjpeg, jpeg.data(), jpeg.size(), 64, 48, 0, OutputColor::kBgr,
                                 &decoded).ok());
  EXPECT_EQ(decoded.type(), CV_8UC3);

  EXPECT_EQ(ConvertFourccFrame(kMjpeg, jpeg.data(), jpeg.size(), 640, 480, 0, OutputColor::kMono,
                               &decoded).code(),
            StatusCode::kIncompleteFrame);
  EXPECT_EQ(ConvertFourccFrame(kMjpeg, jpeg.data(), jpeg.size() / 2, 64, 48, 0, OutputColor::kMono,
                               &decoded).code(),
            StatusCode::kIncompleteFrame);  // cut short on the bus
  std::vector<uint8_t> garbage(500, 0x5A);
  garbage[0] = 0xFF, garbage[1] = 0xD8, garbage[498] = 0xFF, garbage[499] = 0xD9;
  const Status status = ConvertFourccFrame(kMjpeg, garbage.data(), garbage.size(), 64, 48, 0,
                                           OutputColor::kMono, &decoded);
  EXPECT_EQ(status.code(), StatusCode::kIncompleteFrame);
  EXPECT_NE(status.message().find("does not decode"), std::string::npos);
}

TEST(FourccConversion, RefusesShortBuffersAndUnknownFormats) {
  std::vector<uint8_t> bytes(100);
  cv::Mat image;
  EXPECT_EQ(ConvertFourccFrame(kGrey, bytes.data(), bytes.size(), 10, 11, 10, OutputColor::kMono,
                               &image).code(),
            StatusCode::kIncompleteFrame);
  EXPECT_EQ(ConvertFourccFrame(kYuyv, bytes.data(), bytes.size(), 10, 5, 10, OutputColor::kMono,
                               &image).code(),
            StatusCode::kInvalidArgument);  // pitch shorter than a row
  EXPECT_EQ(ConvertFourccFrame(MakeFourcc('H', '2', '6', '4'), bytes.data(), bytes.size(), 10, 10,
                               10, OutputColor::kMono, &image).code(),
            StatusCode::kUnsupported);
}

}  // namespace
}  // namespace raycal
