#include "drivers/aravis/genicam_format.h"

#include <gtest/gtest.h>

namespace raycal {
namespace {

TEST(GenicamFormat, NamesAndCodesRoundTrip) {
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

// PFNC names a Bayer pattern by its top-left 2x2 block, as the converter's layouts do.
TEST(GenicamFormat, EachNameHasTheLayoutItSays) {
  const struct {
    const char* name;
    PixelLayout layout;
  } cases[] = {{"Mono8", PixelLayout::kMono8},         {"Mono16", PixelLayout::kMono16},
               {"RGB8", PixelLayout::kRgb8},           {"BayerRG8", PixelLayout::kBayerRggb8},
               {"BayerGR8", PixelLayout::kBayerGrbg8}, {"BayerGB8", PixelLayout::kBayerGbrg8},
               {"BayerBG8", PixelLayout::kBayerBggr8}};
  ASSERT_EQ(SupportedWireFormats().size(), std::size(cases));
  for (const auto& c : cases) {
    WireFormat format;
    ASSERT_TRUE(ParseWireFormat(c.name, &format)) << c.name;
    EXPECT_EQ(WireFormatLayout(format), c.layout) << c.name;
  }
}

}  // namespace
}  // namespace raycal
