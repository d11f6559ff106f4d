#include "drivers/libcamera/libcamera_source.h"

#include <cmath>
#include <condition_variable>
#include <deque>
#include <limits>
#include <mutex>
#include <optional>
#include <span>

#include "drivers/pixel_conversion.h"
#include "drivers/source_lifecycle.h"

namespace raycal {
namespace {

struct FormatMapping {
  const char* name;     // libcamera's
  uint32_t drm_fourcc;  // libcamera's code
  PixelLayout layout;   // its memory layout, for the converter
};

// In the order an unnamed format is chosen: lossless luma first. Note that DRM names RGB888 the
// layout whose bytes are B G R in memory, and BGR888 the one with R first.
constexpr FormatMapping kFormats[] = {
    {"R8", MakeFourcc('R', '8', ' ', ' '), PixelLayout::kMono8},
    {"YUYV", MakeFourcc('Y', 'U', 'Y', 'V'), PixelLayout::kYuyv},
    {"NV12", MakeFourcc('N', 'V', '1', '2'), PixelLayout::kNv12},
    {"BGR888", MakeFourcc('B', 'G', '2', '4'), PixelLayout::kRgb8},
    {"RGB888", MakeFourcc('R', 'G', '2', '4'), PixelLayout::kBgr8},
    {"SRGGB8", MakeFourcc('R', 'G', 'G', 'B'), PixelLayout::kBayerRggb8},
    {"SGRBG8", MakeFourcc('G', 'R', 'B', 'G'), PixelLayout::kBayerGrbg8},
    {"SGBRG8", MakeFourcc('G', 'B', 'R', 'G'), PixelLayout::kBayerGbrg8},
    {"SBGGR8", MakeFourcc('B', 'A', '8', '1'), PixelLayout::kBayerBggr8},
    {"MJPEG", MakeFourcc('M', 'J', 'P', 'G'), PixelLayout::kJpeg},
};

const FormatMapping* FindFormat(uint32_t drm_fourcc) {
  for (const FormatMapping& format : kFormats)
    if (format.drm_fourcc == drm_fourcc) return &format;
  return nullptr;
}

std::string FormatNames() {
  std::string names;
  for (const FormatMapping& format : kFormats)
    names += (names.empty() ? "" : ", ") + std::string(format.name);
  return names;
}

std::string SizeText(int width, int height) {
  return std::to_string(width) + "x" + std::to_string(height);
}

// "R8 640x480 1280x720", or "R8 64x64-1920x1080" for a size range.
std::string FormatLine(const CameraFormatSizes& format) {
  std::string line = LibcameraFormatName(format.drm_fourcc);
  for (const CameraFormatSizes::Size& size : format.sizes)
    line += " " + SizeText(size.width, size.height);
  if (format.sizes.empty())
    line += " " + SizeText(format.min.width, format.min.height) + "-" +
            SizeText(format.max.width, format.max.height);
  return line;
}

bool OffersSize(const CameraFormatSizes& format, int width, int height) {
  for (const CameraFormatSizes::Size& size : format.sizes)
    if (size.width == width && size.height == height) return true;
  return format.sizes.empty() && width >= format.min.width && width <= format.max.width &&
         height >= format.min.height && height <= format.max.height;
}

// The formats of `offered` that raycal converts.
std::vector<CameraFormatSizes> Converted(const std::vector<CameraFormatSizes>& offered) {
  std::vector<CameraFormatSizes> converted;
  for (const CameraFormatSizes& format : offered)
    if (FindFormat(format.drm_fourcc)) converted.push_back(format);
  return converted;
}

// "R8 640x480 1280x720; YUYV 640x480"
std::string FormatsText(const std::vector<CameraFormatSizes>& formats) {
  std::string text;
  for (const CameraFormatSizes& format : formats)
    text += (text.empty() ? "" : "; ") + FormatLine(format);
  return text.empty() ? "none" : text;
}

const char* RoleName(CameraRole role) { return role == CameraRole::kRaw ? "raw" : "viewfinder"; }

class LibcameraSource final : public LifecycleSource {
 public:
  LibcameraSource(std::shared_ptr<CameraSystem> system, std::unique_ptr<CameraDevice> device,
                  SourceUri uri, OutputColor output, CameraRole role, size_t queue_depth)
      : LifecycleSource("libcamera:" + uri.path, /*has_software_trigger=*/false),
        system_(std::move(system)),
        device_(std::move(device)),
        uri_(std::move(uri)),
        output_(output),
        role_(role),
        queue_depth_(queue_depth) {}

  ~LibcameraSource() override {
    // A destructor has no one to report to: the camera is released either way.
    if (streaming() && device_) static_cast<void>(device_->Stop());
  }

  // What the camera applied, from the last completed request's metadata where it says, else what
  // Configure (or the lock) asked.
  SourceInfo Info() const override {
    SourceInfo info;
    info.driver = "libcamera";
    info.device_id = uri_.path;
    info.uri = uri_.ToString();
    info.width = format_.width;
    info.height = format_.height;
    info.pixel_format = format_.drm_fourcc ? LibcameraFormatName(format_.drm_fourcc) : "";
    CameraMetadata applied;
    {
      std::lock_guard lock(mutex_);
      applied = last_metadata_;
    }
    const std::optional<int32_t> exposure_us =
        applied.exposure_us ? applied.exposure_us : controls_.exposure_us;
    const std::optional<float> gain =
        applied.analogue_gain ? applied.analogue_gain : controls_.analogue_gain;
    const std::optional<int64_t> frame_duration_us =
        applied.frame_duration_us ? applied.frame_duration_us : controls_.frame_duration_us;
    if (exposure_us) info.exposure_us = *exposure_us;
    if (gain && *gain > 0) info.gain_db = 20.0 * std::log10(*gain);
    if (frame_duration_us && *frame_duration_us > 0)
      info.frames_per_second = 1e6 / static_cast<double>(*frame_duration_us);
    if (locked_)
      info.exposure_mode = kExposureLocked;
    else if (controls_.auto_exposure)
      info.exposure_mode = *controls_.auto_exposure ? kExposureAuto : kExposureManual;
    return info;
  }

  // The formats of the role's StreamFormats that raycal converts; from the camera's ControlInfoMap:
  // ExposureTime (us), AnalogueGain (as dB), FrameDurationLimits
  // (as frames/s), AeEnable (automatic exposure and gain, and their lock).
  SourceControls Controls() const override {
    SourceControls controls;
    if (!device_) return controls;  // lost, and not acquired again yet
    for (const CameraFormatSizes& format : Converted(device_->StreamFormats(role_)))
      controls.formats.push_back(FormatLine(format));
    const CameraCapabilities capabilities = device_->Capabilities();
    const auto reciprocal = [](double duration_us) {
      return duration_us > 0 ? 1e6 / duration_us : std::numeric_limits<double>::quiet_NaN();
    };
    const auto decibels = [](double gain) {
      return gain > 0 ? 20.0 * std::log10(gain) : std::numeric_limits<double>::quiet_NaN();
    };
    if (const auto& range = capabilities.frame_duration_us) {
      controls.frames_per_second.available = true;
      controls.frames_per_second.min = reciprocal(range->max);
      controls.frames_per_second.max = reciprocal(range->min);
    }
    if (const auto& range = capabilities.exposure_us) {
      controls.exposure_us.available = true;
      controls.exposure_us.min = range->min;
      controls.exposure_us.max = range->max;
    }
    if (const auto& range = capabilities.analogue_gain) {
      controls.gain_db.available = true;
      controls.gain_db.min = decibels(range->min);
      controls.gain_db.max = decibels(range->max);
    }
    controls.exposure_us.has_auto = capabilities.auto_exposure;
    controls.gain_db.has_auto = capabilities.auto_exposure;
    controls.auto_exposure_lock = capabilities.auto_exposure && capabilities.exposure_us;
    return controls;
  }

  SourceStats Stats() const override {
    std::lock_guard lock(mutex_);
    return stats_;
  }

 private:
  struct Completed {
    Frame frame;
    Status status;
  };

  Status DoConfigure(const StreamConfig& config) override {
    CameraControls controls;
    if (Status status = ControlsFor(config, &controls); !status.ok()) return status;
    CameraStreamRequest request;
    request.role = role_;
    request.width = config.width;
    request.height = config.height;
    if (!config.pixel_format.empty()) {
      const uint32_t fourcc = LibcameraFormatFromName(config.pixel_format);
      if (fourcc == 0) {
        return Status(StatusCode::kUnsupported, "pixel format '" + config.pixel_format +
                                                    "' is not one raycal converts; use one of " +
                                                    FormatNames());
      }
      request.drm_fourcc = fourcc;
    }
    if (Status status = CheckOffered(request); !status.ok()) return status;
    if (Status status = ConfigureDevice(request); !status.ok()) return status;
    request_ = request;
    controls_ = controls;
    locked_ = false;
    return Status::Ok();
  }

  Status DoStart() override {
    if (lost_) {
      // The old camera object is dead; a returning camera is a new one under the same id.
      device_.reset();
      if (Status status = system_->Acquire(uri_.path, &device_); !status.ok()) return status;
      if (Status status = device_->Configure(request_, &format_); !status.ok()) return status;
    }
    {
      std::lock_guard lock(mutex_);
      frames_.clear();
      stats_ = {};
      last_sequence_.reset();
      last_metadata_ = {};
      lost_ = false;
    }
    return device_->Start(
        controls_, [this](const CompletedBuffer& buffer) { OnComplete(buffer); },
        [this] { OnDisconnect(); });
  }

  Status DoNextFrame(Frame* frame, std::chrono::milliseconds timeout) override {
    std::unique_lock lock(mutex_);
    if (!ready_.wait_for(lock, timeout, [this] { return !frames_.empty() || lost_; })) {
      return Status(StatusCode::kTimeout, "no frame from libcamera:" + uri_.path + " within " +
                                              std::to_string(timeout.count()) + " ms");
    }
    if (frames_.empty()) {
      return Status(StatusCode::kDeviceLost, "the camera libcamera:" + uri_.path +
                                                 " went away; reconnect it and Start again");
    }
    Completed completed = std::move(frames_.front());
    frames_.pop_front();
    if (completed.status.ok()) *frame = std::move(completed.frame);
    return completed.status;
  }

  Status DoStop() override {
    // A lost camera has stopped on its own; its adapter still frees the buffers.
    Status status = device_->Stop();
    std::lock_guard lock(mutex_);
    frames_.clear();
    return lost_ ? Status::Ok() : status;
  }

  // The exposure and gain the automatic exposure reached, from the last completed request's
  // metadata, go with AeEnable off on every request queued from now on, and on later starts.
  Status DoLockAutoExposure() override {
    CameraMetadata reached;
    bool any_frame = false;
    {
      std::lock_guard lock(mutex_);
      if (lost_) {
        return Status(StatusCode::kDeviceLost, "the camera libcamera:" + uri_.path +
                                                   " went away; reconnect it and Start again");
      }
      reached = last_metadata_;
      any_frame = stats_.completed > 0;
    }
    if (controls_.auto_exposure == false) {  // fixed by Configure (or locked) already
      locked_ = true;
      return Status::Ok();
    }
    if (!reached.exposure_us) {
      return Status(any_frame ? StatusCode::kUnsupported : StatusCode::kWrongState,
                    any_frame ? "libcamera:" + uri_.path +
                                    " does not report the exposure its automatic mode chose "
                                    "(no ExposureTime in the request metadata)"
                              : "libcamera:" + uri_.path +
                                    " has completed no frame yet, so the exposure its automatic "
                                    "mode chose is unknown; lock after the first frame");
    }
    CameraControls lock;
    lock.auto_exposure = false;
    lock.exposure_us = reached.exposure_us;
    if (device_->Capabilities().analogue_gain) lock.analogue_gain = reached.analogue_gain;
    if (Status status = device_->SetRequestControls(lock); !status.ok()) return status;
    controls_.auto_exposure = lock.auto_exposure;
    controls_.exposure_us = lock.exposure_us;
    if (lock.analogue_gain) controls_.analogue_gain = lock.analogue_gain;
    locked_ = true;
    return Status::Ok();
  }

  Status ControlsFor(const StreamConfig& config, CameraControls* controls) const {
    const bool exposure_auto = !std::isnan(config.exposure_us) && config.exposure_us < 0;
    const bool exposure_fixed = !std::isnan(config.exposure_us) && config.exposure_us >= 0;
    const bool gain_auto = !std::isnan(config.gain_db) && config.gain_db < 0;
    const bool gain_fixed = !std::isnan(config.gain_db) && config.gain_db >= 0;
    if ((exposure_auto && gain_fixed) || (gain_auto && exposure_fixed)) {
      return Status(StatusCode::kUnsupported,
                    "libcamera 0.0.3 switches exposure and gain to automatic together (AeEnable); "
                    "fix both or make both automatic");
    }
    if (exposure_auto || gain_auto) controls->auto_exposure = true;
    if (exposure_fixed || gain_fixed) controls->auto_exposure = false;
    if (exposure_fixed)
      controls->exposure_us = static_cast<int32_t>(std::lround(config.exposure_us));
    if (gain_fixed)
      controls->analogue_gain = static_cast<float>(std::pow(10.0, config.gain_db / 20.0));
    if (config.frames_per_second > 0)
      controls->frame_duration_us = std::llround(1e6 / config.frames_per_second);
    return Status::Ok();
  }

  // Refuses a format or size the role's StreamFormats do not list, naming those it lists (a camera
  // that lists none is left to Configure).
  Status CheckOffered(const CameraStreamRequest& request) const {
    const std::vector<CameraFormatSizes> offered = Converted(device_->StreamFormats(role_));
    if (offered.empty()) return Status::Ok();
    const bool sized = request.width > 0 && request.height > 0;
    bool format_offered = !request.drm_fourcc;
    bool size_offered = !sized;
    for (const CameraFormatSizes& format : offered) {
      if (request.drm_fourcc && format.drm_fourcc != *request.drm_fourcc) continue;
      format_offered = true;
      if (sized && OffersSize(format, request.width, request.height)) size_offered = true;
    }
    if (format_offered && size_offered) return Status::Ok();
    std::string wanted = request.drm_fourcc ? LibcameraFormatName(*request.drm_fourcc) : "";
    if (sized) wanted += (wanted.empty() ? "" : " at ") + SizeText(request.width, request.height);
    return Status(StatusCode::kUnsupported, "libcamera:" + uri_.path + " cannot deliver " + wanted +
                                                " in its " + RoleName(role_) +
                                                " stream; it offers " + FormatsText(offered));
  }

  // Applies `request`; without a named format, falls back through the converted formats in
  // preference order when the camera's own choice is not one of them.
  Status ConfigureDevice(const CameraStreamRequest& request) {
    CameraStreamFormat applied;
    Status status = device_->Configure(request, &applied);
    if (status.ok() && FindFormat(applied.drm_fourcc)) {
      format_ = applied;
      return Status::Ok();
    }
    if (request.drm_fourcc) return WithOffered(status);
    for (const FormatMapping& format : kFormats) {
      CameraStreamRequest alternative = request;
      alternative.drm_fourcc = format.drm_fourcc;
      if (device_->Configure(alternative, &applied).ok()) {
        format_ = applied;
        return Status::Ok();
      }
    }
    return Status(StatusCode::kUnsupported,
                  "libcamera:" + uri_.path + " offers no format raycal converts (" + FormatNames() +
                      "); it offers " + FormatsText(device_->StreamFormats(role_)));
  }

  // A refusal of the camera's, with what its StreamFormats list.
  Status WithOffered(const Status& status) const {
    if (status.ok() || status.code() != StatusCode::kUnsupported) return status;
    return Status(status.code(), status.message() + "; it offers " +
                                     FormatsText(Converted(device_->StreamFormats(role_))));
  }

  // On libcamera's thread.
  void OnComplete(const CompletedBuffer& buffer) {
    Completed completed;
    if (!buffer.complete) {
      completed.status =
          Status(StatusCode::kIncompleteFrame,
                 "libcamera flagged frame " + std::to_string(buffer.sequence) + " as failed");
    } else {
      completed.status = Convert(buffer, &completed.frame.image);
      completed.frame.sequence = buffer.sequence;
      completed.frame.timestamp_ns = buffer.timestamp_ns;
    }
    // The pixels are copied: the camera may refill the buffer. A buffer it refuses back is one
    // fewer in the queue; once none is left NextFrame reports the timeout.
    static_cast<void>(device_->Requeue(buffer.cookie));

    std::lock_guard lock(mutex_);
    if (last_sequence_ && buffer.sequence > *last_sequence_ + 1)
      stats_.failed += buffer.sequence - *last_sequence_ - 1;
    last_sequence_ = buffer.sequence;
    if (buffer.complete) last_metadata_ = buffer.metadata;
    if (completed.status.ok())
      ++stats_.completed;
    else
      ++stats_.failed;
    frames_.push_back(std::move(completed));
    if (frames_.size() > queue_depth_) {
      frames_.pop_front();  // the consumer is behind: keep the newest
      ++stats_.failed;
    }
    ready_.notify_one();
  }

  void OnDisconnect() {
    std::lock_guard lock(mutex_);
    lost_ = true;
    ready_.notify_one();
  }

  Status Convert(const CompletedBuffer& buffer, cv::Mat* image) const {
    if (buffer.planes.empty())
      return Status(StatusCode::kIncompleteFrame, "libcamera delivered a buffer without planes");
    std::span<const uint8_t> data = buffer.planes[0];
    std::vector<uint8_t> joined;  // multi-planar formats (NV12) convert from one block
    if (buffer.planes.size() > 1) {
      for (std::span<const uint8_t> plane : buffer.planes)
        joined.insert(joined.end(), plane.begin(), plane.end());
      data = joined;
    }
    return ConvertToImage(FindFormat(format_.drm_fourcc)->layout, data.data(), data.size(),
                          format_.width, format_.height, format_.stride, output_, image);
  }

  const std::shared_ptr<CameraSystem> system_;
  std::unique_ptr<CameraDevice> device_;
  const SourceUri uri_;
  const OutputColor output_;
  const CameraRole role_;
  const size_t queue_depth_;

  // The consumer's thread only.
  CameraStreamRequest request_;
  CameraControls controls_;    // at start: Configure's, and the lock's once locked
  bool locked_ = false;        // LockAutoExposure ran since the last Configure
  CameraStreamFormat format_;  // fixed while streaming, read by OnComplete

  mutable std::mutex mutex_;  // guards what libcamera's thread shares with the consumer
  std::condition_variable ready_;
  std::deque<Completed> frames_;
  SourceStats stats_;
  std::optional<uint64_t> last_sequence_;
  CameraMetadata last_metadata_;  // of the last request completed whole since Start
  bool lost_ = false;
};

}  // namespace

std::string LibcameraFormatName(uint32_t drm_fourcc) {
  const FormatMapping* format = FindFormat(drm_fourcc);
  return format ? format->name : FourccName(drm_fourcc);
}

uint32_t LibcameraFormatFromName(const std::string& name) {
  for (const FormatMapping& format : kFormats)
    if (name == format.name) return format.drm_fourcc;
  return 0;
}

Status OpenLibcameraSource(const SourceUri& uri, std::shared_ptr<CameraSystem> system,
                           std::unique_ptr<FrameSource>* source) {
  OutputColor output = OutputColor::kMono;
  CameraRole role = CameraRole::kViewfinder;
  size_t queue_depth = 4;
  for (const auto& [key, value] : uri.params) {
    if (key == "output" && (value == "mono" || value == "bgr")) {
      output = value == "mono" ? OutputColor::kMono : OutputColor::kBgr;
    } else if (key == "role" && (value == "viewfinder" || value == "raw")) {
      role = value == "raw" ? CameraRole::kRaw : CameraRole::kViewfinder;
    } else if (key == "queue" && value.size() <= 2 && !value.empty() &&
               value.find_first_not_of("0123456789") == std::string::npos &&
               std::stoi(value) >= 1 && std::stoi(value) <= 16) {
      queue_depth = static_cast<size_t>(std::stoi(value));
    } else {
      return Status(StatusCode::kInvalidArgument,
                    "'" + key + "=" + value + "' in '" + uri.ToString() +
                        "' is not a libcamera parameter; use output=mono|bgr, "
                        "role=viewfinder|raw, queue=1..16");
    }
  }
  std::unique_ptr<CameraDevice> device;
  if (Status status = system->Acquire(uri.path, &device); !status.ok()) return status;
  *source = std::make_unique<LibcameraSource>(std::move(system), std::move(device), uri, output,
                                              role, queue_depth);
  return Status::Ok();
}

Status OpenLibcameraSource(const SourceUri& uri, std::unique_ptr<FrameSource>* source) {
  std::shared_ptr<CameraSystem> system;
  if (Status status = GetLibcameraSystem(&system); !status.ok()) return status;
  return OpenLibcameraSource(uri, std::move(system), source);
}

Status ListLibcameraDevices(CameraSystem& system, std::vector<DeviceInfo>* devices) {
  for (const CameraDescription& camera : system.Cameras()) {
    DeviceInfo device;
    device.uri = "libcamera:" + camera.id;
    device.description = camera.model.empty() ? "libcamera camera" : camera.model;
    for (const CameraFormatSizes& format : camera.formats)
      device.formats.push_back(FormatLine(format) +
                               (FindFormat(format.drm_fourcc) ? "" : " (not supported by raycal)"));
    devices->push_back(std::move(device));
  }
  return Status::Ok();
}

Status ListLibcameraDevices(std::vector<DeviceInfo>* devices) {
  std::shared_ptr<CameraSystem> system;
  if (Status status = GetLibcameraSystem(&system); !status.ok()) return status;
  return ListLibcameraDevices(*system, devices);
}

}  // namespace raycal
