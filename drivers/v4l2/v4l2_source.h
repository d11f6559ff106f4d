// The V4L2 backend: a FrameSource over a Video4Linux2 capture node, `v4l2:/dev/videoN`, with
// memory-mapped streaming. See docs/drivers.md for the URI parameters, formats and controls.
//
// URI parameters:
//   output=mono|bgr   what NextFrame delivers (default mono: CV_8UC1, the luma of colour formats)
//   buffers=N         driver buffers to map, 2..32 (default 4); more absorbs consumer stalls
//   gain=N            the raw V4L2_CID_GAIN value (V4L2 defines no unit for gain, so
//                     StreamConfig::gain_db only accepts "auto", a negative value)
//
// Pixel formats offered by the device and converted (drivers/pixel_conversion.h, through
// V4l2FourccLayout below): GREY, YUYV, RGB3 (RGB24), BGR3, NV12,
// MJPG and 8-bit Bayer; StreamConfig::pixel_format names one, empty picks the first the device
// offers in that order (lossless first). A requested size the device cannot deliver exactly is
// refused (a calibration is only valid at one resolution), as is a format it does not offer.
//
// Controls: StreamConfig::exposure_us sets V4L2_CID_EXPOSURE_ABSOLUTE (100 us units, after
// switching V4L2_CID_EXPOSURE_AUTO to manual), negative selects the device's auto mode;
// gain_db < 0 sets V4L2_CID_AUTOGAIN. A control the device lacks answers kUnsupported.
// LockAutoExposure() reads the V4L2_CID_EXPOSURE_ABSOLUTE the automatic mode reached and sets it
// with V4L2_CID_EXPOSURE_AUTO manual, and V4L2_CID_AUTOGAIN off; Controls() lists the formats,
// the exposure range in microseconds and the automatic modes (docs/drivers.md).
//
// Failures: no such node kNotFound; permission denied kIoError naming the 'video' group; a node
// that is not a single-planar streaming capture device kUnsupported; the format in use by another
// process kBusy. The camera unplugged (poll POLLERR/POLLHUP, DQBUF ENODEV or EIO) is kDeviceLost
// from NextFrame, and every later NextFrame; Start() reopens the node. A buffer the driver flags
// as damaged, a sequence gap or an undecodable MJPEG frame counts in SourceStats::failed, the
// first as kIncompleteFrame. The source runs no thread: NextFrame polls the device itself.
#ifndef RAYCAL_DRIVERS_V4L2_V4L2_SOURCE_H_
#define RAYCAL_DRIVERS_V4L2_V4L2_SOURCE_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "drivers/frame_source.h"
#include "drivers/pixel_conversion.h"
#include "drivers/v4l2/v4l2_io.h"

namespace raycal {

// Opens `uri` (scheme v4l2) through `io`, which must outlive the source.
Status OpenV4l2Source(const SourceUri& uri, V4l2Io& io, std::unique_ptr<FrameSource>* source);
// Through the kernel; the factory registered for the v4l2 scheme.
Status OpenV4l2Source(const SourceUri& uri, std::unique_ptr<FrameSource>* source);

// Appends every capture node with its formats ("YUYV 640x480 1280x720"); nodes that are not
// capture devices (UVC metadata nodes) are left out. Returns the first failure to query a node
// after listing all the others.
Status ListV4l2Devices(V4l2Io& io, std::vector<DeviceInfo>* devices);
Status ListV4l2Devices(std::vector<DeviceInfo>* devices);

// The V4L2 fourcc of a four-character name ("YUYV"), also of the aliases "RGB24", "BGR24" and
// "MJPEG"; 0 for anything else.
uint32_t V4l2FourccFromName(const std::string& name);
// The memory layout of a fourcc this backend converts; false for the others (H264, ...).
bool V4l2FourccLayout(uint32_t fourcc, PixelLayout* layout);

}  // namespace raycal

#endif  // RAYCAL_DRIVERS_V4L2_V4L2_SOURCE_H_
