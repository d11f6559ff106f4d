// GigE Vision pixel formats as GenICam names them (PFNC names and codes), and the memory layout of
// each for the one converter (drivers/pixel_conversion.h). Only names live here; conversions are
// there, shared with the V4L2 and libcamera backends.
//
// Wire layouts, as GigE Vision sends them: rows top to bottom without padding; Mono16 is 16-bit
// little-endian; RGB8 is R, G, B per pixel; Bayer*8 is one 8-bit sample per pixel whose colour is
// given by the pattern named from the top-left 2x2 block (BayerRG8: R G / G B).
#ifndef RAYCAL_DRIVERS_ARAVIS_GENICAM_FORMAT_H_
#define RAYCAL_DRIVERS_ARAVIS_GENICAM_FORMAT_H_

#include <cstdint>
#include <string>
#include <vector>

#include "drivers/pixel_conversion.h"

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
// The memory layout of `format` on the wire.
PixelLayout WireFormatLayout(WireFormat format);

}  // namespace raycal

#endif  // RAYCAL_DRIVERS_ARAVIS_GENICAM_FORMAT_H_
