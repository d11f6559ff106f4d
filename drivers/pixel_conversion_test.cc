#include "drivers/pixel_conversion.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <opencv2/imgcodecs.hpp>
#include <vector>

namespace raycal {
namespace {

constexpr PixelLayout kGrey = PixelLayout::kMono8;
constexpr PixelLayout kYuyv = PixelLayout::kYuyv;
constexpr PixelLayout kNv12 = PixelLayout::kNv12;
constexpr PixelLayout kMjpeg = PixelLayout::kJpeg;

// The BT.601 limited-range inverse, written out independently of OpenCV.
cv::Vec3b Bt601ToBgr(int y, int u, int v) {
  auto clamp = [](double x) { return static_cast<uint8_t>(std::clamp(std::lround(x), 0L, 255L)); };
  const double c = 1.164 * (y - 16);
  return cv::Vec3b(clamp(c + 2.018 * (u - 128)), clamp(c - 0.813 * (v - 128) - 0.391 * (u - 128)),
                   clamp(c + 1.596 * (v - 128)));
}

TEST(PixelConversion, FourccNames) {
  EXPECT_EQ(FourccName(MakeFourcc('Y', 'U', 'Y', 'V')), "YUYV");
  EXPECT_EQ(FourccName(MakeFourcc('R', '8', ' ', ' ')), "R8  ");
  EXPECT_EQ(FourccName(0x01020304), "????");
}

TEST(PixelConversion, GreyIsPixelExactAndIgnoresRowPadding) {
  const int width = 7, height = 5, pitch = 16;
  std::vector<uint8_t> bytes(pitch * height, 0xEE);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) bytes[y * pitch + x] = static_cast<uint8_t>(y * 31 + x * 3);
  cv::Mat image;
  ASSERT_TRUE(ConvertToImage(kGrey, bytes.data(), bytes.size(), width, height, pitch,
                             OutputColor::kMono, &image)
                  .ok());
  ASSERT_EQ(image.type(), CV_8UC1);
  ASSERT_EQ(image.size(), cv::Size(width, height));
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) EXPECT_EQ(image.at<uint8_t>(y, x), y * 31 + x * 3);
  // The copy owns its pixels.
  bytes.assign(bytes.size(), 0);
  EXPECT_EQ(image.at<uint8_t>(4, 6), 4 * 31 + 18);
}

TEST(PixelConversion, YuyvMonoIsTheLumaSamples) {
  const int width = 4, height = 2;
  const uint8_t bytes[] = {16, 90, 100, 240, 235, 128, 50, 128,  // row 0: Y0 U Y1 V ...
                           17, 0,  18,  255, 19,  60,  20, 200};
  cv::Mat image;
  ASSERT_TRUE(
      ConvertToImage(kYuyv, bytes, sizeof(bytes), width, height, 8, OutputColor::kMono, &image)
          .ok());
  const uint8_t expected[2][4] = {{16, 100, 235, 50}, {17, 18, 19, 20}};
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      EXPECT_EQ(image.at<uint8_t>(y, x), expected[y][x]) << x << "," << y;
}

TEST(PixelConversion, YuyvBgrFollowsBt601) {
  // Pixel pairs share U and V; pick samples across the gamut.
  const int samples[][3] = {{16, 128, 128}, {235, 128, 128}, {81, 90, 240},  {145, 54, 34},
                            {41, 240, 110}, {126, 128, 128}, {200, 60, 180}, {60, 200, 60}};
  const int width = 2 * std::size(samples);
  std::vector<uint8_t> bytes;
  for (const auto& [y, u, v] : samples) {
    for (int value : {y, u, y, v}) bytes.push_back(static_cast<uint8_t>(value));
  }
  cv::Mat image;
  ASSERT_TRUE(ConvertToImage(kYuyv, bytes.data(), bytes.size(), width, 1, bytes.size(),
                             OutputColor::kBgr, &image)
                  .ok());
  ASSERT_EQ(image.type(), CV_8UC3);
  for (size_t i = 0; i < std::size(samples); ++i) {
    const cv::Vec3b expected = Bt601ToBgr(samples[i][0], samples[i][1], samples[i][2]);
    for (int k = 0; k < 2; ++k)
      for (int c = 0; c < 3; ++c)
        EXPECT_NEAR(image.at<cv::Vec3b>(0, 2 * i + k)[c], expected[c], 2) << "sample " << i;
  }
}

TEST(PixelConversion, Rgb24BecomesBgrExactly) {
  const uint8_t bytes[] = {10, 20, 30, 40, 50, 60};
  cv::Mat image;
  ASSERT_TRUE(
      ConvertToImage(PixelLayout::kRgb8, bytes, 6, 2, 1, 6, OutputColor::kBgr, &image).ok());
  EXPECT_EQ(image.at<cv::Vec3b>(0, 0), cv::Vec3b(30, 20, 10));
  EXPECT_EQ(image.at<cv::Vec3b>(0, 1), cv::Vec3b(60, 50, 40));
}

TEST(PixelConversion, Nv12MonoIsTheLumaPlane) {
  const int width = 4, height = 2;
  std::vector<uint8_t> bytes = {1, 2, 3, 4, 5, 6, 7, 8, 128, 128, 128, 128};
  cv::Mat mono, bgr;
  ASSERT_TRUE(ConvertToImage(kNv12, bytes.data(), bytes.size(), width, height, width,
                             OutputColor::kMono, &mono)
                  .ok());
  EXPECT_EQ(mono.at<uint8_t>(1, 3), 8);
  EXPECT_EQ(mono.at<uint8_t>(0, 1), 2);
  // One byte short of the chroma plane is a damaged frame.
  EXPECT_EQ(ConvertToImage(kNv12, bytes.data(), bytes.size() - 1, width, height, width,
                           OutputColor::kBgr, &bgr)
                .code(),
            StatusCode::kIncompleteFrame);
}

TEST(PixelConversion, BayerRggbOfAUniformColourDemosaicsToIt) {
  const int width = 8, height = 8;
  const uint8_t r = 200, g = 100, b = 40;
  std::vector<uint8_t> bytes(width * height);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      bytes[y * width + x] = (y % 2 == 0) ? (x % 2 == 0 ? r : g) : (x % 2 == 0 ? g : b);
  cv::Mat image;
  ASSERT_TRUE(ConvertToImage(PixelLayout::kBayerRggb8, bytes.data(), bytes.size(), width, height,
                             width, OutputColor::kBgr, &image)
                  .ok());
  EXPECT_EQ(image.at<cv::Vec3b>(4, 4), cv::Vec3b(b, g, r));
  EXPECT_EQ(image.at<cv::Vec3b>(3, 5), cv::Vec3b(b, g, r));
}

TEST(PixelConversion, MjpegDecodesAndRejectsDamage) {
  cv::Mat original(48, 64, CV_8UC1);
  for (int y = 0; y < original.rows; ++y)
    for (int x = 0; x < original.cols; ++x)
      original.at<uint8_t>(y, x) = static_cast<uint8_t>((x / 8 + y / 8) % 2 ? 220 : 30);
  std::vector<uint8_t> jpeg;
  ASSERT_TRUE(cv::imencode(".jpg", original, jpeg, {cv::IMWRITE_JPEG_QUALITY, 95}));
  cv::Mat decoded;
  ASSERT_TRUE(
      ConvertToImage(kMjpeg, jpeg.data(), jpeg.size(), 64, 48, 0, OutputColor::kMono, &decoded)
          .ok());
  EXPECT_LT(cv::norm(decoded, original, cv::NORM_L1) / original.total(), 3.0);
  ASSERT_TRUE(
      ConvertToImage(kMjpeg, jpeg.data(), jpeg.size(), 64, 48, 0, OutputColor::kBgr, &decoded)
          .ok());
  EXPECT_EQ(decoded.type(), CV_8UC3);

  EXPECT_EQ(
      ConvertToImage(kMjpeg, jpeg.data(), jpeg.size(), 640, 480, 0, OutputColor::kMono, &decoded)
          .code(),
      StatusCode::kIncompleteFrame);
  EXPECT_EQ(
      ConvertToImage(kMjpeg, jpeg.data(), jpeg.size() / 2, 64, 48, 0, OutputColor::kMono, &decoded)
          .code(),
      StatusCode::kIncompleteFrame);  // cut short on the bus
  std::vector<uint8_t> garbage(500, 0x5A);
  garbage[0] = 0xFF, garbage[1] = 0xD8, garbage[498] = 0xFF, garbage[499] = 0xD9;
  const Status status = ConvertToImage(kMjpeg, garbage.data(), garbage.size(), 64, 48, 0,
                                       OutputColor::kMono, &decoded);
  EXPECT_EQ(status.code(), StatusCode::kIncompleteFrame);
  EXPECT_NE(status.message().find("does not decode"), std::string::npos);
}

TEST(PixelConversion, RefusesShortBuffersEmptyFramesAndLossyRequests) {
  std::vector<uint8_t> bytes(100);
  cv::Mat image;
  EXPECT_EQ(
      ConvertToImage(kGrey, bytes.data(), bytes.size(), 10, 11, 10, OutputColor::kMono, &image)
          .code(),
      StatusCode::kIncompleteFrame);
  EXPECT_EQ(ConvertToImage(kYuyv, bytes.data(), bytes.size(), 10, 5, 10, OutputColor::kMono, &image)
                .code(),
            StatusCode::kInvalidArgument);  // pitch shorter than a row
  EXPECT_EQ(ConvertToImage(kGrey, bytes.data(), bytes.size(), 0, 10, 10, OutputColor::kMono, &image)
                .code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(
      ConvertToImage(kGrey, nullptr, bytes.size(), 10, 10, 10, OutputColor::kMono, &image).code(),
      StatusCode::kIncompleteFrame);
  // 16-bit grey is delivered as it is, never squeezed into 8 bits.
  EXPECT_EQ(ConvertToImage(PixelLayout::kMono16, bytes.data(), bytes.size(), 5, 5, 0,
                           OutputColor::kMono, &image)
                .code(),
            StatusCode::kUnsupported);
  EXPECT_EQ(ConvertToImage(PixelLayout::kMono16, bytes.data(), bytes.size(), 5, 5, 0,
                           OutputColor::kBgr, &image)
                .code(),
            StatusCode::kUnsupported);
}

// The wire side: what a GigE Vision camera (drivers/aravis/gige_server.h) sends, and back.

cv::Mat RandomImage(int type, int seed) {
  cv::Mat image(37, 53, type);  // odd sizes catch Bayer phase and stride mistakes
  cv::RNG rng(seed);
  rng.fill(image, cv::RNG::UNIFORM, 0, type == CV_16UC1 ? 65536 : 256);
  return image;
}

bool Equal(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

std::vector<uint8_t> ToWire(const cv::Mat& image, PixelLayout layout) {
  std::vector<uint8_t> wire(image.total() * PixelLayoutBytesPerPixel(layout));
  EXPECT_TRUE(
      ImageToLayout(image, cv::Rect(0, 0, image.cols, image.rows), layout, wire.data(), wire.size())
          .ok());
  return wire;
}

Status FromWire(const std::vector<uint8_t>& wire, int width, int height, PixelLayout layout,
                cv::Mat* image) {
  return ConvertToImage(layout, wire.data(), wire.size(), width, height, 0, OutputColor::kNative,
                        image);
}

TEST(PixelConversion, MonoAndRgbAreExactRoundTrips) {
  const struct {
    int type;
    PixelLayout layout;
  } cases[] = {{CV_8UC1, PixelLayout::kMono8},
               {CV_16UC1, PixelLayout::kMono16},
               {CV_8UC3, PixelLayout::kRgb8}};
  for (const auto& c : cases) {
    const cv::Mat image = RandomImage(c.type, 1);
    const std::vector<uint8_t> wire = ToWire(image, c.layout);
    cv::Mat back;
    ASSERT_TRUE(FromWire(wire, image.cols, image.rows, c.layout, &back).ok());
    EXPECT_TRUE(Equal(image, back)) << PixelLayoutName(c.layout);
  }
}

TEST(PixelConversion, Mono16IsLittleEndianOnTheWire) {
  cv::Mat image(1, 1, CV_16UC1, cv::Scalar(0x1234));
  const std::vector<uint8_t> wire = ToWire(image, PixelLayout::kMono16);
  EXPECT_EQ(wire[0], 0x34);
  EXPECT_EQ(wire[1], 0x12);
}

TEST(PixelConversion, RgbWireOrderIsRedFirst) {
  cv::Mat image(1, 1, CV_8UC3, cv::Scalar(10, 20, 30));  // B, G, R
  const std::vector<uint8_t> wire = ToWire(image, PixelLayout::kRgb8);
  EXPECT_EQ(wire, (std::vector<uint8_t>{30, 20, 10}));
}

// Demosaicing keeps every sample in the channel its pattern names, so on interior pixels the
// channel sampled there must come back exactly; this pins the pattern of each Bayer layout.
TEST(PixelConversion, BayerSamplesComeBackInTheirChannel) {
  const cv::Mat image = RandomImage(CV_8UC3, 2);
  const struct {
    PixelLayout layout;
    int channel[2][2];  // BGR channel at (row % 2, col % 2)
  } cases[] = {{PixelLayout::kBayerRggb8, {{2, 1}, {1, 0}}},
               {PixelLayout::kBayerGrbg8, {{1, 2}, {0, 1}}},
               {PixelLayout::kBayerGbrg8, {{1, 0}, {2, 1}}},
               {PixelLayout::kBayerBggr8, {{0, 1}, {1, 2}}}};
  for (const auto& c : cases) {
    const std::vector<uint8_t> wire = ToWire(image, c.layout);
    cv::Mat back;
    ASSERT_TRUE(FromWire(wire, image.cols, image.rows, c.layout, &back).ok());
    ASSERT_EQ(back.type(), CV_8UC3);
    int mismatches = 0;
    for (int y = 1; y + 1 < image.rows; ++y) {
      for (int x = 1; x + 1 < image.cols; ++x) {
        const int channel = c.channel[y % 2][x % 2];
        EXPECT_EQ(wire[y * image.cols + x], image.at<cv::Vec3b>(y, x)[channel]);
        mismatches += back.at<cv::Vec3b>(y, x)[channel] != image.at<cv::Vec3b>(y, x)[channel];
      }
    }
    EXPECT_EQ(mismatches, 0) << PixelLayoutName(c.layout);
  }
}

TEST(PixelConversion, RegionIsCutFromTheImage) {
  const cv::Mat image = RandomImage(CV_8UC1, 3);
  const cv::Rect roi(5, 7, 20, 11);
  std::vector<uint8_t> wire(roi.area());
  ASSERT_TRUE(ImageToLayout(image, roi, PixelLayout::kMono8, wire.data(), wire.size()).ok());
  cv::Mat back;
  ASSERT_TRUE(FromWire(wire, roi.width, roi.height, PixelLayout::kMono8, &back).ok());
  EXPECT_TRUE(Equal(image(roi), back));
}

TEST(PixelConversion, BadWireInputIsRefused) {
  std::vector<uint8_t> wire(10);
  cv::Mat out;
  EXPECT_EQ(FromWire(wire, 4, 4, PixelLayout::kMono8, &out).code(), StatusCode::kIncompleteFrame);
  const cv::Mat deep = RandomImage(CV_16UC1, 4);
  std::vector<uint8_t> big(deep.total() * 3);
  EXPECT_EQ(ImageToLayout(deep, cv::Rect(0, 0, deep.cols, deep.rows), PixelLayout::kMono8,
                          big.data(), big.size())
                .code(),
            StatusCode::kUnsupported);
  EXPECT_EQ(
      ImageToLayout(deep, cv::Rect(40, 0, 20, 5), PixelLayout::kMono16, big.data(), big.size())
          .code(),
      StatusCode::kInvalidArgument);
  const cv::Mat grey = RandomImage(CV_8UC1, 5);
  EXPECT_EQ(ImageToLayout(grey, cv::Rect(0, 0, 4, 4), PixelLayout::kMono8, big.data(), 15).code(),
            StatusCode::kInvalidArgument);  // a buffer short of the region
  EXPECT_EQ(
      ImageToLayout(grey, cv::Rect(0, 0, 4, 4), PixelLayout::kYuyv, big.data(), big.size()).code(),
      StatusCode::kUnsupported);
}

}  // namespace
}  // namespace raycal
