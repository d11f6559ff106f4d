// The libcamera backend: a FrameSource over one libcamera camera, `libcamera:CAMERA_ID` (the id
// `raycal devices` prints, e.g. "/base/soc/i2c0mux/i2c@1/imx219@10"). See docs/drivers.md.
//
// URI parameters:
//   output=mono|bgr          what NextFrame delivers (default mono: CV_8UC1)
//   role=viewfinder|raw      the libcamera StreamRole (default viewfinder, processed by the ISP;
//                            raw gives the sensor's Bayer data, of which 8-bit is converted)
//   queue=N                  completed frames held for the consumer, 1..16 (default 4); when it
//                            is full the oldest is dropped and counted in SourceStats::failed
//
// Pixel formats (libcamera names): R8, YUYV, NV12, BGR888, RGB888, SRGGB8/SGRBG8/SGBRG8/SBGGR8,
// MJPEG; StreamConfig::pixel_format names one, empty takes the camera's choice for the role if it
// is one of these, else the first of them it offers. Controls().formats lists those of them the
// role's StreamFormats offer, with their sizes (or size range); a format or size they do not list
// is refused (kUnsupported) naming those they do. Controls: exposure_us sets ExposureTime and
// gain_db AnalogueGain (10^(dB/20)), both with AeEnable off; negative values turn AeEnable on.
// libcamera 0.0.3 switches exposure and gain to automatic together, so one automatic and the
// other fixed is refused. frames_per_second sets FrameDurationLimits. Controls() reports the
// camera's ControlInfoMap (ExposureTime, AnalogueGain as dB, FrameDurationLimits as frames/s,
// AeEnable); Info() the exposure, gain and frame duration of the last completed request's
// metadata. LockAutoExposure puts that exposure and gain, with AeEnable off, on every request
// queued afterwards (libcamera sets controls per request); the frames already queued follow.
//
// Threading: libcamera completes requests on its own thread; the buffer is converted there,
// handed back to the camera at once, and the frame queued for NextFrame, which waits on it.
// Failures: unknown camera kNotFound (naming `raycal devices`), held by another process kBusy,
// a frame libcamera flags as failed kIncompleteFrame, the camera gone (disconnected signal)
// kDeviceLost after the frames already queued are delivered; Start() then acquires it again.
#ifndef RAYCAL_DRIVERS_LIBCAMERA_LIBCAMERA_SOURCE_H_
#define RAYCAL_DRIVERS_LIBCAMERA_LIBCAMERA_SOURCE_H_

#include <memory>
#include <vector>

#include "drivers/frame_source.h"
#include "drivers/libcamera/camera_adapter.h"

namespace raycal {

// Opens `uri` (scheme libcamera) on `system`.
Status OpenLibcameraSource(const SourceUri& uri, std::shared_ptr<CameraSystem> system,
                           std::unique_ptr<FrameSource>* source);
// On the process's libcamera camera manager; the factory registered for the libcamera scheme.
Status OpenLibcameraSource(const SourceUri& uri, std::unique_ptr<FrameSource>* source);

// Appends the cameras of `system` as libcamera: URIs with their viewfinder formats.
Status ListLibcameraDevices(CameraSystem& system, std::vector<DeviceInfo>* devices);
Status ListLibcameraDevices(std::vector<DeviceInfo>* devices);

// libcamera's name of a DRM fourcc ("R8", "RGB888", ...), or the four characters for others.
std::string LibcameraFormatName(uint32_t drm_fourcc);
// The inverse, for the formats this backend converts; 0 for any other name.
uint32_t LibcameraFormatFromName(const std::string& name);

}  // namespace raycal

#endif  // RAYCAL_DRIVERS_LIBCAMERA_LIBCAMERA_SOURCE_H_
