// A fake V4L2 capture device for tests and benchmarks: it answers the V4l2Io seam the way the
// kernel's videobuf2 core and a UVC-like driver do, so the V4L2 backend runs unchanged against it.
//
// What it models: one capture node per camera; formats GREY, YUYV, RGB3 and MJPG at discrete
// sizes (TRY_FMT/S_FMT adjust to the nearest, as drivers do); S_PARM frame interval; controls
// exposure auto (manual and aperture priority only, as UVC), exposure absolute, gain, autogain;
// the vb2 queue: REQBUFS (raised to the minimum, capped at 32; count 0 frees, refused with EBUSY
// while a buffer is mapped or streaming), QUERYBUF, mmap of real memory (one memfd per buffer),
// QBUF, DQBUF (EAGAIN when nothing is done, the node being non-blocking), STREAMON/STREAMOFF, and
// poll (POLLERR when not streaming, as vb2). A frame is captured into the oldest queued buffer
// when the consumer asks (poll or DQBUF), stamped with CLOCK_MONOTONIC; capture starts once
// `min_buffers` are queued, as vb2 defers start_streaming. The first fd to REQBUFS owns the queue;
// other fds get EBUSY for queue calls and for S_FMT while buffers exist.
//
// Refused like the kernel: QUERYBUF/QBUF before REQBUFS, a bad index, QBUF of a queued buffer
// (EINVAL); STREAMON without buffers (EINVAL); DQBUF when not streaming (EINVAL); S_FMT with
// buffers allocated (EBUSY); mmap not MAP_SHARED or of an unknown offset (EINVAL); unknown ioctls
// (ENOTTY). After Unplug() every call answers ENODEV and poll POLLERR|POLLHUP, like a removed UVC
// camera; open answers ENOENT until Replug().
//
// Frames replay `frames` in a loop (BGR or grey images, resized to the negotiated size when they
// differ), or a generated test pattern. Not thread-safe: one thread drives it, like the backend.
#ifndef RAYCAL_DRIVERS_V4L2_FAKE_V4L2_DEVICE_H_
#define RAYCAL_DRIVERS_V4L2_FAKE_V4L2_DEVICE_H_

#include <linux/videodev2.h>

#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "drivers/v4l2/v4l2_io.h"

namespace raycal {

struct FakeV4l2Format {
  uint32_t fourcc;                         // V4L2_PIX_FMT_GREY, _YUYV, _RGB24 or _MJPEG
  std::vector<std::pair<int, int>> sizes;  // discrete width x height, pixels
};

struct FakeV4l2Camera {
  std::string path = "/dev/video0";
  std::string card = "raycal fake camera";
  std::vector<FakeV4l2Format> formats = {
      {V4L2_PIX_FMT_YUYV, {{640, 480}, {320, 240}}},
      {V4L2_PIX_FMT_GREY, {{640, 480}}},
      {V4L2_PIX_FMT_RGB24, {{640, 480}}},
      {V4L2_PIX_FMT_MJPEG, {{640, 480}}},
  };
  std::vector<cv::Mat> frames;  // replayed in a loop; empty: a moving test pattern
  uint32_t min_buffers = 2;     // vb2 min_buffers_needed
  uint32_t row_padding = 0;     // bytes added to every row's pitch beyond the pixels
  int jpeg_quality = 95;
  bool capture_node = true;  // false: a metadata node (QUERYCAP without VIDEO_CAPTURE)
};

// Loads every PNG/JPEG/PGM image of `folder` in name order; empty when there are none.
std::vector<cv::Mat> LoadFakeFrames(const std::string& folder);

class FakeV4l2Device : public V4l2Io {
 public:
  explicit FakeV4l2Device(std::vector<FakeV4l2Camera> cameras);
  explicit FakeV4l2Device(FakeV4l2Camera camera);
  ~FakeV4l2Device() override;

  int Open(const char* path, int flags) override;
  int Close(int fd) override;
  int Ioctl(int fd, unsigned long request, void* arg) override;
  void* Mmap(size_t length, int prot, int flags, int fd, off_t offset) override;
  int Munmap(void* address, size_t length) override;
  // Without a frame to hand out, sleeps the timeout (at most 1 s) and answers 0.
  int Poll(pollfd* fds, nfds_t count, int timeout_ms) override;
  std::vector<std::string> DeviceNodes() override;

  // Faults, applied to camera `index`.
  // The camera disappears now. With `poll_still_readable`, poll keeps reporting a frame so that
  // the removal shows at DQBUF (ENODEV), the race a real removal can take.
  void Unplug(size_t index = 0, bool poll_still_readable = false);
  void Replug(size_t index = 0);               // back, with fresh state, as a reconnected camera
  void Stall(bool stalled, size_t index = 0);  // no frames while stalled
  void DropFrames(uint32_t count, size_t index = 0);  // the next `count` sequence numbers are lost
  void FlagNextFrameError(size_t index = 0);          // the next buffer has V4L2_BUF_FLAG_ERROR
  void TruncateNextFrame(size_t index = 0);           // the next buffer holds half its bytes
  // A control changed by the camera itself, as an automatic exposure moves its exposure time.
  void ChangeControl(uint32_t id, int32_t value, size_t index = 0);

  // Inspection for tests.
  int32_t ControlValue(uint32_t id, size_t index = 0) const;
  const std::vector<uint8_t>& LastFrameBytes(size_t index = 0) const;  // as written to the buffer
  uint32_t ConfiguredFramesPerSecond(size_t index = 0) const;
  int OpenFileCount() const { return static_cast<int>(files_.size()); }
  int MappedBufferCount() const { return static_cast<int>(mappings_.size()); }

 private:
  struct Buffer;
  struct Node;

  Node* NodeOf(int fd, int* error);
  int DoIoctl(Node& node, int fd, unsigned long request, void* arg);
  int SetFormat(Node& node, int fd, v4l2_format* format, bool apply);
  int RequestBuffers(Node& node, int fd, v4l2_requestbuffers* request);
  int QueueBuffer(Node& node, int fd, v4l2_buffer* buffer);
  int DequeueBuffer(Node& node, int fd, v4l2_buffer* buffer);
  void FillBufferInfo(const Node& node, uint32_t index, v4l2_buffer* buffer) const;
  bool CaptureIfPossible(Node& node);
  const std::vector<uint8_t>& EncodedFrame(Node& node, uint64_t frame_number);
  void FreeBuffers(Node& node);

  std::vector<std::unique_ptr<Node>> nodes_;
  std::map<int, size_t> files_;                            // fd -> node index
  std::map<void*, std::pair<size_t, uint32_t>> mappings_;  // address -> node, buffer
  int next_fd_ = 1000;
};

}  // namespace raycal

#endif  // RAYCAL_DRIVERS_V4L2_FAKE_V4L2_DEVICE_H_
