#include "drivers/aravis/genicam_format.h"

#include <arv.h>

namespace raycal {
namespace {

struct FormatRow {
  WireFormat format;
  const char* name;
  uint32_t code;
  PixelLayout layout;
};

const FormatRow kFormats[] = {
    {WireFormat::kMono8, "Mono8", ARV_PIXEL_FORMAT_MONO_8, PixelLayout::kMono8},
    {WireFormat::kMono16, "Mono16", ARV_PIXEL_FORMAT_MONO_16, PixelLayout::kMono16},
    {WireFormat::kRgb8, "RGB8", ARV_PIXEL_FORMAT_RGB_8_PACKED, PixelLayout::kRgb8},
    {WireFormat::kBayerRg8, "BayerRG8", ARV_PIXEL_FORMAT_BAYER_RG_8, PixelLayout::kBayerRggb8},
    {WireFormat::kBayerGr8, "BayerGR8", ARV_PIXEL_FORMAT_BAYER_GR_8, PixelLayout::kBayerGrbg8},
    {WireFormat::kBayerGb8, "BayerGB8", ARV_PIXEL_FORMAT_BAYER_GB_8, PixelLayout::kBayerGbrg8},
    {WireFormat::kBayerBg8, "BayerBG8", ARV_PIXEL_FORMAT_BAYER_BG_8, PixelLayout::kBayerBggr8},
};

const FormatRow& Row(WireFormat format) {
  for (const FormatRow& row : kFormats)
    if (row.format == format) return row;
  return kFormats[0];  // unreachable: every enumerator has a row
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

PixelLayout WireFormatLayout(WireFormat format) { return Row(format).layout; }

}  // namespace raycal
