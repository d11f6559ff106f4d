#include "drivers/libcamera/fake_camera_adapter.h"

#include <algorithm>
#include <opencv2/imgproc.hpp>

#include "drivers/libcamera/libcamera_source.h"
#include "drivers/pixel_conversion.h"

namespace raycal {
namespace {

constexpr uint32_t kR8 = MakeFourcc('R', '8', ' ', ' ');
constexpr uint32_t kBgr888 = MakeFourcc('B', 'G', '2', '4');
constexpr uint32_t kNv12 = MakeFourcc('N', 'V', '1', '2');

// The planes of `bgr` in `fourcc`, rows packed (stride = width * bytes per pixel).
std::vector<std::vector<uint8_t>> Encode(const cv::Mat& bgr, uint32_t fourcc) {
  cv::Mat converted;
  if (fourcc == kBgr888)
    cv::cvtColor(bgr, converted, cv::COLOR_BGR2RGB);
  else
    cv::cvtColor(bgr, converted, cv::COLOR_BGR2GRAY);
  converted = converted.clone();  // continuous
  std::vector<std::vector<uint8_t>> planes{{converted.datastart, converted.dataend}};
  if (fourcc == kNv12) planes.emplace_back(bgr.total() / 2, uint8_t{128});
  return planes;
}

// `update`'s controls that are set, over `base`.
CameraControls Overlay(CameraControls base, const CameraControls& update) {
  if (update.auto_exposure) base.auto_exposure = update.auto_exposure;
  if (update.exposure_us) base.exposure_us = update.exposure_us;
  if (update.analogue_gain) base.analogue_gain = update.analogue_gain;
  if (update.frame_duration_us) base.frame_duration_us = update.frame_duration_us;
  return base;
}

// What every format of `camera` offers.
CameraFormatSizes SizesOf(const FakeLibcamera& camera, uint32_t fourcc) {
  CameraFormatSizes offered;
  offered.drm_fourcc = fourcc;
  if (camera.size_range_max.width > 0) {
    offered.min = {camera.size_range_min.width, camera.size_range_min.height};
    offered.max = {camera.size_range_max.width, camera.size_range_max.height};
    return offered;
  }
  const std::vector<cv::Size> sizes =
      camera.sizes.empty() ? std::vector{camera.frames.at(0).size()} : camera.sizes;
  for (const cv::Size& size : sizes) offered.sizes.push_back({size.width, size.height});
  return offered;
}

std::vector<CameraFormatSizes> FormatsOf(const FakeLibcamera& camera) {
  std::vector<CameraFormatSizes> formats;
  for (uint32_t fourcc : camera.drm_fourccs) formats.push_back(SizesOf(camera, fourcc));
  return formats;
}

bool HasExposureControl(const CameraControls& controls) {
  return controls.auto_exposure || controls.exposure_us || controls.analogue_gain;
}

}  // namespace

struct FakeCameraSystem::State {
  FakeLibcamera camera;
  mutable std::mutex mutex;
  std::condition_variable changed;
  bool present = true;
  bool acquired = false;
  bool running = false;
  bool disconnect_pending = false;
  bool delivering = false;
  bool forever = false;
  bool fail_next = false;
  uint64_t allowance = 0;
  uint32_t skip = 0;
  uint32_t sequence = 0;
  uint64_t frame_number = 0;
  CameraStreamFormat format;
  CameraControls controls;                                 // at start
  CameraControls request_controls;                         // put on requests queued from now on
  CameraControls applied;                                  // in effect on the sensor
  std::deque<std::pair<uint64_t, CameraControls>> queued;  // cookie, the request's controls
  std::function<void(const CompletedBuffer&)> on_complete;
  std::function<void()> on_disconnect;
  std::thread thread;
};

class FakeCameraSystem::Device : public CameraDevice {
 public:
  explicit Device(State& state) : state_(state) {}
  ~Device() override {
    static_cast<void>(Stop());  // a destructor has no one to report to
    std::lock_guard lock(state_.mutex);
    state_.acquired = false;
  }

  Status Configure(const CameraStreamRequest& request, CameraStreamFormat* applied) override {
    std::lock_guard lock(state_.mutex);
    const FakeLibcamera& camera = state_.camera;
    if (!state_.present) return Status(StatusCode::kDeviceLost, "camera " + camera.id + " is gone");
    const uint32_t fourcc = request.drm_fourcc.value_or(camera.drm_fourccs.at(0));
    const CameraFormatSizes offered = SizesOf(camera, fourcc);
    cv::Size size = offered.sizes.empty()
                        ? cv::Size(offered.max.width, offered.max.height)
                        : cv::Size(offered.sizes[0].width, offered.sizes[0].height);
    if (request.width > 0 && request.height > 0) size = cv::Size(request.width, request.height);
    bool size_offered = offered.sizes.empty() && size.width >= offered.min.width &&
                        size.width <= offered.max.width && size.height >= offered.min.height &&
                        size.height <= offered.max.height;
    for (const CameraFormatSizes::Size& listed : offered.sizes)
      size_offered = size_offered || (listed.width == size.width && listed.height == size.height);
    const bool format_offered = std::find(camera.drm_fourccs.begin(), camera.drm_fourccs.end(),
                                          fourcc) != camera.drm_fourccs.end();
    if (!format_offered || !size_offered) {
      return Status(StatusCode::kUnsupported, "camera " + camera.id + " cannot deliver " +
                                                  LibcameraFormatName(fourcc) +
                                                  " at the size asked");
    }
    state_.format = {fourcc, size.width, size.height,
                     static_cast<unsigned>(size.width * (fourcc == kBgr888 ? 3 : 1))};
    *applied = state_.format;
    return Status::Ok();
  }

  Status Start(const CameraControls& controls,
               std::function<void(const CompletedBuffer&)> on_complete,
               std::function<void()> on_disconnect) override {
    std::lock_guard lock(state_.mutex);
    if (state_.format.drm_fourcc == 0)
      return Status(StatusCode::kWrongState, "Start before Configure");
    if (HasExposureControl(controls) && !state_.camera.has_exposure_controls)
      return Status(StatusCode::kUnsupported,
                    "camera " + state_.camera.id + " has no AeEnable control");
    state_.controls = controls;
    state_.applied = controls;
    state_.request_controls = {};
    state_.on_complete = std::move(on_complete);
    state_.on_disconnect = std::move(on_disconnect);
    state_.queued.clear();
    for (uint64_t cookie = 0; cookie < state_.camera.buffer_count; ++cookie)
      state_.queued.push_back({cookie, {}});
    state_.running = true;
    state_.thread = std::thread([this] { Run(); });
    return Status::Ok();
  }

  Status Requeue(uint64_t cookie) override {
    std::lock_guard lock(state_.mutex);
    if (!state_.running) return Status(StatusCode::kWrongState, "camera not running");
    state_.queued.push_back({cookie, state_.request_controls});
    state_.changed.notify_all();
    return Status::Ok();
  }

  Status SetRequestControls(const CameraControls& controls) override {
    std::lock_guard lock(state_.mutex);
    if (!state_.running) return Status(StatusCode::kWrongState, "camera not running");
    if (HasExposureControl(controls) && !state_.camera.has_exposure_controls)
      return Status(StatusCode::kUnsupported,
                    "camera " + state_.camera.id + " has no AeEnable control");
    state_.request_controls = controls;
    return Status::Ok();
  }

  CameraCapabilities Capabilities() const override {
    std::lock_guard lock(state_.mutex);
    const FakeLibcamera& camera = state_.camera;
    CameraCapabilities capabilities;
    capabilities.frame_duration_us = camera.frame_duration_range_us;
    if (camera.has_exposure_controls) {
      capabilities.exposure_us = camera.exposure_range_us;
      capabilities.analogue_gain = camera.gain_range;
      capabilities.auto_exposure = true;
    }
    return capabilities;
  }

  std::vector<CameraFormatSizes> StreamFormats(CameraRole) const override {
    std::lock_guard lock(state_.mutex);
    return FormatsOf(state_.camera);
  }

  Status Stop() override {
    {
      std::lock_guard lock(state_.mutex);
      state_.running = false;
      state_.changed.notify_all();
    }
    if (state_.thread.joinable()) state_.thread.join();
    std::lock_guard lock(state_.mutex);
    state_.queued.clear();
    state_.changed.notify_all();
    return Status::Ok();
  }

 private:
  // The camera's own thread, like libcamera's: completes requests as the allowance permits.
  void Run() {
    std::unique_lock lock(state_.mutex);
    while (true) {
      state_.changed.wait(lock, [this] {
        return !state_.running || state_.disconnect_pending ||
               (state_.present && (state_.forever || state_.allowance > 0) &&
                !state_.queued.empty());
      });
      if (!state_.running) return;
      if (state_.disconnect_pending) {
        state_.disconnect_pending = false;
        lock.unlock();
        state_.on_disconnect();
        lock.lock();
        state_.changed.notify_all();
        continue;
      }
      const auto [cookie, request_controls] = state_.queued.front();
      state_.queued.pop_front();
      state_.applied = Overlay(state_.applied, request_controls);
      const uint64_t n = state_.frame_number++;
      cv::Mat scene = state_.camera.frames[n % state_.camera.frames.size()];
      if (scene.cols != state_.format.width || scene.rows != state_.format.height)
        cv::resize(scene, scene, cv::Size(state_.format.width, state_.format.height), 0, 0,
                   cv::INTER_AREA);
      const std::vector<std::vector<uint8_t>> planes = Encode(scene, state_.format.drm_fourcc);
      CompletedBuffer completed;
      completed.cookie = cookie;
      state_.sequence += state_.skip;
      state_.skip = 0;
      completed.sequence = state_.sequence++;
      completed.timestamp_ns = static_cast<int64_t>(completed.sequence) * 33333333;
      completed.complete = !state_.fail_next;
      state_.fail_next = false;
      for (const auto& plane : planes) completed.planes.emplace_back(plane.data(), plane.size());
      completed.metadata = Metadata(n);
      if (!state_.forever) --state_.allowance;
      state_.delivering = true;
      lock.unlock();
      state_.on_complete(completed);
      lock.lock();
      state_.delivering = false;
      state_.changed.notify_all();
    }
  }

  // What frame `n` was exposed with, under state_.applied.
  CameraMetadata Metadata(uint64_t n) const {
    const FakeLibcamera& camera = state_.camera;
    const CameraControls& applied = state_.applied;
    CameraMetadata metadata;
    metadata.frame_duration_us = applied.frame_duration_us.value_or(camera.frame_duration_us);
    if (!camera.has_exposure_controls) return metadata;
    const bool automatic = applied.auto_exposure.value_or(true);
    const int32_t auto_exposure_us =
        camera.auto_exposure_us + static_cast<int32_t>(n) * camera.auto_exposure_step_us;
    const float auto_gain = camera.auto_gain + static_cast<float>(n) * camera.auto_gain_step;
    metadata.exposure_us =
        automatic ? auto_exposure_us : applied.exposure_us.value_or(auto_exposure_us);
    metadata.analogue_gain = automatic ? auto_gain : applied.analogue_gain.value_or(auto_gain);
    return metadata;
  }

  State& state_;
};

FakeCameraSystem::FakeCameraSystem(std::vector<FakeLibcamera> cameras) {
  for (FakeLibcamera& camera : cameras) {
    cameras_.push_back(std::make_unique<State>());
    cameras_.back()->camera = std::move(camera);
  }
}

FakeCameraSystem::~FakeCameraSystem() = default;

std::vector<CameraDescription> FakeCameraSystem::Cameras() {
  std::vector<CameraDescription> cameras;
  for (const auto& state : cameras_) {
    std::lock_guard lock(state->mutex);
    if (!state->present) continue;
    CameraDescription description{state->camera.id, state->camera.model, FormatsOf(state->camera)};
    cameras.push_back(std::move(description));
  }
  return cameras;
}

Status FakeCameraSystem::Acquire(const std::string& id, std::unique_ptr<CameraDevice>* device) {
  for (const auto& state : cameras_) {
    std::lock_guard lock(state->mutex);
    if (state->camera.id != id || !state->present) continue;
    if (state->acquired) return Status(StatusCode::kBusy, "camera " + id + " is acquired already");
    state->acquired = true;
    *device = std::make_unique<Device>(*state);
    return Status::Ok();
  }
  return Status(StatusCode::kNotFound, "libcamera knows no camera '" + id +
                                           "'; 'raycal devices' lists the cameras present");
}

void FakeCameraSystem::Deliver(uint64_t frames, size_t index) {
  State& state = *cameras_.at(index);
  std::lock_guard lock(state.mutex);
  state.allowance += frames;
  state.changed.notify_all();
}

void FakeCameraSystem::DeliverForever(size_t index) {
  State& state = *cameras_.at(index);
  std::lock_guard lock(state.mutex);
  state.forever = true;
  state.changed.notify_all();
}

void FakeCameraSystem::FailNextFrame(size_t index) {
  std::lock_guard lock(cameras_.at(index)->mutex);
  cameras_[index]->fail_next = true;
}

void FakeCameraSystem::SkipSequence(uint32_t count, size_t index) {
  std::lock_guard lock(cameras_.at(index)->mutex);
  cameras_[index]->skip += count;
}

void FakeCameraSystem::Disconnect(size_t index) {
  State& state = *cameras_.at(index);
  std::lock_guard lock(state.mutex);
  state.present = false;
  state.disconnect_pending = state.running;
  state.changed.notify_all();
}

void FakeCameraSystem::Reconnect(size_t index) {
  State& state = *cameras_.at(index);
  std::lock_guard lock(state.mutex);
  state.present = true;
  state.sequence = 0;
  state.allowance = 0;
}

void FakeCameraSystem::WaitUntilIdle(size_t index) {
  State& state = *cameras_.at(index);
  std::unique_lock lock(state.mutex);
  state.changed.wait(lock, [&] {
    return !state.running || (!state.delivering && !state.disconnect_pending &&
                              (state.allowance == 0 || !state.present));
  });
}

bool FakeCameraSystem::Acquired(size_t index) const {
  std::lock_guard lock(cameras_.at(index)->mutex);
  return cameras_[index]->acquired;
}

CameraControls FakeCameraSystem::StartControls(size_t index) const {
  std::lock_guard lock(cameras_.at(index)->mutex);
  return cameras_[index]->controls;
}

CameraControls FakeCameraSystem::RequestControls(size_t index) const {
  std::lock_guard lock(cameras_.at(index)->mutex);
  return cameras_[index]->request_controls;
}

size_t FakeCameraSystem::QueuedBuffers(size_t index) const {
  std::lock_guard lock(cameras_.at(index)->mutex);
  return cameras_[index]->queued.size();
}

}  // namespace raycal
