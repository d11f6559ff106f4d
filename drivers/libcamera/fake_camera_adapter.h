// A replaying CameraSystem for tests: cameras that deliver recorded or generated frames through
// the CameraDevice interface the way libcamera does, completing requests on their own thread.
//
// Delivery is metered so tests are deterministic: a started camera completes one request per
// frame allowed by Deliver(n) (or without limit after DeliverForever()), each as soon as a queued
// buffer is free. Formats: R8 (the frame's grey), BGR888 (R G B in memory) and NV12 (two planes:
// the frame's grey as luma, neutral chroma), every one at the sizes offered (the frames' size
// unless told), the frames resized to the size configured. Both roles offer the same.
//
// Controls: the camera reports the limits below as its ControlInfoMap, and every completed
// request's metadata says what it applied. The controls in effect are the start controls, then
// those of each completed request (set by SetRequestControls on the requests queued after it),
// kept as libcamera keeps them. Under automatic exposure (AeEnable unset or on) the exposure and
// gain drift as an automatic exposure converging: frame n (counted since the camera was created)
// is exposed auto_exposure_us + n * auto_exposure_step_us with gain auto_gain + n * auto_gain_step.
#ifndef RAYCAL_DRIVERS_LIBCAMERA_FAKE_CAMERA_ADAPTER_H_
#define RAYCAL_DRIVERS_LIBCAMERA_FAKE_CAMERA_ADAPTER_H_

#include <condition_variable>
#include <deque>
#include <mutex>
#include <opencv2/core/mat.hpp>
#include <thread>

#include "drivers/libcamera/camera_adapter.h"

namespace raycal {

struct FakeLibcamera {
  std::string id = "/base/fake/camera@0";
  std::string model = "fakecam";
  std::vector<uint32_t> drm_fourccs;  // offered formats, the camera's choice first
  std::vector<cv::Mat> frames;        // replayed in a loop, CV_8UC3 BGR, all one size
  // The sizes offered, the first the camera's choice; empty: the frames' size. With
  // size_range_max set (width > 0): instead any size from size_range_min to it (a SizeRange).
  std::vector<cv::Size> sizes;
  cv::Size size_range_min, size_range_max;
  size_t buffer_count = 4;
  bool has_exposure_controls = true;  // AeEnable, ExposureTime, AnalogueGain
  CameraControlRange exposure_range_us{20.0, 66000.0};
  CameraControlRange gain_range{1.0, 16.0};                        // linear
  CameraControlRange frame_duration_range_us{16666.0, 1000000.0};  // always present
  int32_t auto_exposure_us = 10000;
  int32_t auto_exposure_step_us = 100;
  float auto_gain = 2.0f;
  float auto_gain_step = 0.125f;
  int64_t frame_duration_us = 33333;  // while FrameDurationLimits is not set
};

class FakeCameraSystem : public CameraSystem {
 public:
  explicit FakeCameraSystem(std::vector<FakeLibcamera> cameras);
  ~FakeCameraSystem() override;

  std::vector<CameraDescription> Cameras() override;
  Status Acquire(const std::string& id, std::unique_ptr<CameraDevice>* device) override;

  // Metering and faults, for camera `index`.
  void Deliver(uint64_t frames, size_t index = 0);
  void DeliverForever(size_t index = 0);
  void FailNextFrame(size_t index = 0);                 // completes with FrameError
  void SkipSequence(uint32_t count, size_t index = 0);  // the next sequence numbers are lost
  void Disconnect(size_t index = 0);                    // the camera disappears, as when unplugged
  void Reconnect(size_t index = 0);
  // Blocks until camera `index` has delivered every frame allowed so far, or is stopped.
  void WaitUntilIdle(size_t index = 0);

  // Inspection.
  bool Acquired(size_t index = 0) const;
  CameraControls StartControls(size_t index = 0) const;
  CameraControls RequestControls(size_t index = 0) const;  // the last SetRequestControls
  size_t QueuedBuffers(size_t index = 0) const;

 private:
  class Device;
  struct State;
  std::vector<std::unique_ptr<State>> cameras_;
};

}  // namespace raycal

#endif  // RAYCAL_DRIVERS_LIBCAMERA_FAKE_CAMERA_ADAPTER_H_
