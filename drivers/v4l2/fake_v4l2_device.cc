#include "drivers/v4l2/fake_v4l2_device.h"

#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <thread>

namespace raycal {
namespace {

constexpr uint32_t kMaxBuffers = 32;  // VB2_MAX_FRAME
constexpr size_t kPageSize = 4096;

int ErrnoFail(int error) {
  errno = error;
  return -1;
}

int BytesPerPixel(uint32_t fourcc) {
  switch (fourcc) {
    case V4L2_PIX_FMT_YUYV:
      return 2;
    case V4L2_PIX_FMT_RGB24:
      return 3;
    default:
      return 1;  // GREY; MJPEG reports no pitch
  }
}

// BT.601 limited range, as UVC cameras send YUYV.
uint8_t Clamp(double value) {
  return static_cast<uint8_t>(std::clamp(std::lround(value), 0L, 255L));
}

void EncodeYuyvRow(const cv::Vec3b* bgr, int width, uint8_t* out) {
  for (int x = 0; x + 1 < width; x += 2) {
    double y[2], cb = 0, cr = 0;
    for (int k = 0; k < 2; ++k) {
      const double b = bgr[x + k][0], g = bgr[x + k][1], r = bgr[x + k][2];
      y[k] = 16.0 + (65.481 * r + 128.553 * g + 24.966 * b) / 255.0;
      cb += 128.0 + (-37.797 * r - 74.203 * g + 112.0 * b) / 255.0;
      cr += 128.0 + (112.0 * r - 93.786 * g - 18.214 * b) / 255.0;
    }
    out[2 * x + 0] = Clamp(y[0]);
    out[2 * x + 1] = Clamp(cb / 2);
    out[2 * x + 2] = Clamp(y[1]);
    out[2 * x + 3] = Clamp(cr / 2);
  }
}

}  // namespace

struct FakeV4l2Device::Buffer {
  int memfd = -1;
  size_t length = 0;
  enum State { kDequeued, kQueued, kDone } state = kDequeued;
  v4l2_buffer done{};  // what DQBUF reports once done
  int mappings = 0;
};

struct FakeV4l2Device::Node {
  FakeV4l2Camera camera;
  bool present = true;
  bool poll_readable_when_gone = false;
  bool stalled = false;
  uint32_t drop_next = 0;
  bool error_next = false;
  bool truncate_next = false;

  v4l2_pix_format format{};
  uint32_t fps = 30;
  std::map<uint32_t, int32_t> controls;

  int owner = -1;  // the fd that allocated buffers
  bool streaming = false;
  bool capturing = false;  // start_streaming ran: enough buffers were queued
  std::vector<Buffer> buffers;
  std::deque<uint32_t> queued, done;
  uint32_t sequence = 0;
  uint64_t frames_captured = 0;

  std::map<uint64_t, std::vector<uint8_t>> encoded;  // frame index -> bytes, for this format
  std::vector<uint8_t> last_frame;
};

std::vector<cv::Mat> LoadFakeFrames(const std::string& folder) {
  std::vector<std::filesystem::path> files;
  std::error_code error;
  for (const auto& entry : std::filesystem::directory_iterator(folder, error)) {
    const std::string ext = entry.path().extension().string();
    if (ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".pgm")
      files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  std::vector<cv::Mat> frames;
  for (const auto& file : files) {
    cv::Mat image = cv::imread(file.string(), cv::IMREAD_UNCHANGED);
    if (!image.empty()) frames.push_back(image);
  }
  return frames;
}

FakeV4l2Device::FakeV4l2Device(FakeV4l2Camera camera)
    : FakeV4l2Device(std::vector<FakeV4l2Camera>{std::move(camera)}) {}

FakeV4l2Device::FakeV4l2Device(std::vector<FakeV4l2Camera> cameras) {
  for (FakeV4l2Camera& camera : cameras) {
    auto node = std::make_unique<Node>();
    node->camera = std::move(camera);
    nodes_.push_back(std::move(node));
    Replug(nodes_.size() - 1);
  }
}

FakeV4l2Device::~FakeV4l2Device() {
  for (auto& node : nodes_) FreeBuffers(*node);
}

void FakeV4l2Device::FreeBuffers(Node& node) {
  for (Buffer& buffer : node.buffers)
    if (buffer.memfd >= 0) ::close(buffer.memfd);  // live mappings keep their memory
  node.buffers.clear();
  node.queued.clear();
  node.done.clear();
  node.streaming = node.capturing = false;
  node.owner = -1;
}

void FakeV4l2Device::Replug(size_t index) {
  Node& node = *nodes_.at(index);
  FreeBuffers(node);
  node.present = true;
  node.poll_readable_when_gone = false;
  node.stalled = false;
  node.fps = 30;
  node.controls = {{V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_APERTURE_PRIORITY},
                   {V4L2_CID_EXPOSURE_ABSOLUTE, 166},
                   {V4L2_CID_GAIN, 64},
                   {V4L2_CID_AUTOGAIN, 1}};
  v4l2_format format{};
  format.fmt.pix.pixelformat = node.camera.formats.at(0).fourcc;
  format.fmt.pix.width = node.camera.formats[0].sizes.at(0).first;
  format.fmt.pix.height = node.camera.formats[0].sizes[0].second;
  SetFormat(node, -1, &format, true);
}

void FakeV4l2Device::Unplug(size_t index, bool poll_still_readable) {
  nodes_.at(index)->present = false;
  nodes_[index]->poll_readable_when_gone = poll_still_readable;
}
void FakeV4l2Device::Stall(bool stalled, size_t index) { nodes_.at(index)->stalled = stalled; }
void FakeV4l2Device::DropFrames(uint32_t count, size_t index) {
  nodes_.at(index)->drop_next += count;
}
void FakeV4l2Device::FlagNextFrameError(size_t index) { nodes_.at(index)->error_next = true; }
void FakeV4l2Device::TruncateNextFrame(size_t index) { nodes_.at(index)->truncate_next = true; }

void FakeV4l2Device::ChangeControl(uint32_t id, int32_t value, size_t index) {
  nodes_.at(index)->controls.at(id) = value;
}
int32_t FakeV4l2Device::ControlValue(uint32_t id, size_t index) const {
  return nodes_.at(index)->controls.at(id);
}
const std::vector<uint8_t>& FakeV4l2Device::LastFrameBytes(size_t index) const {
  return nodes_.at(index)->last_frame;
}
uint32_t FakeV4l2Device::ConfiguredFramesPerSecond(size_t index) const {
  return nodes_.at(index)->fps;
}

std::vector<std::string> FakeV4l2Device::DeviceNodes() {
  std::vector<std::string> paths;
  for (const auto& node : nodes_)
    if (node->present) paths.push_back(node->camera.path);
  return paths;
}

int FakeV4l2Device::Open(const char* path, int flags) {
  for (size_t i = 0; i < nodes_.size(); ++i) {
    if (nodes_[i]->camera.path != path || !nodes_[i]->present) continue;
    files_[next_fd_] = i;
    return next_fd_++;
  }
  return ErrnoFail(ENOENT);
}

FakeV4l2Device::Node* FakeV4l2Device::NodeOf(int fd, int* error) {
  auto file = files_.find(fd);
  if (file == files_.end()) {
    *error = EBADF;
    return nullptr;
  }
  Node* node = nodes_[file->second].get();
  if (!node->present) {
    *error = ENODEV;
    return nullptr;
  }
  return node;
}

int FakeV4l2Device::Close(int fd) {
  auto file = files_.find(fd);
  if (file == files_.end()) return ErrnoFail(EBADF);
  Node& node = *nodes_[file->second];
  files_.erase(file);
  if (node.owner == fd) FreeBuffers(node);  // vb2 releases the queue with its owner's file
  return 0;
}

int FakeV4l2Device::Ioctl(int fd, unsigned long request, void* arg) {
  int error = 0;
  Node* node = NodeOf(fd, &error);
  if (node == nullptr) return ErrnoFail(error);
  return DoIoctl(*node, fd, request, arg);
}

int FakeV4l2Device::DoIoctl(Node& node, int fd, unsigned long request, void* arg) {
  const bool other_owner = node.owner >= 0 && node.owner != fd;
  switch (request) {
    case VIDIOC_QUERYCAP: {
      auto* cap = static_cast<v4l2_capability*>(arg);
      *cap = {};
      std::snprintf(reinterpret_cast<char*>(cap->driver), sizeof(cap->driver), "fakevideo");
      std::snprintf(reinterpret_cast<char*>(cap->card), sizeof(cap->card), "%s",
                    node.camera.card.c_str());
      std::snprintf(reinterpret_cast<char*>(cap->bus_info), sizeof(cap->bus_info), "fake:%s",
                    node.camera.path.c_str());
      cap->device_caps = node.camera.capture_node ? V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING
                                                  : V4L2_CAP_META_CAPTURE | V4L2_CAP_STREAMING;
      cap->capabilities = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_META_CAPTURE | V4L2_CAP_STREAMING |
                          V4L2_CAP_DEVICE_CAPS;
      return 0;
    }
    case VIDIOC_ENUM_FMT: {
      auto* desc = static_cast<v4l2_fmtdesc*>(arg);
      if (desc->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || !node.camera.capture_node ||
          desc->index >= node.camera.formats.size())
        return ErrnoFail(EINVAL);
      desc->pixelformat = node.camera.formats[desc->index].fourcc;
      desc->flags = desc->pixelformat == V4L2_PIX_FMT_MJPEG ? V4L2_FMT_FLAG_COMPRESSED : 0;
      return 0;
    }
    case VIDIOC_ENUM_FRAMESIZES: {
      auto* size = static_cast<v4l2_frmsizeenum*>(arg);
      for (const FakeV4l2Format& format : node.camera.formats) {
        if (format.fourcc != size->pixel_format) continue;
        if (size->index >= format.sizes.size()) return ErrnoFail(EINVAL);
        size->type = V4L2_FRMSIZE_TYPE_DISCRETE;
        size->discrete.width = format.sizes[size->index].first;
        size->discrete.height = format.sizes[size->index].second;
        return 0;
      }
      return ErrnoFail(EINVAL);
    }
    case VIDIOC_G_FMT: {
      auto* format = static_cast<v4l2_format*>(arg);
      if (format->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return ErrnoFail(EINVAL);
      format->fmt.pix = node.format;
      return 0;
    }
    case VIDIOC_TRY_FMT:
      return SetFormat(node, fd, static_cast<v4l2_format*>(arg), false);
    case VIDIOC_S_FMT:
      // vb2_is_busy: the format cannot change while buffers exist, whoever owns them.
      if (!node.buffers.empty()) return ErrnoFail(EBUSY);
      return SetFormat(node, fd, static_cast<v4l2_format*>(arg), true);
    case VIDIOC_G_PARM:
    case VIDIOC_S_PARM: {
      auto* parm = static_cast<v4l2_streamparm*>(arg);
      if (parm->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return ErrnoFail(EINVAL);
      if (request == VIDIOC_S_PARM) {
        if (node.streaming) return ErrnoFail(EBUSY);
        const v4l2_fract interval = parm->parm.capture.timeperframe;
        if (interval.numerator != 0 && interval.denominator != 0)
          node.fps = std::clamp<uint32_t>(
              static_cast<uint32_t>(std::lround(double(interval.denominator) / interval.numerator)),
              1, 120);
      }
      parm->parm.capture = {};
      parm->parm.capture.capability = V4L2_CAP_TIMEPERFRAME;
      parm->parm.capture.timeperframe = {1, node.fps};
      return 0;
    }
    case VIDIOC_QUERYCTRL: {
      auto* query = static_cast<v4l2_queryctrl*>(arg);
      const uint32_t id = query->id;
      if (!node.controls.count(id)) return ErrnoFail(EINVAL);
      *query = {};
      query->id = id;
      switch (id) {
        case V4L2_CID_EXPOSURE_AUTO:
          query->type = V4L2_CTRL_TYPE_MENU, query->minimum = 0, query->maximum = 3;
          break;
        case V4L2_CID_EXPOSURE_ABSOLUTE:
          query->type = V4L2_CTRL_TYPE_INTEGER, query->minimum = 1, query->maximum = 10000;
          break;
        case V4L2_CID_GAIN:
          query->type = V4L2_CTRL_TYPE_INTEGER, query->minimum = 0, query->maximum = 255;
          break;
        default:
          query->type = V4L2_CTRL_TYPE_BOOLEAN, query->minimum = 0, query->maximum = 1;
      }
      query->step = 1;
      return 0;
    }
    case VIDIOC_G_CTRL:
    case VIDIOC_S_CTRL: {
      auto* control = static_cast<v4l2_control*>(arg);
      v4l2_queryctrl query{};
      query.id = control->id;
      if (DoIoctl(node, fd, VIDIOC_QUERYCTRL, &query) < 0) return -1;
      if (request == VIDIOC_G_CTRL) {
        control->value = node.controls[control->id];
        return 0;
      }
      if (control->value < query.minimum || control->value > query.maximum)
        return ErrnoFail(ERANGE);
      // UVC menus skip the modes the camera lacks: only manual and aperture priority here.
      if (control->id == V4L2_CID_EXPOSURE_AUTO && control->value != V4L2_EXPOSURE_MANUAL &&
          control->value != V4L2_EXPOSURE_APERTURE_PRIORITY)
        return ErrnoFail(EINVAL);
      node.controls[control->id] = control->value;
      return 0;
    }
    case VIDIOC_REQBUFS:
      if (other_owner) return ErrnoFail(EBUSY);
      return RequestBuffers(node, fd, static_cast<v4l2_requestbuffers*>(arg));
    case VIDIOC_QUERYBUF: {
      auto* buffer = static_cast<v4l2_buffer*>(arg);
      if (buffer->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || buffer->index >= node.buffers.size())
        return ErrnoFail(EINVAL);
      FillBufferInfo(node, buffer->index, buffer);
      return 0;
    }
    case VIDIOC_QBUF:
      if (other_owner) return ErrnoFail(EBUSY);
      return QueueBuffer(node, fd, static_cast<v4l2_buffer*>(arg));
    case VIDIOC_DQBUF:
      if (other_owner) return ErrnoFail(EBUSY);
      return DequeueBuffer(node, fd, static_cast<v4l2_buffer*>(arg));
    case VIDIOC_STREAMON:
    case VIDIOC_STREAMOFF: {
      if (other_owner) return ErrnoFail(EBUSY);
      if (*static_cast<int*>(arg) != V4L2_BUF_TYPE_VIDEO_CAPTURE) return ErrnoFail(EINVAL);
      if (request == VIDIOC_STREAMOFF) {
        // Returns every buffer to the application, dequeued.
        for (Buffer& buffer : node.buffers) buffer.state = Buffer::kDequeued;
        node.queued.clear();
        node.done.clear();
        node.streaming = node.capturing = false;
        return 0;
      }
      if (node.buffers.empty()) return ErrnoFail(EINVAL);
      if (!node.streaming) {
        node.streaming = true;
        node.sequence = 0;
        node.capturing = node.queued.size() >= node.camera.min_buffers;
      }
      return 0;
    }
    default:
      return ErrnoFail(ENOTTY);
  }
}

int FakeV4l2Device::SetFormat(Node& node, int fd, v4l2_format* format, bool apply) {
  if (format->type != V4L2_BUF_TYPE_VIDEO_CAPTURE && fd >= 0) return ErrnoFail(EINVAL);
  v4l2_pix_format& pix = format->fmt.pix;
  const FakeV4l2Format* chosen = &node.camera.formats[0];
  for (const FakeV4l2Format& offered : node.camera.formats)
    if (offered.fourcc == pix.pixelformat) chosen = &offered;
  // The nearest discrete size by area difference, as drivers pick.
  auto nearest = chosen->sizes[0];
  for (const auto& size : chosen->sizes) {
    auto distance = [&](const std::pair<int, int>& s) {
      return std::abs(s.first - int(pix.width)) + std::abs(s.second - int(pix.height));
    };
    if (distance(size) < distance(nearest)) nearest = size;
  }
  const uint32_t width = nearest.first, height = nearest.second;
  pix = {};
  pix.pixelformat = chosen->fourcc;
  pix.width = width;
  pix.height = height;
  pix.field = V4L2_FIELD_NONE;
  pix.colorspace = V4L2_COLORSPACE_SRGB;
  if (chosen->fourcc == V4L2_PIX_FMT_MJPEG) {
    pix.bytesperline = 0;
    pix.sizeimage = width * height * 3 + 65536;  // worst-case JPEG
  } else {
    pix.bytesperline = width * BytesPerPixel(chosen->fourcc) + node.camera.row_padding;
    pix.sizeimage = pix.bytesperline * height;
  }
  if (apply) {
    node.format = pix;
    node.encoded.clear();
  }
  return 0;
}

int FakeV4l2Device::RequestBuffers(Node& node, int fd, v4l2_requestbuffers* request) {
  if (request->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || request->memory != V4L2_MEMORY_MMAP)
    return ErrnoFail(EINVAL);
  if (node.streaming) return ErrnoFail(EBUSY);
  for (const Buffer& buffer : node.buffers)
    if (buffer.mappings > 0) return ErrnoFail(EBUSY);  // "memory in use, cannot free"
  FreeBuffers(node);
  if (request->count == 0) return 0;
  const uint32_t count = std::clamp(request->count, node.camera.min_buffers, kMaxBuffers);
  const size_t length = (node.format.sizeimage + kPageSize - 1) / kPageSize * kPageSize;
  for (uint32_t i = 0; i < count; ++i) {
    Buffer buffer;
    buffer.memfd = ::memfd_create("fake-v4l2-buffer", MFD_CLOEXEC);
    if (buffer.memfd < 0 || ::ftruncate(buffer.memfd, static_cast<off_t>(length)) < 0) {
      const int error = errno;
      if (buffer.memfd >= 0) ::close(buffer.memfd);
      FreeBuffers(node);
      return ErrnoFail(error == 0 ? ENOMEM : error);
    }
    buffer.length = length;
    node.buffers.push_back(buffer);
  }
  node.owner = fd;
  request->count = count;
  return 0;
}

void FakeV4l2Device::FillBufferInfo(const Node& node, uint32_t index, v4l2_buffer* buffer) const {
  const Buffer& b = node.buffers[index];
  if (b.state == Buffer::kDone) {
    *buffer = b.done;
  } else {
    *buffer = {};
    buffer->index = index;
    buffer->type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    buffer->memory = V4L2_MEMORY_MMAP;
  }
  buffer->length = static_cast<uint32_t>(b.length);
  buffer->m.offset = index * static_cast<uint32_t>(b.length);  // the mmap cookie
  buffer->flags |= (b.mappings ? V4L2_BUF_FLAG_MAPPED : 0) |
                   (b.state == Buffer::kQueued ? V4L2_BUF_FLAG_QUEUED : 0) |
                   (b.state == Buffer::kDone ? V4L2_BUF_FLAG_DONE : 0);
}

int FakeV4l2Device::QueueBuffer(Node& node, int fd, v4l2_buffer* buffer) {
  if (node.buffers.empty() || buffer->type != V4L2_BUF_TYPE_VIDEO_CAPTURE ||
      buffer->memory != V4L2_MEMORY_MMAP || buffer->index >= node.buffers.size())
    return ErrnoFail(EINVAL);
  Buffer& b = node.buffers[buffer->index];
  if (b.state != Buffer::kDequeued) return ErrnoFail(EINVAL);  // "buffer already queued"
  b.state = Buffer::kQueued;
  node.queued.push_back(buffer->index);
  if (node.streaming && node.queued.size() >= node.camera.min_buffers) node.capturing = true;
  FillBufferInfo(node, buffer->index, buffer);
  return 0;
}

int FakeV4l2Device::DequeueBuffer(Node& node, int fd, v4l2_buffer* buffer) {
  if (buffer->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || buffer->memory != V4L2_MEMORY_MMAP)
    return ErrnoFail(EINVAL);
  if (!node.streaming) return ErrnoFail(EINVAL);
  if (node.done.empty() && !CaptureIfPossible(node)) return ErrnoFail(EAGAIN);
  const uint32_t index = node.done.front();
  node.done.pop_front();
  FillBufferInfo(node, index, buffer);
  buffer->flags &= ~V4L2_BUF_FLAG_DONE;
  node.buffers[index].state = Buffer::kDequeued;
  return 0;
}

const std::vector<uint8_t>& FakeV4l2Device::EncodedFrame(Node& node, uint64_t frame_number) {
  const v4l2_pix_format& pix = node.format;
  const size_t count = node.camera.frames.empty() ? 64 : node.camera.frames.size();
  const uint64_t key = frame_number % count;
  auto cached = node.encoded.find(key);
  if (cached != node.encoded.end()) return cached->second;

  const cv::Size size(static_cast<int>(pix.width), static_cast<int>(pix.height));
  cv::Mat scene;
  if (node.camera.frames.empty()) {
    // A pattern that moves with the frame number, so consecutive frames differ.
    scene.create(size, CV_8UC3);
    for (int y = 0; y < size.height; ++y)
      for (int x = 0; x < size.width; ++x)
        scene.at<cv::Vec3b>(y, x) =
            cv::Vec3b(uint8_t(x + key), uint8_t(y + 2 * key), uint8_t((x ^ y) + key));
  } else {
    scene = node.camera.frames[key];
    if (scene.size() != size) cv::resize(scene, scene, size, 0, 0, cv::INTER_AREA);
  }
  cv::Mat bgr = scene, grey = scene;
  if (scene.channels() == 1)
    cv::cvtColor(scene, bgr, cv::COLOR_GRAY2BGR);
  else
    cv::cvtColor(scene, grey, cv::COLOR_BGR2GRAY);

  std::vector<uint8_t> bytes;
  if (pix.pixelformat == V4L2_PIX_FMT_MJPEG) {
    cv::imencode(".jpg", scene, bytes, {cv::IMWRITE_JPEG_QUALITY, node.camera.jpeg_quality});
  } else {
    bytes.assign(pix.sizeimage, 0xAB);  // padding bytes a converter must never show
    for (int y = 0; y < size.height; ++y) {
      uint8_t* row = bytes.data() + static_cast<size_t>(y) * pix.bytesperline;
      const cv::Vec3b* bgr_row = bgr.ptr<cv::Vec3b>(y);
      switch (pix.pixelformat) {
        case V4L2_PIX_FMT_GREY:
          std::memcpy(row, grey.ptr(y), size.width);
          break;
        case V4L2_PIX_FMT_YUYV:
          EncodeYuyvRow(bgr_row, size.width, row);
          break;
        default:  // RGB24
          for (int x = 0; x < size.width; ++x)
            for (int c = 0; c < 3; ++c) row[3 * x + c] = bgr_row[x][2 - c];
      }
    }
  }
  return node.encoded[key] = std::move(bytes);
}

bool FakeV4l2Device::CaptureIfPossible(Node& node) {
  if (!node.capturing || node.stalled || node.queued.empty()) return false;
  const uint32_t index = node.queued.front();
  node.queued.pop_front();
  Buffer& buffer = node.buffers[index];
  node.sequence += node.drop_next;
  node.drop_next = 0;

  const std::vector<uint8_t>& bytes = EncodedFrame(node, node.frames_captured++);
  size_t bytes_used = std::min(bytes.size(), buffer.length);
  if (node.truncate_next) bytes_used /= 2;
  if (::pwrite(buffer.memfd, bytes.data(), bytes_used, 0) != static_cast<ssize_t>(bytes_used))
    node.error_next = true;  // the fake's own failure shows as a damaged frame
  node.last_frame.assign(bytes.begin(), bytes.begin() + bytes_used);

  timespec now;
  clock_gettime(CLOCK_MONOTONIC, &now);
  v4l2_buffer& done = buffer.done;
  done = {};
  done.index = index;
  done.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  done.memory = V4L2_MEMORY_MMAP;
  done.bytesused = static_cast<uint32_t>(bytes_used);
  done.field = V4L2_FIELD_NONE;
  done.sequence = node.sequence++;
  done.timestamp.tv_sec = now.tv_sec;
  done.timestamp.tv_usec = now.tv_nsec / 1000;
  done.flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_TSTAMP_SRC_SOE |
               (node.error_next ? V4L2_BUF_FLAG_ERROR : 0);
  node.error_next = node.truncate_next = false;
  buffer.state = Buffer::kDone;
  node.done.push_back(index);
  return true;
}

void* FakeV4l2Device::Mmap(size_t length, int prot, int flags, int fd, off_t offset) {
  int error = 0;
  Node* node = NodeOf(fd, &error);
  if (node == nullptr) {
    errno = error;
    return MAP_FAILED;
  }
  if (!(flags & MAP_SHARED) || !(prot & PROT_READ)) {
    errno = EINVAL;
    return MAP_FAILED;
  }
  for (uint32_t index = 0; index < node->buffers.size(); ++index) {
    Buffer& buffer = node->buffers[index];
    if (static_cast<off_t>(index * buffer.length) != offset) continue;
    if (length > buffer.length) break;
    void* address = ::mmap(nullptr, length, prot, MAP_SHARED, buffer.memfd, 0);
    if (address == MAP_FAILED) return MAP_FAILED;
    ++buffer.mappings;
    mappings_[address] = {files_.at(fd), index};
    return address;
  }
  errno = EINVAL;
  return MAP_FAILED;
}

int FakeV4l2Device::Munmap(void* address, size_t length) {
  auto mapping = mappings_.find(address);
  if (mapping != mappings_.end()) {
    Node& node = *nodes_[mapping->second.first];
    if (mapping->second.second < node.buffers.size())
      --node.buffers[mapping->second.second].mappings;
    mappings_.erase(mapping);
  }
  return ::munmap(address, length);
}

int FakeV4l2Device::Poll(pollfd* fds, nfds_t count, int timeout_ms) {
  int ready = 0;
  for (nfds_t i = 0; i < count; ++i) {
    fds[i].revents = 0;
    auto file = files_.find(fds[i].fd);
    if (file == files_.end()) {
      fds[i].revents = POLLNVAL;
    } else if (Node& node = *nodes_[file->second]; !node.present) {
      fds[i].revents = node.poll_readable_when_gone ? POLLIN : POLLERR | POLLHUP;
    } else if (!node.streaming) {
      fds[i].revents = POLLERR;
    } else if (!node.done.empty() || CaptureIfPossible(node)) {
      fds[i].revents = fds[i].events & (POLLIN | POLLRDNORM);
    }
    if (fds[i].revents) ++ready;
  }
  if (ready == 0 && timeout_ms != 0) {
    std::this_thread::sleep_for(
        std::chrono::milliseconds(timeout_ms < 0 ? 1000 : std::min(timeout_ms, 1000)));
  }
  return ready;
}

}  // namespace raycal
