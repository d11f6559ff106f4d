// The fake must refuse what the kernel refuses, or the backend's tests prove nothing.
#include "drivers/v4l2/fake_v4l2_device.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/mman.h>

#include <cerrno>
#include <cstring>

namespace raycal {
namespace {

class FakeV4l2DeviceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    fd_ = device_.Open("/dev/video0", O_RDWR | O_NONBLOCK);
    ASSERT_GE(fd_, 0);
  }

  // The errno of a call expected to fail, or 0 when it succeeded.
  int ErrnoOf(unsigned long request, void* arg) { return ErrnoOf(fd_, request, arg); }
  int ErrnoOf(int fd, unsigned long request, void* arg) {
    errno = 0;
    return device_.Ioctl(fd, request, arg) < 0 ? errno : 0;
  }

  v4l2_buffer Buffer(uint32_t index) {
    v4l2_buffer buffer{};
    buffer.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    buffer.memory = V4L2_MEMORY_MMAP;
    buffer.index = index;
    return buffer;
  }

  uint32_t RequestBuffers(uint32_t count, int fd = -1) {
    v4l2_requestbuffers request{};
    request.count = count;
    request.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    request.memory = V4L2_MEMORY_MMAP;
    EXPECT_EQ(ErrnoOf(fd < 0 ? fd_ : fd, VIDIOC_REQBUFS, &request), 0);
    return request.count;
  }

  FakeV4l2Device device_{FakeV4l2Camera{}};
  int fd_ = -1;
  int type_ = V4L2_BUF_TYPE_VIDEO_CAPTURE;
};

TEST_F(FakeV4l2DeviceTest, QueueCallsBeforeReqbufsAreRefused) {
  v4l2_buffer buffer = Buffer(0);
  EXPECT_EQ(ErrnoOf(VIDIOC_QBUF, &buffer), EINVAL);
  EXPECT_EQ(ErrnoOf(VIDIOC_QUERYBUF, &buffer), EINVAL);
  EXPECT_EQ(ErrnoOf(VIDIOC_STREAMON, &type_), EINVAL);
  EXPECT_EQ(ErrnoOf(VIDIOC_DQBUF, &buffer), EINVAL);
  EXPECT_EQ(ErrnoOf(0xdeadbeef, &buffer), ENOTTY);
}

TEST_F(FakeV4l2DeviceTest, StreamingStateMachine) {
  EXPECT_EQ(RequestBuffers(1), 2u);  // raised to the driver's minimum
  v4l2_buffer buffer = Buffer(2);
  EXPECT_EQ(ErrnoOf(VIDIOC_QBUF, &buffer), EINVAL);  // index out of range
  buffer = Buffer(0);
  ASSERT_EQ(ErrnoOf(VIDIOC_QBUF, &buffer), 0);
  EXPECT_EQ(ErrnoOf(VIDIOC_QBUF, &buffer), EINVAL);  // already queued
  ASSERT_EQ(ErrnoOf(VIDIOC_STREAMON, &type_), 0);
  // One buffer queued of the two the driver needs: start is deferred, nothing is captured.
  EXPECT_EQ(ErrnoOf(VIDIOC_DQBUF, &buffer), EAGAIN);
  buffer = Buffer(1);
  ASSERT_EQ(ErrnoOf(VIDIOC_QBUF, &buffer), 0);
  ASSERT_EQ(ErrnoOf(VIDIOC_DQBUF, &buffer), 0);
  EXPECT_EQ(buffer.index, 0u);
  EXPECT_EQ(buffer.sequence, 0u);
  EXPECT_EQ(buffer.bytesused, 640u * 480u * 2u);  // YUYV at the default size
  EXPECT_TRUE(buffer.flags & V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC);

  v4l2_format format{};
  format.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  ASSERT_EQ(ErrnoOf(VIDIOC_G_FMT, &format), 0);
  EXPECT_EQ(ErrnoOf(VIDIOC_S_FMT, &format), EBUSY);  // while streaming
  v4l2_requestbuffers request{0, V4L2_BUF_TYPE_VIDEO_CAPTURE, V4L2_MEMORY_MMAP, 0, 0, {}};
  EXPECT_EQ(ErrnoOf(VIDIOC_REQBUFS, &request), EBUSY);  // while streaming

  ASSERT_EQ(ErrnoOf(VIDIOC_STREAMOFF, &type_), 0);
  EXPECT_EQ(ErrnoOf(VIDIOC_DQBUF, &buffer), EINVAL);  // not streaming
  EXPECT_EQ(ErrnoOf(VIDIOC_S_FMT, &format), EBUSY);   // buffers still allocated
  EXPECT_EQ(RequestBuffers(0), 0u);
  EXPECT_EQ(ErrnoOf(VIDIOC_S_FMT, &format), 0);
}

TEST_F(FakeV4l2DeviceTest, MappedBuffersCannotBeFreedAndHoldTheFrame) {
  RequestBuffers(2);
  v4l2_buffer buffer = Buffer(0);
  ASSERT_EQ(ErrnoOf(VIDIOC_QUERYBUF, &buffer), 0);
  EXPECT_EQ(device_.Mmap(buffer.length, PROT_READ, MAP_PRIVATE, fd_, buffer.m.offset), MAP_FAILED);
  EXPECT_EQ(device_.Mmap(buffer.length, PROT_READ, MAP_SHARED, fd_, buffer.m.offset + 1),
            MAP_FAILED);
  void* address = device_.Mmap(buffer.length, PROT_READ, MAP_SHARED, fd_, buffer.m.offset);
  ASSERT_NE(address, MAP_FAILED);
  v4l2_requestbuffers request{0, V4L2_BUF_TYPE_VIDEO_CAPTURE, V4L2_MEMORY_MMAP, 0, 0, {}};
  EXPECT_EQ(ErrnoOf(VIDIOC_REQBUFS, &request), EBUSY);

  for (uint32_t i = 0; i < 2; ++i) {
    buffer = Buffer(i);
    ASSERT_EQ(ErrnoOf(VIDIOC_QBUF, &buffer), 0);
  }
  ASSERT_EQ(ErrnoOf(VIDIOC_STREAMON, &type_), 0);
  buffer = Buffer(0);
  ASSERT_EQ(ErrnoOf(VIDIOC_DQBUF, &buffer), 0);
  ASSERT_EQ(buffer.index, 0u);
  // What the device wrote is what the mapping shows: the mmap is real memory.
  const std::vector<uint8_t>& written = device_.LastFrameBytes();
  ASSERT_EQ(written.size(), buffer.bytesused);
  EXPECT_EQ(std::memcmp(address, written.data(), written.size()), 0);

  ASSERT_EQ(device_.Munmap(address, buffer.length), 0);
  ASSERT_EQ(ErrnoOf(VIDIOC_STREAMOFF, &type_), 0);
  EXPECT_EQ(RequestBuffers(0), 0u);
}

TEST_F(FakeV4l2DeviceTest, OnlyTheQueueOwnerMayUseIt) {
  const int other = device_.Open("/dev/video0", O_RDWR | O_NONBLOCK);
  ASSERT_GE(other, 0);
  RequestBuffers(2);
  v4l2_buffer buffer = Buffer(0);
  EXPECT_EQ(ErrnoOf(other, VIDIOC_QBUF, &buffer), EBUSY);
  v4l2_format format{};
  format.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  EXPECT_EQ(ErrnoOf(other, VIDIOC_G_FMT, &format), 0);  // querying stays allowed
  EXPECT_EQ(ErrnoOf(other, VIDIOC_S_FMT, &format), EBUSY);
  // Closing the owner releases the queue for the other file.
  ASSERT_EQ(device_.Close(fd_), 0);
  fd_ = -1;
  EXPECT_EQ(RequestBuffers(2, other), 2u);
}

TEST_F(FakeV4l2DeviceTest, TryFmtAdjustsToWhatTheDeviceOffers) {
  v4l2_format format{};
  format.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  format.fmt.pix.pixelformat = V4L2_PIX_FMT_YUYV;
  format.fmt.pix.width = 330;
  format.fmt.pix.height = 250;
  ASSERT_EQ(ErrnoOf(VIDIOC_TRY_FMT, &format), 0);
  EXPECT_EQ(format.fmt.pix.width, 320u);
  EXPECT_EQ(format.fmt.pix.height, 240u);
  EXPECT_EQ(format.fmt.pix.bytesperline, 640u);
  format.fmt.pix.pixelformat = V4L2_PIX_FMT_H264;
  ASSERT_EQ(ErrnoOf(VIDIOC_TRY_FMT, &format), 0);
  EXPECT_EQ(format.fmt.pix.pixelformat, V4L2_PIX_FMT_YUYV);
  // TRY_FMT changes nothing.
  v4l2_format current{};
  current.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  ASSERT_EQ(ErrnoOf(VIDIOC_G_FMT, &current), 0);
  EXPECT_EQ(current.fmt.pix.width, 640u);
}

TEST_F(FakeV4l2DeviceTest, ControlsHaveRangesAndUvcMenus) {
  v4l2_control control{V4L2_CID_GAIN, 300};
  EXPECT_EQ(ErrnoOf(VIDIOC_S_CTRL, &control), ERANGE);
  control = {V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_AUTO};
  EXPECT_EQ(ErrnoOf(VIDIOC_S_CTRL, &control), EINVAL);
  control = {V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL};
  EXPECT_EQ(ErrnoOf(VIDIOC_S_CTRL, &control), 0);
  EXPECT_EQ(device_.ControlValue(V4L2_CID_EXPOSURE_AUTO), V4L2_EXPOSURE_MANUAL);
  control = {V4L2_CID_FOCUS_ABSOLUTE, 1};
  EXPECT_EQ(ErrnoOf(VIDIOC_S_CTRL, &control), EINVAL);
}

TEST_F(FakeV4l2DeviceTest, AnUnpluggedDeviceAnswersEnodev) {
  RequestBuffers(2);
  device_.Unplug();
  v4l2_buffer buffer = Buffer(0);
  EXPECT_EQ(ErrnoOf(VIDIOC_QBUF, &buffer), ENODEV);
  pollfd poll_fd{fd_, POLLIN, 0};
  EXPECT_EQ(device_.Poll(&poll_fd, 1, 0), 1);
  EXPECT_TRUE(poll_fd.revents & POLLERR);
  EXPECT_LT(device_.Open("/dev/video0", O_RDWR), 0);
  EXPECT_EQ(errno, ENOENT);
  device_.Replug();
  EXPECT_GE(device_.Open("/dev/video0", O_RDWR), 0);
}

TEST(FakeV4l2Device, PollWithoutStreamingIsAnError) {
  FakeV4l2Device device{FakeV4l2Camera{}};
  const int fd = device.Open("/dev/video0", O_RDWR);
  pollfd poll_fd{fd, POLLIN, 0};
  EXPECT_EQ(device.Poll(&poll_fd, 1, 0), 1);
  EXPECT_EQ(poll_fd.revents, POLLERR);  // as vb2: nothing to wait for
}

}  // namespace
}  // namespace raycal
