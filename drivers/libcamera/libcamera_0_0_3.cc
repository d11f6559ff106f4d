// The real CameraSystem over libcamera 0.0.3, the version Debian 12 ships. This is the only file
// that calls the libcamera API. Calls that later libcamera versions changed, to revisit here
// (and only here) when moving on:
//   - Camera::generateConfiguration takes a StreamRoles vector; from 0.1 a Span<const StreamRole>.
//   - AeEnable switches exposure and gain to automatic together; later versions split it into
//     per-control modes (ExposureTimeMode, AnalogueGainMode) and deprecate AeEnable.
//   - ControlList::get returns std::optional (already so in 0.0.3; it returned T before).
//   - Buffers are mapped here with mmap of each plane's dmabuf; there is no public
//     MappedFrameBuffer helper in 0.0.3.
#include <fcntl.h>
#include <libcamera/camera.h>
#include <libcamera/camera_manager.h>
#include <libcamera/control_ids.h>
#include <libcamera/framebuffer.h>
#include <libcamera/framebuffer_allocator.h>
#include <libcamera/property_ids.h>
#include <libcamera/request.h>
#include <libcamera/stream.h>
#include <sys/mman.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <map>
#include <mutex>
#include <optional>

#include "drivers/libcamera/camera_adapter.h"
#include "drivers/libcamera/libcamera_source.h"

namespace raycal {
namespace {

// Every pixel format of `formats` with its discrete sizes, or its size range when it lists none.
std::vector<CameraFormatSizes> FormatsOf(const libcamera::StreamFormats& formats) {
  std::vector<CameraFormatSizes> result;
  const auto size_of = [](const libcamera::Size& size) {
    return CameraFormatSizes::Size{static_cast<int>(size.width), static_cast<int>(size.height)};
  };
  for (const libcamera::PixelFormat& format : formats.pixelformats()) {
    CameraFormatSizes offered;
    offered.drm_fourcc = format.fourcc();
    for (const libcamera::Size& size : formats.sizes(format))
      offered.sizes.push_back(size_of(size));
    if (offered.sizes.empty()) {  // a continuous range
      const libcamera::SizeRange range = formats.range(format);
      offered.min = size_of(range.min);
      offered.max = size_of(range.max);
    }
    result.push_back(std::move(offered));
  }
  return result;
}

// A number control value as a double (the first element of an array); unset for other types.
// ControlInfo limits are read whatever their number type, scalar or array, without trusting
// each pipeline handler to use the type of the control's definition (ControlValue::get asserts).
std::optional<double> NumberOf(const libcamera::ControlValue& value) {
  const libcamera::Span<const uint8_t> bytes = value.data();
  auto first = [&](auto zero) -> std::optional<double> {
    if (bytes.size() < sizeof zero) return std::nullopt;
    std::memcpy(&zero, bytes.data(), sizeof zero);
    return static_cast<double>(zero);
  };
  switch (value.type()) {
    case libcamera::ControlTypeByte:
      return first(uint8_t{0});
    case libcamera::ControlTypeInteger32:
      return first(int32_t{0});
    case libcamera::ControlTypeInteger64:
      return first(int64_t{0});
    case libcamera::ControlTypeFloat:
      return first(float{0});
    default:
      return std::nullopt;
  }
}

// The limits of control `id` in `available`; unset when the camera lacks it or gives no numbers.
std::optional<CameraControlRange> RangeOf(const libcamera::ControlInfoMap& available,
                                          const libcamera::ControlId& id) {
  const auto found = available.find(id.id());
  if (found == available.end()) return std::nullopt;
  const std::optional<double> min = NumberOf(found->second.min());
  const std::optional<double> max = NumberOf(found->second.max());
  if (!min || !max) return std::nullopt;
  return CameraControlRange{*min, *max};
}

libcamera::StreamRole RoleOf(CameraRole role) {
  return role == CameraRole::kRaw ? libcamera::StreamRole::Raw : libcamera::StreamRole::Viewfinder;
}

class RealCameraDevice : public CameraDevice {
 public:
  explicit RealCameraDevice(std::shared_ptr<libcamera::Camera> camera)
      : camera_(std::move(camera)) {
    camera_->disconnected.connect(this, &RealCameraDevice::OnDisconnected);
  }

  ~RealCameraDevice() override {
    if (running_) static_cast<void>(Stop());  // a destructor has no one to report to
    camera_->disconnected.disconnect(this);
    camera_->release();
  }

  Status Configure(const CameraStreamRequest& request, CameraStreamFormat* applied) override {
    std::unique_ptr<libcamera::CameraConfiguration> config =
        camera_->generateConfiguration({RoleOf(request.role)});
    if (!config || config->empty()) {
      return Status(StatusCode::kUnsupported,
                    "camera " + camera_->id() + " has no stream for the requested role");
    }
    libcamera::StreamConfiguration& stream = config->at(0);
    if (request.drm_fourcc) stream.pixelFormat = libcamera::PixelFormat(*request.drm_fourcc);
    if (request.width > 0 && request.height > 0)
      stream.size = libcamera::Size(static_cast<unsigned>(request.width),
                                    static_cast<unsigned>(request.height));
    const libcamera::PixelFormat wanted_format = stream.pixelFormat;
    const libcamera::Size wanted_size = stream.size;
    const libcamera::CameraConfiguration::Status validation = config->validate();
    if (validation == libcamera::CameraConfiguration::Invalid ||
        (request.drm_fourcc && stream.pixelFormat != wanted_format) ||
        (request.width > 0 && stream.size != wanted_size)) {
      // The caller names what the camera offers (StreamFormats).
      return Status(StatusCode::kUnsupported,
                    "camera " + camera_->id() + " cannot deliver " + wanted_format.toString() +
                        " " + wanted_size.toString() +
                        (validation == libcamera::CameraConfiguration::Invalid
                             ? ""
                             : " (libcamera adjusts it to " + stream.pixelFormat.toString() + " " +
                                   stream.size.toString() + ")"));
    }
    if (int error = camera_->configure(config.get()); error < 0) {
      return Status(error == -EBUSY ? StatusCode::kBusy : StatusCode::kIoError,
                    "configuring camera " + camera_->id() + ": " + std::strerror(-error));
    }
    config_ = std::move(config);
    applied->drm_fourcc = config_->at(0).pixelFormat.fourcc();
    applied->width = static_cast<int>(config_->at(0).size.width);
    applied->height = static_cast<int>(config_->at(0).size.height);
    applied->stride = config_->at(0).stride;
    return Status::Ok();
  }

  Status Start(const CameraControls& controls,
               std::function<void(const CompletedBuffer&)> on_complete,
               std::function<void()> on_disconnect) override {
    if (!config_) return Status(StatusCode::kWrongState, "Start before Configure");
    {
      std::lock_guard lock(request_controls_mutex_);
      request_controls_ = {};
    }
    libcamera::ControlList start_controls(camera_->controls());
    if (Status status = SetControls(controls, &start_controls); !status.ok()) return status;
    libcamera::Stream* stream = config_->at(0).stream();
    allocator_ = std::make_unique<libcamera::FrameBufferAllocator>(camera_);
    if (int error = allocator_->allocate(stream); error < 0) {
      allocator_.reset();
      return Status(StatusCode::kIoError, "allocating buffers for camera " + camera_->id() + ": " +
                                              std::strerror(-error));
    }
    const auto& buffers = allocator_->buffers(stream);
    for (size_t index = 0; index < buffers.size(); ++index) {
      std::unique_ptr<libcamera::Request> request = camera_->createRequest(index);
      if (!request || request->addBuffer(stream, buffers[index].get()) < 0 ||
          !MapBuffer(*buffers[index])) {
        FreeBuffers();
        return Status(StatusCode::kIoError,
                      "preparing request " + std::to_string(index) + " of camera " + camera_->id());
      }
      requests_.push_back(std::move(request));
    }
    {
      std::lock_guard lock(mutex_);
      on_complete_ = std::move(on_complete);
      on_disconnect_ = std::move(on_disconnect);
    }
    camera_->requestCompleted.connect(this, &RealCameraDevice::OnRequestCompleted);
    if (int error = camera_->start(&start_controls); error < 0) {
      camera_->requestCompleted.disconnect(this);
      FreeBuffers();
      return Status(StatusCode::kIoError,
                    "starting camera " + camera_->id() + ": " + std::strerror(-error));
    }
    running_ = true;
    for (auto& request : requests_) camera_->queueRequest(request.get());
    return Status::Ok();
  }

  Status Requeue(uint64_t cookie) override {
    if (!running_ || cookie >= requests_.size())
      return Status(StatusCode::kWrongState, "camera not running");
    libcamera::Request* request = requests_[cookie].get();
    request->reuse(libcamera::Request::ReuseBuffers);
    CameraControls controls;
    {
      std::lock_guard lock(request_controls_mutex_);
      controls = request_controls_;
    }
    // SetRequestControls checked them against the camera already.
    static_cast<void>(SetControls(controls, &request->controls()));
    if (int error = camera_->queueRequest(request); error < 0) {
      return Status(StatusCode::kIoError, "re-queueing a request on camera " + camera_->id() +
                                              ": " + std::strerror(-error));
    }
    return Status::Ok();
  }

  Status SetRequestControls(const CameraControls& controls) override {
    if (!running_) return Status(StatusCode::kWrongState, "camera not running");
    libcamera::ControlList checked(camera_->controls());
    if (Status status = SetControls(controls, &checked); !status.ok()) return status;
    std::lock_guard lock(request_controls_mutex_);
    request_controls_ = controls;
    return Status::Ok();
  }

  CameraCapabilities Capabilities() const override {
    const libcamera::ControlInfoMap& available = camera_->controls();
    CameraCapabilities capabilities;
    capabilities.exposure_us = RangeOf(available, libcamera::controls::ExposureTime);
    capabilities.analogue_gain = RangeOf(available, libcamera::controls::AnalogueGain);
    capabilities.frame_duration_us = RangeOf(available, libcamera::controls::FrameDurationLimits);
    capabilities.auto_exposure = available.count(libcamera::controls::AeEnable.id()) > 0;
    return capabilities;
  }

  std::vector<CameraFormatSizes> StreamFormats(CameraRole role) const override {
    const std::unique_ptr<libcamera::CameraConfiguration> config =
        camera_->generateConfiguration({RoleOf(role)});
    if (!config || config->empty()) return {};
    return FormatsOf(config->at(0).formats());
  }

  Status Stop() override {
    running_ = false;
    // stop() completes the pending requests as cancelled, on this thread; they are ignored.
    const int error = camera_->stop();
    camera_->requestCompleted.disconnect(this);
    FreeBuffers();
    {
      std::lock_guard lock(mutex_);
      on_complete_ = nullptr;
    }
    if (error < 0 && error != -ENODEV)
      return Status(StatusCode::kIoError,
                    "stopping camera " + camera_->id() + ": " + std::strerror(-error));
    return Status::Ok();
  }

 private:
  Status SetControls(const CameraControls& controls, libcamera::ControlList* list) const {
    const libcamera::ControlInfoMap& available = camera_->controls();
    auto require = [&](const libcamera::ControlId& id) {
      return available.count(id.id())
                 ? Status::Ok()
                 : Status(StatusCode::kUnsupported,
                          "camera " + camera_->id() + " has no " + id.name() + " control");
    };
    if (controls.auto_exposure) {
      if (Status s = require(libcamera::controls::AeEnable); !s.ok()) return s;
      list->set(libcamera::controls::AeEnable, *controls.auto_exposure);
    }
    if (controls.exposure_us) {
      if (Status s = require(libcamera::controls::ExposureTime); !s.ok()) return s;
      list->set(libcamera::controls::ExposureTime, *controls.exposure_us);
    }
    if (controls.analogue_gain) {
      if (Status s = require(libcamera::controls::AnalogueGain); !s.ok()) return s;
      list->set(libcamera::controls::AnalogueGain, *controls.analogue_gain);
    }
    if (controls.frame_duration_us) {
      if (Status s = require(libcamera::controls::FrameDurationLimits); !s.ok()) return s;
      list->set(libcamera::controls::FrameDurationLimits,
                {*controls.frame_duration_us, *controls.frame_duration_us});
    }
    return Status::Ok();
  }

  // Maps every dmabuf of `buffer` once, read-only.
  bool MapBuffer(const libcamera::FrameBuffer& buffer) {
    for (const libcamera::FrameBuffer::Plane& plane : buffer.planes()) {
      const int fd = plane.fd.get();
      if (mappings_.count(fd)) continue;
      const off_t length = ::lseek(fd, 0, SEEK_END);
      if (length <= 0) return false;
      void* address = ::mmap(nullptr, static_cast<size_t>(length), PROT_READ, MAP_SHARED, fd, 0);
      if (address == MAP_FAILED) return false;
      mappings_[fd] = {static_cast<const uint8_t*>(address), static_cast<size_t>(length)};
    }
    return true;
  }

  void FreeBuffers() {
    requests_.clear();
    for (const auto& [fd, mapping] : mappings_)
      ::munmap(const_cast<uint8_t*>(mapping.first), mapping.second);
    mappings_.clear();
    if (allocator_ && config_) allocator_->free(config_->at(0).stream());
    allocator_.reset();
  }

  void OnRequestCompleted(libcamera::Request* request) {
    if (request->status() == libcamera::Request::RequestCancelled) return;
    const libcamera::FrameBuffer* buffer = request->buffers().begin()->second;
    const libcamera::FrameMetadata& metadata = buffer->metadata();
    CompletedBuffer completed;
    completed.cookie = request->cookie();
    completed.complete = metadata.status == libcamera::FrameMetadata::FrameSuccess;
    completed.sequence = metadata.sequence;
    completed.timestamp_ns = static_cast<int64_t>(metadata.timestamp);
    const libcamera::ControlList& applied = request->metadata();
    completed.metadata.exposure_us = applied.get(libcamera::controls::ExposureTime);
    completed.metadata.analogue_gain = applied.get(libcamera::controls::AnalogueGain);
    completed.metadata.frame_duration_us = applied.get(libcamera::controls::FrameDuration);
    for (size_t i = 0; i < buffer->planes().size() && i < metadata.planes().size(); ++i) {
      const libcamera::FrameBuffer::Plane& plane = buffer->planes()[i];
      const auto& mapping = mappings_.at(plane.fd.get());
      const size_t used =
          std::min<size_t>(metadata.planes()[i].bytesused,
                           mapping.second - std::min<size_t>(plane.offset, mapping.second));
      completed.planes.emplace_back(mapping.first + plane.offset, used);
    }
    std::lock_guard lock(mutex_);
    if (on_complete_) on_complete_(completed);
  }

  void OnDisconnected() {
    std::lock_guard lock(mutex_);
    if (on_disconnect_) on_disconnect_();
  }

  std::shared_ptr<libcamera::Camera> camera_;
  std::unique_ptr<libcamera::CameraConfiguration> config_;
  std::unique_ptr<libcamera::FrameBufferAllocator> allocator_;
  std::vector<std::unique_ptr<libcamera::Request>> requests_;
  std::map<int, std::pair<const uint8_t*, size_t>> mappings_;  // dmabuf fd -> mapping
  std::atomic<bool> running_ = false;
  std::mutex mutex_;  // the callbacks, set on the consumer's thread, called on libcamera's
  std::function<void(const CompletedBuffer&)> on_complete_;
  std::function<void()> on_disconnect_;
  std::mutex request_controls_mutex_;  // set on the consumer's thread, read in Requeue
  CameraControls request_controls_;
};

class RealCameraSystem : public CameraSystem {
 public:
  Status Start() {
    // libcamera logs every start at INFO (and a missing IPA at WARN) on stderr. Its logger reads
    // the levels once, from the environment, and logSetLevel() misses categories not yet created,
    // so the default goes into the environment before the first log line; a user's setting wins.
    ::setenv("LIBCAMERA_LOG_LEVELS", "*:ERROR", /*overwrite=*/0);
    manager_ = std::make_unique<libcamera::CameraManager>();
    if (int error = manager_->start(); error < 0) {
      manager_.reset();
      return Status(
          StatusCode::kIoError,
          std::string("the libcamera camera manager does not start: ") + std::strerror(-error));
    }
    return Status::Ok();
  }

  ~RealCameraSystem() override {
    if (manager_) manager_->stop();
  }

  std::vector<CameraDescription> Cameras() override {
    std::vector<CameraDescription> cameras;
    for (const std::shared_ptr<libcamera::Camera>& camera : manager_->cameras()) {
      CameraDescription description;
      description.id = camera->id();
      description.model = camera->properties().get(libcamera::properties::Model).value_or("");
      if (auto config = camera->generateConfiguration({libcamera::StreamRole::Viewfinder});
          config && !config->empty())
        description.formats = FormatsOf(config->at(0).formats());
      cameras.push_back(std::move(description));
    }
    return cameras;
  }

  Status Acquire(const std::string& id, std::unique_ptr<CameraDevice>* device) override {
    std::shared_ptr<libcamera::Camera> camera = manager_->get(id);
    if (!camera) {
      return Status(StatusCode::kNotFound, "libcamera knows no camera '" + id +
                                               "'; 'raycal devices' lists the cameras present");
    }
    if (int error = camera->acquire(); error < 0) {
      return Status(error == -EBUSY ? StatusCode::kBusy : StatusCode::kIoError,
                    "camera " + id + " cannot be acquired (" + std::strerror(-error) +
                        "); is another program using it?");
    }
    *device = std::make_unique<RealCameraDevice>(std::move(camera));
    return Status::Ok();
  }

 private:
  std::unique_ptr<libcamera::CameraManager> manager_;
};

}  // namespace

Status GetLibcameraSystem(std::shared_ptr<CameraSystem>* system) {
  static std::mutex mutex;
  static std::weak_ptr<CameraSystem> shared;
  std::lock_guard lock(mutex);
  if (auto existing = shared.lock()) {
    *system = std::move(existing);
    return Status::Ok();
  }
  auto created = std::make_shared<RealCameraSystem>();
  if (Status status = created->Start(); !status.ok()) return status;
  shared = created;
  *system = std::move(created);
  return Status::Ok();
}

}  // namespace raycal
