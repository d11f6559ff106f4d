#include "drivers/v4l2/v4l2_source.h"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/mman.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>
#include <limits>
#include <optional>

#include "drivers/pixel_conversion.h"
#include "drivers/source_lifecycle.h"

namespace raycal {
namespace {

using Clock = std::chrono::steady_clock;

// The V4L2 fourccs converted, with their memory layouts; lossless formats first: the order in
// which an unspecified pixel format is chosen.
struct FourccLayout {
  uint32_t fourcc;
  PixelLayout layout;
};
constexpr FourccLayout kFourccLayouts[] = {
    {MakeFourcc('G', 'R', 'E', 'Y'), PixelLayout::kMono8},
    {MakeFourcc('Y', 'U', 'Y', 'V'), PixelLayout::kYuyv},
    {MakeFourcc('R', 'G', 'B', '3'), PixelLayout::kRgb8},
    {MakeFourcc('B', 'G', 'R', '3'), PixelLayout::kBgr8},
    {MakeFourcc('N', 'V', '1', '2'), PixelLayout::kNv12},
    {MakeFourcc('B', 'A', '8', '1'), PixelLayout::kBayerBggr8},
    {MakeFourcc('G', 'B', 'R', 'G'), PixelLayout::kBayerGbrg8},
    {MakeFourcc('G', 'R', 'B', 'G'), PixelLayout::kBayerGrbg8},
    {MakeFourcc('R', 'G', 'G', 'B'), PixelLayout::kBayerRggb8},
    {MakeFourcc('M', 'J', 'P', 'G'), PixelLayout::kJpeg},
};

bool IsConvertibleFourcc(uint32_t fourcc) {
  PixelLayout unused;
  return V4l2FourccLayout(fourcc, &unused);
}

std::string ErrnoText(int error) { return std::strerror(error); }

std::string SizeText(uint32_t width, uint32_t height) {
  return std::to_string(width) + "x" + std::to_string(height);
}

Status OpenNode(V4l2Io& io, const std::string& path, int* fd) {
  *fd = io.Open(path.c_str(), O_RDWR | O_NONBLOCK);
  if (*fd >= 0) return Status::Ok();
  const int error = errno;
  switch (error) {
    case ENOENT:
    case ENODEV:
    case ENXIO:
      return Status(StatusCode::kNotFound, "there is no V4L2 device " + path +
                                               "; 'raycal devices' lists the cameras present");
    case EACCES:
    case EPERM:
      return Status(StatusCode::kIoError,
                    "permission denied opening " + path + "; add the user to the 'video' group");
    case EBUSY:
      return Status(StatusCode::kBusy, path + " is used by another process; close it first");
    default:
      return Status(StatusCode::kIoError, "cannot open " + path + ": " + ErrnoText(error));
  }
}

// Capabilities of the node itself (not of the whole physical device).
Status QueryCaptureCapabilities(V4l2Io& io, int fd, const std::string& path, v4l2_capability* cap) {
  *cap = {};
  if (io.Ioctl(fd, VIDIOC_QUERYCAP, cap) < 0) {
    const int error = errno;
    if (error == ENOTTY || error == EINVAL)
      return Status(StatusCode::kUnsupported, path + " is not a V4L2 device");
    return Status(StatusCode::kIoError, "VIDIOC_QUERYCAP on " + path + ": " + ErrnoText(error));
  }
  const uint32_t caps =
      (cap->capabilities & V4L2_CAP_DEVICE_CAPS) ? cap->device_caps : cap->capabilities;
  if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) {
    return Status(StatusCode::kUnsupported, path + " is not a single-planar video capture node" +
                                                ((caps & V4L2_CAP_VIDEO_CAPTURE_MPLANE)
                                                     ? " (multi-planar devices are not supported)"
                                                     : " (a metadata or output node?)"));
  }
  if (!(caps & V4L2_CAP_STREAMING)) {
    return Status(StatusCode::kUnsupported, path + " cannot stream through memory-mapped buffers");
  }
  return Status::Ok();
}

std::vector<uint32_t> EnumerateFourccs(V4l2Io& io, int fd) {
  std::vector<uint32_t> fourccs;
  for (uint32_t index = 0;; ++index) {
    v4l2_fmtdesc desc{};
    desc.index = index;
    desc.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (io.Ioctl(fd, VIDIOC_ENUM_FMT, &desc) < 0) break;  // EINVAL past the last one
    fourccs.push_back(desc.pixelformat);
  }
  return fourccs;
}

// "640x480 1280x720", or "16x16-1920x1080" for stepwise sizes.
std::string FrameSizesText(V4l2Io& io, int fd, uint32_t fourcc) {
  std::string text;
  for (uint32_t index = 0;; ++index) {
    v4l2_frmsizeenum size{};
    size.index = index;
    size.pixel_format = fourcc;
    if (io.Ioctl(fd, VIDIOC_ENUM_FRAMESIZES, &size) < 0) break;
    if (!text.empty()) text += " ";
    if (size.type == V4L2_FRMSIZE_TYPE_DISCRETE) {
      text += SizeText(size.discrete.width, size.discrete.height);
    } else {
      text += SizeText(size.stepwise.min_width, size.stepwise.min_height) + "-" +
              SizeText(size.stepwise.max_width, size.stepwise.max_height);
      break;
    }
  }
  return text;
}

std::string FourccListText(const std::vector<uint32_t>& fourccs) {
  std::string text;
  for (uint32_t fourcc : fourccs) text += (text.empty() ? "" : ", ") + FourccName(fourcc);
  return text.empty() ? "none" : text;
}

class V4l2Source final : public LifecycleSource {
 public:
  V4l2Source(V4l2Io& io, SourceUri uri, OutputColor output, uint32_t buffer_count,
             std::optional<int32_t> raw_gain)
      : LifecycleSource(uri.path, /*has_software_trigger=*/false),
        io_(io),
        uri_(std::move(uri)),
        output_(output),
        buffer_count_(buffer_count),
        raw_gain_(raw_gain) {}

  ~V4l2Source() override {
    ReleaseBuffers();
    if (fd_ >= 0) io_.Close(fd_);
  }

  Status OpenDevice() {
    if (Status status = OpenNode(io_, uri_.path, &fd_); !status.ok()) return status;
    v4l2_capability cap;
    if (Status status = QueryCaptureCapabilities(io_, fd_, uri_.path, &cap); !status.ok()) {
      io_.Close(fd_);
      fd_ = -1;
      return status;
    }
    card_ = reinterpret_cast<const char*>(cap.card);
    lost_ = false;
    return Status::Ok();
  }

  SourceInfo Info() const override {
    SourceInfo info;
    info.driver = "v4l2";
    info.device_id = uri_.path + (card_.empty() ? "" : " (" + card_ + ")");
    info.uri = uri_.ToString();
    info.width = static_cast<int>(format_.width);
    info.height = static_cast<int>(format_.height);
    info.pixel_format = format_.pixelformat ? FourccName(format_.pixelformat) : "";
    info.exposure_us = exposure_us_;
    // What the device reports now, where it says.
    v4l2_streamparm parm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (fd_ >= 0 && io_.Ioctl(fd_, VIDIOC_G_PARM, &parm) == 0 &&
        parm.parm.capture.timeperframe.numerator > 0)
      info.frames_per_second = static_cast<double>(parm.parm.capture.timeperframe.denominator) /
                               parm.parm.capture.timeperframe.numerator;
    int32_t mode = 0, units = 0;
    if (GetControl(V4L2_CID_EXPOSURE_AUTO, &mode)) {
      const bool manual = mode == V4L2_EXPOSURE_MANUAL;
      info.exposure_mode = !manual            ? kExposureAuto
                           : exposure_locked_ ? kExposureLocked
                                              : kExposureManual;
      if (manual && GetControl(V4L2_CID_EXPOSURE_ABSOLUTE, &units))
        info.exposure_us = static_cast<double>(units) * 100.0;
    } else if (!std::isnan(exposure_us_)) {
      info.exposure_mode = kExposureManual;
    }
    return info;
  }

  SourceControls Controls() const override {
    SourceControls controls;
    if (fd_ < 0) return controls;
    for (uint32_t fourcc : EnumerateFourccs(io_, fd_))
      if (IsConvertibleFourcc(fourcc))
        controls.formats.push_back(FourccName(fourcc) + " " + FrameSizesText(io_, fd_, fourcc));
    v4l2_streamparm parm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    // V4L2 lists frame intervals per format and size; the range is not summarised here.
    controls.frames_per_second.available = io_.Ioctl(fd_, VIDIOC_G_PARM, &parm) == 0 &&
                                           (parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME);
    v4l2_queryctrl query;
    if (QueryControl(V4L2_CID_EXPOSURE_ABSOLUTE, &query)) {
      controls.exposure_us.available = true;
      controls.exposure_us.min = query.minimum * 100.0;  // V4L2 counts 100 us
      controls.exposure_us.max = query.maximum * 100.0;
    }
    controls.exposure_us.has_auto = QueryControl(V4L2_CID_EXPOSURE_AUTO, &query);
    controls.auto_exposure_lock = controls.exposure_us.has_auto && controls.exposure_us.available;
    // V4L2 gain has no unit: only its automatic mode is a StreamConfig::gain_db (?gain=N sets it).
    controls.gain_db.has_auto = QueryControl(V4L2_CID_AUTOGAIN, &query);
    return controls;
  }

  SourceStats Stats() const override { return stats_; }

 private:
  struct MappedBuffer {
    void* address = MAP_FAILED;
    size_t length = 0;
  };

  Status DoConfigure(const StreamConfig& config) override {
    if (lost_) {
      if (Status status = Reopen(); !status.ok()) return status;
    }
    return ApplyConfig(config);
  }

  Status DoStart() override {
    if (lost_) {
      if (Status status = Reopen(); !status.ok()) return status;
      if (Status status = ApplyConfig(config()); !status.ok()) return status;
    }
    if (Status status = MapBuffers(); !status.ok()) {
      ReleaseBuffers();
      return status;
    }
    for (uint32_t index = 0; index < buffers_.size(); ++index) {
      if (Status status = Queue(index); !status.ok()) {
        ReleaseBuffers();
        return status;
      }
    }
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (io_.Ioctl(fd_, VIDIOC_STREAMON, &type) < 0) {
      Status status = ErrnoStatus("VIDIOC_STREAMON", errno);
      ReleaseBuffers();
      return status;
    }
    stats_ = {};
    last_sequence_.reset();
    return Status::Ok();
  }

  Status DoNextFrame(Frame* frame, std::chrono::milliseconds timeout) override {
    if (lost_) return LostStatus();
    const Clock::time_point deadline = Clock::now() + timeout;
    while (true) {
      const auto remaining =
          std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
      pollfd poll_fd{fd_, POLLIN, 0};
      const int ready =
          io_.Poll(&poll_fd, 1, static_cast<int>(std::max<int64_t>(0, remaining.count())));
      if (ready < 0) {
        if (errno == EINTR) continue;
        return ErrnoStatus("poll", errno);
      }
      if (ready == 0) {
        return Status(StatusCode::kTimeout, "no frame from " + uri_.path + " within " +
                                                std::to_string(timeout.count()) + " ms");
      }
      // With buffers always queued while streaming, POLLERR only means the device went away.
      if (poll_fd.revents & (POLLERR | POLLHUP | POLLNVAL)) {
        lost_ = true;
        return LostStatus();
      }
      v4l2_buffer buffer{};
      buffer.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      buffer.memory = V4L2_MEMORY_MMAP;
      if (io_.Ioctl(fd_, VIDIOC_DQBUF, &buffer) < 0) {
        const int error = errno;
        if (error == EAGAIN || error == EINTR) continue;
        return ErrnoStatus("VIDIOC_DQBUF", error);
      }
      return Deliver(buffer, frame);
    }
  }

  Status DoStop() override {
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    // After a loss the node only answers ENODEV; the buffers are released all the same.
    if (io_.Ioctl(fd_, VIDIOC_STREAMOFF, &type) < 0 && !lost_) {
      const int error = errno;
      ReleaseBuffers();
      return ErrnoStatus("VIDIOC_STREAMOFF", error);
    }
    ReleaseBuffers();
    return Status::Ok();
  }

  Status ErrnoStatus(const char* call, int error) {
    if (error == ENODEV || error == EIO) {
      lost_ = true;
      return LostStatus();
    }
    if (error == EBUSY) {
      return Status(StatusCode::kBusy, std::string(call) + " on " + uri_.path +
                                           ": the device is in use by another process");
    }
    return Status(StatusCode::kIoError,
                  std::string(call) + " on " + uri_.path + ": " + ErrnoText(error));
  }

  Status LostStatus() const {
    return Status(
        StatusCode::kDeviceLost,
        "the camera " + uri_.path + " went away (unplugged?); plug it in and Start again");
  }

  Status Reopen() {
    ReleaseBuffers();
    if (fd_ >= 0) io_.Close(fd_);
    fd_ = -1;
    return OpenDevice();
  }

  uint32_t ChooseFourcc(const StreamConfig& config, const std::vector<uint32_t>& offered,
                        Status* status) const {
    auto is_offered = [&](uint32_t fourcc) {
      return std::find(offered.begin(), offered.end(), fourcc) != offered.end();
    };
    if (!config.pixel_format.empty()) {
      const uint32_t fourcc = V4l2FourccFromName(config.pixel_format);
      if (fourcc == 0 || !IsConvertibleFourcc(fourcc)) {
        *status = Status(StatusCode::kUnsupported,
                         "pixel format '" + config.pixel_format +
                             "' is not one raycal converts; use GREY, YUYV, RGB24, BGR24, NV12, "
                             "MJPG or an 8-bit Bayer format");
      } else if (!is_offered(fourcc)) {
        *status =
            Status(StatusCode::kUnsupported, uri_.path + " does not offer " + config.pixel_format +
                                                 "; it offers " + FourccListText(offered));
      }
      return status->ok() ? fourcc : 0;
    }
    for (const FourccLayout& row : kFourccLayouts)
      if (is_offered(row.fourcc)) return row.fourcc;
    *status = Status(StatusCode::kUnsupported, uri_.path + " offers no format raycal converts (" +
                                                   FourccListText(offered) + ")");
    return 0;
  }

  Status ApplyConfig(const StreamConfig& config) {
    exposure_locked_ = false;
    Status status;
    const uint32_t fourcc = ChooseFourcc(config, EnumerateFourccs(io_, fd_), &status);
    if (!status.ok()) return status;
    if (Status s = ApplyFormat(config, fourcc); !s.ok()) return s;
    if (config.frames_per_second > 0.0) {
      if (Status s = ApplyFrameRate(config.frames_per_second); !s.ok()) return s;
    }
    if (!std::isnan(config.exposure_us)) {
      if (Status s = ApplyExposure(config.exposure_us); !s.ok()) return s;
    }
    if (!std::isnan(config.gain_db)) {
      if (config.gain_db >= 0.0) {
        return Status(StatusCode::kUnsupported,
                      "V4L2 gain has no unit; set the raw gain with ?gain=N in the URI, or a "
                      "negative gain for auto");
      }
      if (Status s = SetControl(V4L2_CID_AUTOGAIN, "auto gain", 1); !s.ok()) return s;
    }
    if (raw_gain_) {
      v4l2_queryctrl query;
      if (QueryControl(V4L2_CID_AUTOGAIN, &query)) {
        if (Status s = SetControl(V4L2_CID_AUTOGAIN, "auto gain", 0); !s.ok()) return s;
      }
      if (Status s = SetControl(V4L2_CID_GAIN, "gain", *raw_gain_); !s.ok()) return s;
    }
    return Status::Ok();
  }

  Status ApplyFormat(const StreamConfig& config, uint32_t fourcc) {
    v4l2_format format{};
    format.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (io_.Ioctl(fd_, VIDIOC_G_FMT, &format) < 0) return ErrnoStatus("VIDIOC_G_FMT", errno);
    format.fmt.pix.pixelformat = fourcc;
    if (config.width > 0) format.fmt.pix.width = static_cast<uint32_t>(config.width);
    if (config.height > 0) format.fmt.pix.height = static_cast<uint32_t>(config.height);
    format.fmt.pix.field = V4L2_FIELD_NONE;
    format.fmt.pix.bytesperline = 0;  // let the driver choose its row pitch
    v4l2_format tried = format;
    if (io_.Ioctl(fd_, VIDIOC_TRY_FMT, &tried) < 0) return ErrnoStatus("VIDIOC_TRY_FMT", errno);
    // The kernel adjusts instead of refusing; a calibration needs exactly what was asked.
    const bool size_changed = (config.width > 0 && tried.fmt.pix.width != format.fmt.pix.width) ||
                              (config.height > 0 && tried.fmt.pix.height != format.fmt.pix.height);
    if (tried.fmt.pix.pixelformat != fourcc || size_changed) {
      return Status(StatusCode::kUnsupported,
                    uri_.path + " cannot deliver " + FourccName(fourcc) + " at " +
                        SizeText(format.fmt.pix.width, format.fmt.pix.height) + "; nearest is " +
                        FourccName(tried.fmt.pix.pixelformat) + " at " +
                        SizeText(tried.fmt.pix.width, tried.fmt.pix.height) +
                        " (sizes: " + FrameSizesText(io_, fd_, fourcc) + ")");
    }
    if (io_.Ioctl(fd_, VIDIOC_S_FMT, &format) < 0) return ErrnoStatus("VIDIOC_S_FMT", errno);
    format_ = format.fmt.pix;
    return Status::Ok();
  }

  Status ApplyFrameRate(double frames_per_second) {
    v4l2_streamparm parm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (io_.Ioctl(fd_, VIDIOC_G_PARM, &parm) < 0 ||
        !(parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME)) {
      return Status(StatusCode::kUnsupported, uri_.path + " does not let the frame rate be set");
    }
    parm.parm.capture.timeperframe.numerator = 1000;
    parm.parm.capture.timeperframe.denominator =
        static_cast<uint32_t>(std::lround(frames_per_second * 1000.0));
    if (io_.Ioctl(fd_, VIDIOC_S_PARM, &parm) < 0) return ErrnoStatus("VIDIOC_S_PARM", errno);
    return Status::Ok();
  }

  Status ApplyExposure(double exposure_us) {
    v4l2_queryctrl query;
    const bool has_auto = QueryControl(V4L2_CID_EXPOSURE_AUTO, &query);
    if (exposure_us < 0.0) {
      if (!has_auto) return Status(StatusCode::kUnsupported, uri_.path + " has no auto exposure");
      exposure_us_ = std::numeric_limits<double>::quiet_NaN();
      // UVC cameras offer aperture priority as their only automatic mode; others offer AUTO.
      if (SetControl(V4L2_CID_EXPOSURE_AUTO, "auto exposure", V4L2_EXPOSURE_AUTO).ok())
        return Status::Ok();
      return SetControl(V4L2_CID_EXPOSURE_AUTO, "auto exposure", V4L2_EXPOSURE_APERTURE_PRIORITY);
    }
    if (has_auto) {
      if (Status s = SetControl(V4L2_CID_EXPOSURE_AUTO, "auto exposure", V4L2_EXPOSURE_MANUAL);
          !s.ok())
        return s;
    }
    const int64_t units = std::llround(exposure_us / 100.0);  // V4L2 counts 100 us steps
    if (QueryControl(V4L2_CID_EXPOSURE_ABSOLUTE, &query) &&
        (units < query.minimum || units > query.maximum)) {
      return Status(StatusCode::kUnsupported,
                    "exposure " + std::to_string(exposure_us) + " us is outside the range " +
                        std::to_string(query.minimum * 100) + ".." +
                        std::to_string(static_cast<int64_t>(query.maximum) * 100) + " us of " +
                        uri_.path);
    }
    if (Status s = SetControl(V4L2_CID_EXPOSURE_ABSOLUTE, "exposure", static_cast<int32_t>(units));
        !s.ok())
      return s;
    exposure_us_ = static_cast<double>(units) * 100.0;
    return Status::Ok();
  }

  // Automatic exposure (and gain) fixed where they are: the exposure the device reached, read
  // back, is set by hand; automatic gain is switched off at its current value.
  Status DoLockAutoExposure() override {
    if (lost_) {
      return Status(
          StatusCode::kDeviceLost,
          "the camera " + uri_.path + " went away (unplugged?); plug it in and Start again");
    }
    int32_t mode = 0, units = 0;
    if (GetControl(V4L2_CID_EXPOSURE_AUTO, &mode) && mode != V4L2_EXPOSURE_MANUAL) {
      if (!GetControl(V4L2_CID_EXPOSURE_ABSOLUTE, &units))
        return Status(StatusCode::kUnsupported,
                      uri_.path + " does not report the exposure its automatic mode chose");
      if (Status s = SetControl(V4L2_CID_EXPOSURE_AUTO, "auto exposure", V4L2_EXPOSURE_MANUAL);
          !s.ok())
        return s;
      if (Status s = SetControl(V4L2_CID_EXPOSURE_ABSOLUTE, "exposure", units); !s.ok()) return s;
      exposure_us_ = static_cast<double>(units) * 100.0;
    }
    int32_t auto_gain = 0;
    if (GetControl(V4L2_CID_AUTOGAIN, &auto_gain) && auto_gain != 0) {
      if (Status s = SetControl(V4L2_CID_AUTOGAIN, "auto gain", 0); !s.ok()) return s;
    }
    exposure_locked_ = true;
    return Status::Ok();
  }

  bool GetControl(uint32_t id, int32_t* value) const {
    v4l2_queryctrl query;
    if (fd_ < 0 || !QueryControl(id, &query)) return false;
    v4l2_control control{id, 0};
    if (io_.Ioctl(fd_, VIDIOC_G_CTRL, &control) < 0) return false;
    *value = control.value;
    return true;
  }

  // False when the device has no such control, or has it disabled.
  bool QueryControl(uint32_t id, v4l2_queryctrl* query) const {
    *query = {};
    query->id = id;
    return io_.Ioctl(fd_, VIDIOC_QUERYCTRL, query) == 0 &&
           !(query->flags & V4L2_CTRL_FLAG_DISABLED);
  }

  Status SetControl(uint32_t id, const std::string& name, int32_t value) {
    v4l2_queryctrl query;
    if (!QueryControl(id, &query))
      return Status(StatusCode::kUnsupported, uri_.path + " has no " + name + " control");
    if (value < query.minimum || value > query.maximum) {
      return Status(StatusCode::kUnsupported,
                    name + " " + std::to_string(value) + " is outside the range " +
                        std::to_string(query.minimum) + ".." + std::to_string(query.maximum) +
                        " of " + uri_.path);
    }
    v4l2_control control{id, value};
    if (io_.Ioctl(fd_, VIDIOC_S_CTRL, &control) < 0) {
      const int error = errno;
      if (error == ERANGE || error == EINVAL || error == EACCES) {
        return Status(
            StatusCode::kUnsupported,
            uri_.path + " refuses " + name + " " + std::to_string(value) + ": " + ErrnoText(error));
      }
      return ErrnoStatus("VIDIOC_S_CTRL", error);
    }
    return Status::Ok();
  }

  Status MapBuffers() {
    v4l2_requestbuffers request{};
    request.count = buffer_count_;
    request.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    request.memory = V4L2_MEMORY_MMAP;
    if (io_.Ioctl(fd_, VIDIOC_REQBUFS, &request) < 0) return ErrnoStatus("VIDIOC_REQBUFS", errno);
    requested_ = true;
    if (request.count < 2) {
      return Status(StatusCode::kIoError, uri_.path + " granted " + std::to_string(request.count) +
                                              " buffer(s); streaming needs at least 2");
    }
    for (uint32_t index = 0; index < request.count; ++index) {
      v4l2_buffer buffer{};
      buffer.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      buffer.memory = V4L2_MEMORY_MMAP;
      buffer.index = index;
      if (io_.Ioctl(fd_, VIDIOC_QUERYBUF, &buffer) < 0)
        return ErrnoStatus("VIDIOC_QUERYBUF", errno);
      MappedBuffer mapped;
      mapped.length = buffer.length;
      mapped.address = io_.Mmap(buffer.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_,
                                static_cast<off_t>(buffer.m.offset));
      if (mapped.address == MAP_FAILED) return ErrnoStatus("mmap", errno);
      buffers_.push_back(mapped);
    }
    return Status::Ok();
  }

  Status Queue(uint32_t index) {
    v4l2_buffer buffer{};
    buffer.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    buffer.memory = V4L2_MEMORY_MMAP;
    buffer.index = index;
    if (io_.Ioctl(fd_, VIDIOC_QBUF, &buffer) < 0) return ErrnoStatus("VIDIOC_QBUF", errno);
    return Status::Ok();
  }

  // Unmaps and frees the driver's buffers; errors are of no use here (the device may be gone).
  void ReleaseBuffers() {
    for (const MappedBuffer& buffer : buffers_) io_.Munmap(buffer.address, buffer.length);
    buffers_.clear();
    if (requested_ && fd_ >= 0 && !lost_) {
      v4l2_requestbuffers request{};
      request.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      request.memory = V4L2_MEMORY_MMAP;
      io_.Ioctl(fd_, VIDIOC_REQBUFS, &request);
    }
    requested_ = false;
  }

  // Converts the dequeued buffer into *frame and hands the buffer back to the driver.
  Status Deliver(const v4l2_buffer& buffer, Frame* frame) {
    if (buffer.index >= buffers_.size()) {
      return Status(StatusCode::kIoError,
                    uri_.path + " returned unknown buffer " + std::to_string(buffer.index));
    }
    if (last_sequence_ && buffer.sequence > *last_sequence_ + 1)
      stats_.failed += buffer.sequence - *last_sequence_ - 1;
    last_sequence_ = buffer.sequence;
    Status status;
    if (buffer.flags & V4L2_BUF_FLAG_ERROR) {
      status =
          Status(StatusCode::kIncompleteFrame,
                 uri_.path + " flagged frame " + std::to_string(buffer.sequence) + " as damaged");
    } else {
      const MappedBuffer& mapped = buffers_[buffer.index];
      const size_t bytes_used =
          std::min<size_t>(buffer.bytesused ? buffer.bytesused : format_.sizeimage, mapped.length);
      PixelLayout layout = PixelLayout::kMono8;
      V4l2FourccLayout(format_.pixelformat, &layout);  // ChooseFourcc took a convertible one
      status = ConvertToImage(layout, static_cast<const uint8_t*>(mapped.address), bytes_used,
                              static_cast<int>(format_.width), static_cast<int>(format_.height),
                              format_.bytesperline, output_, &frame->image);
    }
    if (status.ok()) {
      ++stats_.completed;
      frame->sequence = buffer.sequence;
      frame->timestamp_ns = TimestampNs(buffer);
    } else if (status.code() == StatusCode::kIncompleteFrame) {
      ++stats_.failed;
    }
    // A good frame is delivered even when its buffer cannot go back; a loss shows at the next call.
    if (Status queued = Queue(buffer.index); !queued.ok() && !status.ok()) return queued;
    return status;
  }

  static int64_t TimestampNs(const v4l2_buffer& buffer) {
    if ((buffer.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC) {
      return static_cast<int64_t>(buffer.timestamp.tv_sec) * 1000000000 +
             static_cast<int64_t>(buffer.timestamp.tv_usec) * 1000;
    }
    timespec now;  // the driver's clock is unknown: stamp on arrival
    clock_gettime(CLOCK_MONOTONIC, &now);
    return static_cast<int64_t>(now.tv_sec) * 1000000000 + now.tv_nsec;
  }

  V4l2Io& io_;
  const SourceUri uri_;
  const OutputColor output_;
  const uint32_t buffer_count_;
  const std::optional<int32_t> raw_gain_;

  int fd_ = -1;
  std::string card_;
  bool requested_ = false;
  bool lost_ = false;
  v4l2_pix_format format_{};
  double exposure_us_ = std::numeric_limits<double>::quiet_NaN();
  bool exposure_locked_ = false;  // LockAutoExposure ran since the last Configure
  std::vector<MappedBuffer> buffers_;
  std::optional<uint32_t> last_sequence_;
  SourceStats stats_;
};

bool ParseInt(const std::string& text, int64_t* value) {
  try {
    size_t used = 0;
    *value = std::stoll(text, &used);
    return used == text.size();
  } catch (const std::exception&) {
    return false;
  }
}

}  // namespace

uint32_t V4l2FourccFromName(const std::string& name) {
  if (name == "RGB24") return MakeFourcc('R', 'G', 'B', '3');
  if (name == "BGR24") return MakeFourcc('B', 'G', 'R', '3');
  if (name == "MJPEG") return MakeFourcc('M', 'J', 'P', 'G');
  if (name.size() != 4) return 0;
  return MakeFourcc(name[0], name[1], name[2], name[3]);
}

bool V4l2FourccLayout(uint32_t fourcc, PixelLayout* layout) {
  for (const FourccLayout& row : kFourccLayouts) {
    if (row.fourcc == fourcc) {
      *layout = row.layout;
      return true;
    }
  }
  return false;
}

Status OpenV4l2Source(const SourceUri& uri, V4l2Io& io, std::unique_ptr<FrameSource>* source) {
  OutputColor output = OutputColor::kMono;
  int64_t buffers = 4;
  std::optional<int32_t> raw_gain;
  for (const auto& [key, value] : uri.params) {
    int64_t number = 0;
    if (key == "output" && (value == "mono" || value == "bgr")) {
      output = value == "mono" ? OutputColor::kMono : OutputColor::kBgr;
    } else if (key == "buffers" && ParseInt(value, &number) && number >= 2 && number <= 32) {
      buffers = number;
    } else if (key == "gain" && ParseInt(value, &number) && number >= INT32_MIN &&
               number <= INT32_MAX) {
      raw_gain = static_cast<int32_t>(number);
    } else {
      return Status(StatusCode::kInvalidArgument,
                    "'" + key + "=" + value + "' in '" + uri.ToString() +
                        "' is not a V4L2 parameter; use output=mono|bgr, buffers=2..32, gain=N");
    }
  }
  auto v4l2 =
      std::make_unique<V4l2Source>(io, uri, output, static_cast<uint32_t>(buffers), raw_gain);
  if (Status status = v4l2->OpenDevice(); !status.ok()) return status;
  *source = std::move(v4l2);
  return Status::Ok();
}

Status OpenV4l2Source(const SourceUri& uri, std::unique_ptr<FrameSource>* source) {
  return OpenV4l2Source(uri, SystemV4l2Io(), source);
}

Status ListV4l2Devices(V4l2Io& io, std::vector<DeviceInfo>* devices) {
  Status first_failure;
  for (const std::string& path : io.DeviceNodes()) {
    int fd = -1;
    Status status = OpenNode(io, path, &fd);
    v4l2_capability cap;
    if (status.ok()) status = QueryCaptureCapabilities(io, fd, path, &cap);
    if (status.ok()) {
      DeviceInfo device;
      device.uri = "v4l2:" + path;
      device.description = std::string(reinterpret_cast<const char*>(cap.card)) + " (" +
                           reinterpret_cast<const char*>(cap.driver) + ", " +
                           reinterpret_cast<const char*>(cap.bus_info) + ")";
      for (uint32_t fourcc : EnumerateFourccs(io, fd)) {
        device.formats.push_back(FourccName(fourcc) + " " + FrameSizesText(io, fd, fourcc) +
                                 (IsConvertibleFourcc(fourcc) ? "" : " (not supported by raycal)"));
      }
      devices->push_back(std::move(device));
    } else if (status.code() != StatusCode::kUnsupported && first_failure.ok()) {
      first_failure = status;  // metadata and output nodes are not cameras, not failures
    }
    if (fd >= 0) io.Close(fd);
  }
  return first_failure;
}

Status ListV4l2Devices(std::vector<DeviceInfo>* devices) {
  return ListV4l2Devices(SystemV4l2Io(), devices);
}

}  // namespace raycal
