// A replaying CameraSystem for tests: cameras that deliver recorded or generated frames through
// the CameraDevice interface the way libcamera does, completing requests on their own thread.
//
// Delivery is metered so tests are deterministic: a started camera completes one request per
// frame allowed by Deliver(n) (or without limit after DeliverForever()), each as soon as a queued
// buffer is free. Formats: R8 (the frame's grey), BGR888 (R G B in memory) and NV12 (two planes:
// the frame's grey as luma, neutral chroma), at the frames' size.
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
  size_t buffer_count = 4;
  bool has_exposure_controls = true;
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
  size_t QueuedBuffers(size_t index = 0) const;

 private:
  class Device;
  struct State;
  std::vector<std::unique_ptr<State>> cameras_;
};

}  // namespace raycal

#endif  // RAYCAL_DRIVERS_LIBCAMERA_FAKE_CAMERA_ADAPTER_H_
