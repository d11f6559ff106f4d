// The thin seam between the libcamera backend's capture logic (libcamera_source.cc) and the
// libcamera library. The real implementation (libcamera_0_0_3.cc) is the one file that calls the
// libcamera API, so the calls that changed after Debian 12's libcamera 0.0.3 live in one place;
// tests put a replaying fake (fake_camera_adapter.h) behind the same interface.
//
// Threading: completions and disconnection are reported on the adapter's own thread (libcamera's
// camera manager thread, or the fake's), never on the consumer's. The callbacks must not call
// back into Start or Stop; Requeue may be called from them, and SetRequestControls from the
// consumer's thread while they run.
#ifndef RAYCAL_DRIVERS_LIBCAMERA_CAMERA_ADAPTER_H_
#define RAYCAL_DRIVERS_LIBCAMERA_CAMERA_ADAPTER_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "drivers/status.h"

namespace raycal {

enum class CameraRole { kViewfinder, kRaw };

// A pixel format as libcamera names it: a DRM fourcc ("R8  ", "YUYV", "RG24" for RGB888 ...).
struct CameraStreamFormat {
  uint32_t drm_fourcc = 0;
  int width = 0;            // pixels
  int height = 0;           // pixels
  unsigned int stride = 0;  // bytes between rows of the first plane
};

// What one pixel format of a stream offers (libcamera::StreamFormats, for the stream's role): the
// discrete sizes (pixels), or, when there are none, any size from min to max (its SizeRange).
struct CameraFormatSizes {
  uint32_t drm_fourcc = 0;
  struct Size {
    int width = 0;   // pixels
    int height = 0;  // pixels
  };
  std::vector<Size> sizes;
  Size min, max;  // when sizes is empty
};

struct CameraStreamRequest {
  CameraRole role = CameraRole::kViewfinder;
  std::optional<uint32_t> drm_fourcc;  // unset: the camera's choice for the role
  int width = 0, height = 0;           // 0: the camera's choice
};

// Controls applied at start, or on requests. Unset: left as the camera has them.
struct CameraControls {
  std::optional<bool> auto_exposure;         // libcamera AeEnable (exposure and gain together)
  std::optional<int32_t> exposure_us;        // libcamera ExposureTime, microseconds
  std::optional<float> analogue_gain;        // libcamera AnalogueGain, linear factor (1.0 = 0 dB)
  std::optional<int64_t> frame_duration_us;  // FrameDurationLimits, both limits
};

// The limits of one numeric control, in the unit of its CameraControls field.
struct CameraControlRange {
  double min = 0.0;
  double max = 0.0;
};

// What the camera's ControlInfoMap (Camera::controls()) offers; unset: the camera lacks it.
struct CameraCapabilities {
  std::optional<CameraControlRange> exposure_us;        // ExposureTime, microseconds
  std::optional<CameraControlRange> analogue_gain;      // AnalogueGain, linear factor
  std::optional<CameraControlRange> frame_duration_us;  // FrameDurationLimits, microseconds
  bool auto_exposure = false;                           // AeEnable
};

// What a completed request's metadata (Request::metadata()) says the camera applied; unset where
// it does not say.
struct CameraMetadata {
  std::optional<int32_t> exposure_us;        // ExposureTime, microseconds
  std::optional<float> analogue_gain;        // AnalogueGain, linear factor
  std::optional<int64_t> frame_duration_us;  // FrameDuration, microseconds
};

// One completed request's buffer, valid only during the callback that hands it over.
struct CompletedBuffer {
  uint64_t cookie = 0;                           // pass to Requeue once the data is copied
  std::vector<std::span<const uint8_t>> planes;  // bytes used of each plane
  bool complete = true;                          // false: libcamera flagged the frame as failed
  uint64_t sequence = 0;
  int64_t timestamp_ns = 0;  // CLOCK_MONOTONIC, start of exposure
  CameraMetadata metadata;   // the controls the camera applied to this frame
};

struct CameraDescription {
  std::string id;                          // what goes after "libcamera:"
  std::string model;                       // "imx219", "" when the camera does not say
  std::vector<CameraFormatSizes> formats;  // of the viewfinder role
};

class CameraDevice {
 public:
  virtual ~CameraDevice() = default;  // stops and releases the camera

  // Generates a configuration for one stream of `request.role`, adjusts it to `request`, validates
  // and applies it. A format or size the camera would change is refused (kUnsupported) naming what
  // it offers. On success *applied is what the stream will deliver.
  virtual Status Configure(const CameraStreamRequest& request, CameraStreamFormat* applied) = 0;
  // Allocates buffers, queues one request per buffer and starts the camera with `controls`.
  // `on_complete` runs for every completed request; `on_disconnect` once if the camera goes away.
  virtual Status Start(const CameraControls& controls,
                       std::function<void(const CompletedBuffer&)> on_complete,
                       std::function<void()> on_disconnect) = 0;
  // Hands the buffer of request `cookie` back to the camera, carrying the request controls.
  virtual Status Requeue(uint64_t cookie) = 0;
  // While started: `controls` go on every request queued from now on (libcamera 0.0.3 sets
  // controls per request, Request::controls()); requests already queued keep theirs. A control
  // the camera lacks is kUnsupported and nothing changes. Start clears them.
  virtual Status SetRequestControls(const CameraControls& controls) = 0;
  // The camera's controls and their limits.
  virtual CameraCapabilities Capabilities() const = 0;
  // The pixel formats and sizes a stream of `role` offers (StreamFormats of the configuration
  // libcamera generates for it), in the camera's order.
  virtual std::vector<CameraFormatSizes> StreamFormats(CameraRole role) const = 0;
  // Stops the camera; no callback runs after Stop returns. Buffers are freed.
  virtual Status Stop() = 0;
};

// The camera manager. Only one may exist per process (a libcamera rule), so the real one is shared.
class CameraSystem {
 public:
  virtual ~CameraSystem() = default;
  virtual std::vector<CameraDescription> Cameras() = 0;
  // Acquires camera `id` for exclusive use: kNotFound when absent, kBusy when another process
  // holds it.
  virtual Status Acquire(const std::string& id, std::unique_ptr<CameraDevice>* device) = 0;
};

// The process's libcamera camera manager, started on first use and shared while referenced.
Status GetLibcameraSystem(std::shared_ptr<CameraSystem>* system);

}  // namespace raycal

#endif  // RAYCAL_DRIVERS_LIBCAMERA_CAMERA_ADAPTER_H_
