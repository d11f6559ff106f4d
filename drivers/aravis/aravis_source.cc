#include "drivers/aravis/aravis_source.h"

#include <arv.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <thread>
#include <utility>

#include "drivers/aravis/genicam_format.h"
#include "drivers/pixel_conversion.h"
#include "drivers/source_lifecycle.h"

namespace raycal {
namespace {

using Clock = std::chrono::steady_clock;

// GigE Vision bootstrap register "Control Channel Privilege" and its control bits.
constexpr guint64 kControlChannelPrivilegeRegister = 0x0a00;
constexpr guint32 kControlBits = 0x3;  // exclusive | control

bool IsConnectionError(const GError* error) {
  return error->domain == ARV_DEVICE_ERROR && (error->code == ARV_DEVICE_ERROR_TIMEOUT ||
                                               error->code == ARV_DEVICE_ERROR_NOT_CONNECTED ||
                                               error->code == ARV_DEVICE_ERROR_TRANSFER_ERROR);
}

// Turns an Aravis GError (freed here) into a Status: kOk without error, kDeviceLost when the
// camera did not answer, else `code`.
Status TakeError(GError** error, StatusCode code, const std::string& what) {
  if (*error == nullptr) return Status::Ok();
  Status status(IsConnectionError(*error) ? StatusCode::kDeviceLost : code,
                what + " (" + (*error)->message + ")");
  g_clear_error(error);
  return status;
}

int64_t MonotonicNowNs() {
  timespec now{};
  clock_gettime(CLOCK_MONOTONIC, &now);
  return int64_t{now.tv_sec} * 1000000000 + now.tv_nsec;
}

// Aravis stamps buffers with g_get_real_time(); consumers want CLOCK_MONOTONIC.
int64_t RealTimeToMonotonicNs(uint64_t real_time_ns) {
  const int64_t offset_ns = g_get_real_time() * 1000 - MonotonicNowNs();
  return static_cast<int64_t>(real_time_ns) - offset_ns;
}

// Reads URI parameter `key` into *value when present; a malformed one sets *status.
void ParsePositive(const SourceUri& uri, const char* key, long long* value, Status* status) {
  const auto it = uri.params.find(key);
  if (it == uri.params.end()) return;
  char* end = nullptr;
  *value = std::strtoll(it->second.c_str(), &end, 10);
  if (it->second.empty() || *end != '\0' || *value <= 0) {
    *status = Status(StatusCode::kInvalidArgument,
                     "source '" + uri.ToString() + "': " + key + " must be a positive integer");
  }
}

std::vector<std::string> AvailablePixelFormats(ArvCamera* camera, GError** error) {
  guint n = 0;
  const char** names = arv_camera_dup_available_pixel_formats_as_strings(camera, &n, error);
  std::vector<std::string> result(names, names + (names != nullptr ? n : 0));
  g_free(names);
  return result;
}

// "Mono8 2592x1944" for every pixel format of `camera` that raycal converts.
std::vector<std::string> FormatLines(ArvCamera* camera) {
  gint width = 0, height = 0;
  arv_camera_get_sensor_size(camera, &width, &height, nullptr);
  std::vector<std::string> lines;
  for (const std::string& format : AvailablePixelFormats(camera, nullptr)) {
    WireFormat wire;
    if (ParseWireFormat(format, &wire))
      lines.push_back(format + " " + std::to_string(width) + "x" + std::to_string(height));
  }
  return lines;
}

// Auto modes that mean "the camera adjusts it".
bool IsAutomatic(ArvAuto mode) { return mode == ARV_AUTO_CONTINUOUS || mode == ARV_AUTO_ONCE; }

struct Params {
  long long packet_size = 0;    // 0: auto
  long long socket_buffer = 0;  // 0: from the payload
  long long buffers = 8;
  long long probe_ms = 500;
};

class AravisSource final : public LifecycleSource {
 public:
  AravisSource(SourceUri uri, Params params)
      : LifecycleSource("camera '" + uri.path + "'", /*has_software_trigger=*/true),
        uri_(std::move(uri)),
        params_(params) {}
  ~AravisSource() override {
    if (streaming() && !lost_) StopAcquisition();
    if (lost_) {
      ReleaseLostCamera();
    } else {
      CloseStream();
      CloseCamera();
    }
    if (reaper_.joinable()) reaper_.join();
  }

  Status Connect();
  SourceInfo Info() const override { return info_; }
  SourceStats Stats() const override;
  SourceControls Controls() const override;

 private:
  Status DoConfigure(const StreamConfig& config) override;
  Status DoStart() override;
  Status DoNextFrame(Frame* frame, std::chrono::milliseconds timeout) override;
  Status DoStop() override;
  Status DoTrigger() override;
  Status DoLockAutoExposure() override;

  // Reads what the camera applied (region, format, frame rate, exposure, gain, trigger) into
  // info_.
  Status ReadApplied(const StreamConfig& config);
  Status ApplyConfig(const StreamConfig& config);
  Status ApplyPixelFormat(const std::string& requested);
  Status StartStream();
  Status Deliver(ArvBuffer* buffer, Frame* frame);
  bool ProbeAlive(std::string* why);
  Status MarkLost(const std::string& why);
  void StopAcquisition();
  void CloseStream();
  void CloseCamera();
  void ReleaseLostCamera();
  std::string Name() const { return "camera '" + uri_.path + "'"; }

  static void OnControlLost(ArvDevice* /*device*/, gpointer self) {
    static_cast<AravisSource*>(self)->control_lost_.store(true);
  }

  const SourceUri uri_;
  const Params params_;
  ArvCamera* camera_ = nullptr;
  ArvStream* stream_ = nullptr;
  gulong control_lost_handler_ = 0;
  std::atomic<bool> control_lost_{false};  // set on Aravis's heartbeat thread
  // While streaming: the camera stopped answering; NextFrame and Trigger answer kDeviceLost
  // until Stop releases it.
  bool lost_ = false;
  WireFormat format_ = WireFormat::kMono8;
  SourceInfo info_;
  SourceStats stats_;  // of the last stream, once it is closed
  std::string lost_reason_;
  Clock::time_point last_alive_;
  // Releases the objects of a lost camera: their teardown talks to the camera and waits out GVCP
  // timeouts (about 10 s with Aravis's defaults), which Stop and Start must not.
  std::thread reaper_;
};

Status AravisSource::Connect() {
  GError* error = nullptr;
  camera_ = arv_camera_new(uri_.path.c_str(), &error);
  if (camera_ == nullptr) {
    Status status = TakeError(&error, StatusCode::kNotFound, "");
    return Status(StatusCode::kNotFound, "no GigE Vision or USB3 Vision camera answers as '" +
                                             uri_.path + "'" + status.message() +
                                             "; check the address or id, the cable and power");
  }
  ArvDevice* device = arv_camera_get_device(camera_);
  if (arv_camera_is_gv_device(camera_)) {
    if (!arv_gv_device_is_controller(ARV_GV_DEVICE(device))) {
      CloseCamera();
      return Status(StatusCode::kBusy, Name() +
                                           " is controlled by another program or host; "
                                           "close it there and retry");
    }
    if (params_.packet_size > 0) {
      arv_camera_gv_set_packet_size(camera_, static_cast<gint>(params_.packet_size), &error);
      if (Status status =
              TakeError(&error, StatusCode::kInvalidArgument,
                        Name() + " refuses packet_size=" + std::to_string(params_.packet_size));
          !status.ok()) {
        CloseCamera();
        return status;
      }
    } else {
      // Largest packets the path carries without fragmentation; cameras without the test-packet
      // feature keep their own setting, which is then what we use.
      arv_camera_gv_auto_packet_size(camera_, &error);
      g_clear_error(&error);
    }
  }
  control_lost_.store(false);
  control_lost_handler_ =
      g_signal_connect(device, "control-lost", G_CALLBACK(&AravisSource::OnControlLost), this);
  info_.driver = "aravis";
  info_.uri = uri_.ToString();
  const char* vendor = arv_camera_get_vendor_name(camera_, nullptr);
  const char* model = arv_camera_get_model_name(camera_, nullptr);
  const char* serial = arv_camera_get_device_serial_number(camera_, nullptr);
  info_.device_id =
      std::string(vendor ? vendor : "") + "-" + (model ? model : "") + "-" + (serial ? serial : "");
  last_alive_ = Clock::now();
  return Status::Ok();
}

Status AravisSource::ApplyPixelFormat(const std::string& requested) {
  GError* error = nullptr;
  const std::vector<std::string> available = AvailablePixelFormats(camera_, &error);
  if (Status status =
          TakeError(&error, StatusCode::kIoError, "cannot read the pixel formats of " + Name());
      !status.ok())
    return status;
  const auto offered = [&](WireFormat f) {
    return std::find(available.begin(), available.end(), WireFormatName(f)) != available.end();
  };
  std::string offered_list;
  for (const std::string& name : available)
    offered_list += (offered_list.empty() ? "" : ", ") + name;
  WireFormat format;
  if (!requested.empty()) {
    if (!ParseWireFormat(requested, &format)) {
      return Status(StatusCode::kUnsupported,
                    "pixel format '" + requested +
                        "' is not one raycal converts: use Mono8, Mono16, RGB8 or a Bayer*8 "
                        "format (" +
                        Name() + " offers " + offered_list + ")");
    }
    if (!offered(format)) {
      return Status(StatusCode::kUnsupported, Name() + " does not offer pixel format " + requested +
                                                  "; it offers " + offered_list);
    }
  } else {
    const ArvPixelFormat current = arv_camera_get_pixel_format(camera_, &error);
    if (Status status =
            TakeError(&error, StatusCode::kIoError, "cannot read the pixel format of " + Name());
        !status.ok())
      return status;
    if (!WireFormatFromCode(current, &format)) {
      const std::vector<WireFormat> supported = SupportedWireFormats();
      const auto it = std::find_if(supported.begin(), supported.end(), offered);
      if (it == supported.end()) {
        return Status(StatusCode::kUnsupported,
                      Name() + " offers no pixel format raycal converts (" + offered_list + ")");
      }
      format = *it;
    }
  }
  arv_camera_set_pixel_format_from_string(camera_, WireFormatName(format), &error);
  if (Status status = TakeError(&error, StatusCode::kUnsupported,
                                Name() + " refuses pixel format " + WireFormatName(format));
      !status.ok())
    return status;
  format_ = format;
  return Status::Ok();
}

Status AravisSource::ApplyConfig(const StreamConfig& config) {
  if ((config.width > 0) != (config.height > 0) || config.width < 0 || config.height < 0 ||
      config.frames_per_second < 0.0) {
    return Status(StatusCode::kInvalidArgument,
                  "a region needs both width and height, and the frame rate cannot be negative");
  }
  if (Status status = ApplyPixelFormat(config.pixel_format); !status.ok()) return status;
  GError* error = nullptr;
  if (config.width > 0) {
    gint sensor_width = 0, sensor_height = 0;
    arv_camera_get_sensor_size(camera_, &sensor_width, &sensor_height, &error);
    if (Status status = TakeError(&error, StatusCode::kIoError, "cannot read the sensor size");
        !status.ok())
      return status;
    if (config.width > sensor_width || config.height > sensor_height) {
      return Status(StatusCode::kUnsupported, "a region of " + std::to_string(config.width) + "x" +
                                                  std::to_string(config.height) + " exceeds the " +
                                                  std::to_string(sensor_width) + "x" +
                                                  std::to_string(sensor_height) + " sensor of " +
                                                  Name());
    }
    const gint x_step = std::max(1, arv_camera_get_x_offset_increment(camera_, nullptr));
    const gint y_step = std::max(1, arv_camera_get_y_offset_increment(camera_, nullptr));
    const gint x = (sensor_width - config.width) / 2 / x_step * x_step;
    const gint y = (sensor_height - config.height) / 2 / y_step * y_step;
    arv_camera_set_region(camera_, x, y, config.width, config.height, &error);
    if (Status status = TakeError(&error, StatusCode::kUnsupported,
                                  Name() + " refuses a region of " + std::to_string(config.width) +
                                      "x" + std::to_string(config.height));
        !status.ok())
      return status;
  }
  if (config.frames_per_second > 0.0) {
    arv_camera_set_frame_rate(camera_, config.frames_per_second, &error);
    if (Status status = TakeError(&error, StatusCode::kUnsupported,
                                  Name() + " refuses a frame rate of " +
                                      std::to_string(config.frames_per_second) + " frames/s");
        !status.ok())
      return status;
  }
  if (!std::isnan(config.exposure_us)) {
    const bool has_auto = arv_camera_is_exposure_auto_available(camera_, nullptr);
    if (config.exposure_us < 0.0) {
      if (!has_auto) return Status(StatusCode::kUnsupported, Name() + " has no automatic exposure");
      arv_camera_set_exposure_time_auto(camera_, ARV_AUTO_CONTINUOUS, &error);
    } else {
      if (has_auto) arv_camera_set_exposure_time_auto(camera_, ARV_AUTO_OFF, &error);
      if (error == nullptr) arv_camera_set_exposure_time(camera_, config.exposure_us, &error);
    }
    if (Status status =
            TakeError(&error, StatusCode::kUnsupported, Name() + " refuses the exposure setting");
        !status.ok())
      return status;
  }
  if (!std::isnan(config.gain_db)) {
    const bool has_auto = arv_camera_is_gain_auto_available(camera_, nullptr);
    if (config.gain_db < 0.0) {
      if (!has_auto) return Status(StatusCode::kUnsupported, Name() + " has no automatic gain");
      arv_camera_set_gain_auto(camera_, ARV_AUTO_CONTINUOUS, &error);
    } else {
      if (has_auto) arv_camera_set_gain_auto(camera_, ARV_AUTO_OFF, &error);
      if (error == nullptr) arv_camera_set_gain(camera_, config.gain_db, &error);
    }
    if (Status status =
            TakeError(&error, StatusCode::kUnsupported, Name() + " refuses the gain setting");
        !status.ok())
      return status;
  }
  if (config.software_trigger) {
    if (!arv_camera_is_software_trigger_supported(camera_, nullptr))
      return Status(StatusCode::kUnsupported, Name() + " has no software trigger");
    arv_camera_set_trigger(camera_, "Software", &error);
  } else if (!config.trigger_line.empty()) {
    arv_camera_set_trigger(camera_, config.trigger_line.c_str(), &error);
  } else {
    arv_camera_clear_triggers(camera_, &error);
  }
  if (Status status =
          TakeError(&error, StatusCode::kUnsupported, Name() + " refuses the trigger setting");
      !status.ok())
    return status;

  return ReadApplied(config);
}

Status AravisSource::ReadApplied(const StreamConfig& config) {
  constexpr double kUnknown = std::numeric_limits<double>::quiet_NaN();
  GError* error = nullptr;
  gint x = 0, y = 0;
  arv_camera_get_region(camera_, &x, &y, &info_.width, &info_.height, &error);
  if (Status status =
          TakeError(&error, StatusCode::kIoError, "cannot read the region of " + Name());
      !status.ok())
    return status;
  info_.pixel_format = WireFormatName(format_);
  info_.exposure_us = arv_camera_is_exposure_time_available(camera_, nullptr)
                          ? arv_camera_get_exposure_time(camera_, nullptr)
                          : kUnknown;
  info_.gain_db = arv_camera_is_gain_available(camera_, nullptr)
                      ? arv_camera_get_gain(camera_, nullptr)
                      : kUnknown;
  info_.frames_per_second = arv_camera_is_frame_rate_available(camera_, nullptr)
                                ? arv_camera_get_frame_rate(camera_, nullptr)
                                : kUnknown;
  const bool exposure_auto = arv_camera_is_exposure_auto_available(camera_, nullptr) &&
                             IsAutomatic(arv_camera_get_exposure_time_auto(camera_, nullptr));
  const bool gain_auto = arv_camera_is_gain_auto_available(camera_, nullptr) &&
                         IsAutomatic(arv_camera_get_gain_auto(camera_, nullptr));
  info_.exposure_mode = exposure_auto || gain_auto      ? kExposureAuto
                        : std::isnan(info_.exposure_us) ? ""
                                                        : kExposureManual;
  info_.trigger = config.software_trigger ? "software" : config.trigger_line;
  return Status::Ok();
}

Status AravisSource::DoConfigure(const StreamConfig& config) {
  if (camera_ == nullptr) {
    if (Status status = Connect(); !status.ok()) return status;
  }
  return ApplyConfig(config);
}

Status AravisSource::StartStream() {
  GError* error = nullptr;
  const guint payload = arv_camera_get_payload(camera_, &error);
  if (Status status = TakeError(&error, StatusCode::kIoError,
                                "cannot read the frame size (PayloadSize) of " + Name());
      !status.ok())
    return status;
  stream_ = arv_camera_create_stream(camera_, nullptr, nullptr, &error);
  if (stream_ == nullptr) {
    return TakeError(&error, StatusCode::kIoError, "cannot open the stream of " + Name());
  }
  if (ARV_IS_GV_STREAM(stream_)) {
    // A whole frame arrives in one burst; a socket buffer smaller than a few frames drops packets
    // of large frames whenever the stream thread is descheduled.
    const long long socket_buffer = params_.socket_buffer > 0
                                        ? params_.socket_buffer
                                        : std::max<long long>(4LL * payload, 4LL << 20);
    g_object_set(stream_, "socket-buffer", ARV_GV_STREAM_SOCKET_BUFFER_FIXED, "socket-buffer-size",
                 static_cast<gint>(std::min<long long>(socket_buffer, G_MAXINT)), nullptr);
  }
  for (long long i = 0; i < params_.buffers; ++i)
    arv_stream_push_buffer(stream_, arv_buffer_new_allocate(payload));
  arv_camera_start_acquisition(camera_, &error);
  if (Status status =
          TakeError(&error, StatusCode::kIoError, "cannot start acquisition on " + Name());
      !status.ok()) {
    CloseStream();
    return status;
  }
  stats_ = {};
  last_alive_ = Clock::now();
  return Status::Ok();
}

Status AravisSource::DoStart() {
  if (camera_ == nullptr) {
    // Reopen after a loss: the camera may have come back, with its settings reset.
    if (Status status = Connect(); !status.ok()) return status;
    if (Status status = ApplyConfig(config()); !status.ok()) return status;
  }
  if (Status status = StartStream(); !status.ok()) {
    if (status.code() == StatusCode::kDeviceLost) ReleaseLostCamera();
    return status;
  }
  lost_ = false;
  return Status::Ok();
}

Status AravisSource::Deliver(ArvBuffer* buffer, Frame* frame) {
  last_alive_ = Clock::now();
  Status status;
  const ArvBufferStatus buffer_status = arv_buffer_get_status(buffer);
  const uint64_t sequence = arv_buffer_get_frame_id(buffer);
  if (buffer_status != ARV_BUFFER_STATUS_SUCCESS) {
    status = Status(StatusCode::kIncompleteFrame,
                    "frame " + std::to_string(sequence) + " from " + Name() +
                        " arrived incomplete (Aravis buffer status " +
                        std::to_string(static_cast<int>(buffer_status)) +
                        "; packets lost: check the link and the socket buffer, docs/gige.md)");
  } else {
    WireFormat format;
    const ArvPixelFormat code = arv_buffer_get_image_pixel_format(buffer);
    if (!WireFormatFromCode(code, &format)) {
      char hex[16];
      std::snprintf(hex, sizeof hex, "0x%08x", static_cast<unsigned>(code));
      status =
          Status(StatusCode::kUnsupported, Name() + " sent a frame in pixel format " + hex +
                                               ", not the configured " + WireFormatName(format_));
    } else {
      size_t size = 0;
      const void* data = arv_buffer_get_image_data(buffer, &size);
      Frame result;
      status =
          ConvertToImage(WireFormatLayout(format), static_cast<const uint8_t*>(data), size,
                         arv_buffer_get_image_width(buffer), arv_buffer_get_image_height(buffer), 0,
                         OutputColor::kNative, &result.image);
      if (status.ok()) {
        result.sequence = sequence;
        result.timestamp_ns = RealTimeToMonotonicNs(arv_buffer_get_system_timestamp(buffer));
        *frame = std::move(result);
      }
    }
  }
  arv_stream_push_buffer(stream_, buffer);
  return status;
}

bool AravisSource::ProbeAlive(std::string* why) {
  GError* error = nullptr;
  if (arv_camera_is_gv_device(camera_)) {
    guint32 privilege = 0;
    arv_device_read_register(arv_camera_get_device(camera_), kControlChannelPrivilegeRegister,
                             &privilege, &error);
    if (error == nullptr && (privilege & kControlBits) == 0) {
      *why =
          Name() + " no longer grants us control (its heartbeat timeout expired, or it restarted)";
      return false;
    }
  } else {
    arv_camera_get_payload(camera_, &error);
  }
  if (error == nullptr) return true;
  *why = Name() + " stopped answering its control channel (" + error->message + ")";
  g_clear_error(&error);
  return false;
}

Status AravisSource::MarkLost(const std::string& why) {
  stats_ = Stats();  // the counters of the stream up to the loss, before Stats() stops asking it
  lost_ = true;
  lost_reason_ = why;
  return Status(StatusCode::kDeviceLost, why + "; call Stop and Start to reopen it");
}

Status AravisSource::DoNextFrame(Frame* frame, std::chrono::milliseconds timeout) {
  if (lost_)
    return Status(StatusCode::kDeviceLost, lost_reason_ + "; call Stop and Start to reopen it");
  const Clock::time_point deadline = Clock::now() + timeout;
  const auto probe_interval = std::chrono::milliseconds(params_.probe_ms);
  while (true) {
    if (control_lost_.load())
      return MarkLost(Name() + " reports that we lost its control channel (heartbeat)");
    const auto remaining = std::max(Clock::duration::zero(), deadline - Clock::now());
    const auto slice = std::min<Clock::duration>(remaining, probe_interval);
    ArvBuffer* buffer = arv_stream_timeout_pop_buffer(
        stream_, std::chrono::duration_cast<std::chrono::microseconds>(slice).count());
    if (buffer != nullptr) return Deliver(buffer, frame);
    if (Clock::now() - last_alive_ >= probe_interval) {
      std::string why;
      if (!ProbeAlive(&why)) return MarkLost(why);
      last_alive_ = Clock::now();
    }
    if (Clock::now() >= deadline) {
      return Status(StatusCode::kTimeout, "no frame from " + Name() + " within " +
                                              std::to_string(timeout.count()) + " ms");
    }
  }
}

Status AravisSource::DoTrigger() {
  if (lost_)
    return Status(StatusCode::kDeviceLost, lost_reason_ + "; call Stop and Start to reopen it");
  GError* error = nullptr;
  arv_camera_software_trigger(camera_, &error);
  Status status = TakeError(&error, StatusCode::kIoError, Name() + " refuses the software trigger");
  if (status.code() == StatusCode::kDeviceLost) return MarkLost(status.message());
  return status;
}

SourceControls AravisSource::Controls() const {
  SourceControls controls;
  if (camera_ == nullptr) return controls;
  controls.formats = FormatLines(camera_);
  gint width = 0, height = 0;
  arv_camera_get_sensor_size(camera_, &width, &height, nullptr);
  controls.max_region_width = width;
  controls.max_region_height = height;
  const auto range = [](bool available, void (*bounds)(ArvCamera*, double*, double*, GError**),
                        ArvCamera* camera, ControlRange* out) {
    out->available = available;
    if (!available) return;
    GError* error = nullptr;
    bounds(camera, &out->min, &out->max, &error);
    if (error != nullptr) {
      out->min = out->max = std::numeric_limits<double>::quiet_NaN();
      g_clear_error(&error);
    }
  };
  range(arv_camera_is_frame_rate_available(camera_, nullptr), arv_camera_get_frame_rate_bounds,
        camera_, &controls.frames_per_second);
  range(arv_camera_is_exposure_time_available(camera_, nullptr),
        arv_camera_get_exposure_time_bounds, camera_, &controls.exposure_us);
  range(arv_camera_is_gain_available(camera_, nullptr), arv_camera_get_gain_bounds, camera_,
        &controls.gain_db);
  controls.exposure_us.has_auto = arv_camera_is_exposure_auto_available(camera_, nullptr);
  controls.gain_db.has_auto = arv_camera_is_gain_auto_available(camera_, nullptr);
  controls.auto_exposure_lock = controls.exposure_us.has_auto || controls.gain_db.has_auto;
  controls.software_trigger = arv_camera_is_software_trigger_supported(camera_, nullptr);
  guint n = 0;
  const char** sources = arv_camera_dup_available_trigger_sources(camera_, &n, nullptr);
  for (guint i = 0; sources != nullptr && i < n; ++i)
    if (std::strcmp(sources[i], "Software") != 0) controls.trigger_lines.push_back(sources[i]);
  g_free(sources);
  return controls;
}

Status AravisSource::DoLockAutoExposure() {
  if (lost_)
    return Status(StatusCode::kDeviceLost, lost_reason_ + "; call Stop and Start to reopen it");
  GError* error = nullptr;
  // Each automatic control is read where it has got to and set to that value by hand.
  if (arv_camera_is_exposure_auto_available(camera_, nullptr) &&
      IsAutomatic(arv_camera_get_exposure_time_auto(camera_, &error)) && error == nullptr) {
    const double exposure_us = arv_camera_get_exposure_time(camera_, &error);
    if (error == nullptr) arv_camera_set_exposure_time_auto(camera_, ARV_AUTO_OFF, &error);
    if (error == nullptr) arv_camera_set_exposure_time(camera_, exposure_us, &error);
  }
  if (error == nullptr && arv_camera_is_gain_auto_available(camera_, nullptr) &&
      IsAutomatic(arv_camera_get_gain_auto(camera_, &error)) && error == nullptr) {
    const double gain = arv_camera_get_gain(camera_, &error);
    if (error == nullptr) arv_camera_set_gain_auto(camera_, ARV_AUTO_OFF, &error);
    if (error == nullptr) arv_camera_set_gain(camera_, gain, &error);
  }
  Status status =
      TakeError(&error, StatusCode::kUnsupported, Name() + " refuses to lock its exposure");
  if (status.code() == StatusCode::kDeviceLost) return MarkLost(status.message());
  if (!status.ok()) return status;
  if (status = ReadApplied(config()); !status.ok()) return status;
  info_.exposure_mode = kExposureLocked;
  return Status::Ok();
}

void AravisSource::StopAcquisition() {
  GError* error = nullptr;
  arv_camera_stop_acquisition(camera_, &error);
  // A camera that does not answer is reopened on the next Start.
  if (error != nullptr && IsConnectionError(error)) lost_ = true;
  g_clear_error(&error);
}

Status AravisSource::DoStop() {
  if (!lost_) StopAcquisition();
  stats_ = Stats();
  if (lost_) {
    ReleaseLostCamera();
    lost_ = false;
  } else {
    CloseStream();
  }
  return Status::Ok();
}

SourceStats AravisSource::Stats() const {
  if (stream_ == nullptr || lost_) return stats_;
  guint64 completed = 0, failures = 0, underruns = 0;
  arv_stream_get_statistics(stream_, &completed, &failures, &underruns);
  SourceStats stats;
  stats.completed = completed;
  stats.failed = failures + underruns;
  if (ARV_IS_GV_STREAM(stream_)) {
    guint64 resent = 0, missing = 0;
    arv_gv_stream_get_statistics(ARV_GV_STREAM(stream_), &resent, &missing);
    stats.resent = resent;
  }
  return stats;
}

void AravisSource::CloseStream() {
  if (stream_ == nullptr) return;
  g_object_unref(stream_);  // joins the stream thread and frees its buffers
  stream_ = nullptr;
}

void AravisSource::CloseCamera() {
  if (camera_ == nullptr) return;
  if (control_lost_handler_ != 0) {
    g_signal_handler_disconnect(arv_camera_get_device(camera_), control_lost_handler_);
    control_lost_handler_ = 0;
  }
  g_object_unref(camera_);
  camera_ = nullptr;
}

void AravisSource::ReleaseLostCamera() {
  if (reaper_.joinable()) reaper_.join();
  if (camera_ != nullptr && control_lost_handler_ != 0) {
    g_signal_handler_disconnect(arv_camera_get_device(camera_), control_lost_handler_);
    control_lost_handler_ = 0;
  }
  ArvStream* stream = std::exchange(stream_, nullptr);
  ArvCamera* camera = std::exchange(camera_, nullptr);
  reaper_ = std::thread([stream, camera] {
    if (stream != nullptr) g_object_unref(stream);
    if (camera != nullptr) g_object_unref(camera);
  });
}

}  // namespace

Status OpenAravisSource(const SourceUri& uri, std::unique_ptr<FrameSource>* source) {
  Params params;
  Status status;
  ParsePositive(uri, "packet_size", &params.packet_size, &status);
  ParsePositive(uri, "socket_buffer", &params.socket_buffer, &status);
  ParsePositive(uri, "buffers", &params.buffers, &status);
  ParsePositive(uri, "probe_ms", &params.probe_ms, &status);
  if (!status.ok()) return status;
  for (const auto& [key, value] : uri.params) {
    if (key != "packet_size" && key != "socket_buffer" && key != "buffers" && key != "probe_ms") {
      return Status(StatusCode::kInvalidArgument,
                    "source '" + uri.ToString() + "': unknown parameter '" + key +
                        "' (aravis: takes packet_size, socket_buffer, buffers, probe_ms)");
    }
  }
  auto aravis = std::make_unique<AravisSource>(uri, params);
  if (Status connected = aravis->Connect(); !connected.ok()) return connected;
  *source = std::move(aravis);
  return Status::Ok();
}

Status ListAravisDevices(std::vector<DeviceInfo>* devices) {
  const char* enabled = std::getenv("RAYCAL_GIGE_DISCOVERY");
  if (enabled == nullptr || std::strcmp(enabled, "1") != 0) {
    return Status(StatusCode::kUnsupported,
                  "GigE Vision discovery is off because it broadcasts on every network "
                  "interface; set RAYCAL_GIGE_DISCOVERY=1 to list cameras, or open one by "
                  "address as aravis:ADDRESS");
  }
  arv_update_device_list();
  const unsigned int n = arv_get_n_devices();
  for (unsigned int i = 0; i < n; ++i) {
    const char* id = arv_get_device_id(i);
    const char* address = arv_get_device_address(i);
    const char* protocol = arv_get_device_protocol(i);
    const bool is_gige = protocol != nullptr && std::strcmp(protocol, "GigEVision") == 0;
    const std::string name = is_gige && address != nullptr ? address : (id ? id : "");
    DeviceInfo info;
    info.uri = "aravis:" + name;
    info.description = std::string(arv_get_device_vendor(i) ? arv_get_device_vendor(i) : "") + " " +
                       (arv_get_device_model(i) ? arv_get_device_model(i) : "") + " (" +
                       (protocol ? protocol : "?") + ", id " + (id ? id : "?") + ")";
    GError* error = nullptr;
    ArvCamera* camera = arv_camera_new(name.c_str(), &error);
    if (camera != nullptr) {
      info.formats = FormatLines(camera);
      g_object_unref(camera);
    } else {
      info.description += "; cannot open it to read its formats: " + std::string(error->message);
      g_clear_error(&error);
    }
    devices->push_back(std::move(info));
  }
  return Status::Ok();
}

}  // namespace raycal
