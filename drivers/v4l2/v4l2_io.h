// The seam between the V4L2 backend and the kernel: the six system calls the driver makes on a
// video device node. The real implementation forwards to the C library; tests plug in a fake
// device (drivers/v4l2/fake_v4l2_device.h) that models the kernel's streaming state machine.
//
// Every call follows the system call's contract exactly: it returns what the system call returns
// (a descriptor, 0, a mapping, a count of ready descriptors) and on failure -1 (MAP_FAILED for
// Mmap) with errno set, so the driver's error handling is the same against both.
#ifndef RAYCAL_DRIVERS_V4L2_V4L2_IO_H_
#define RAYCAL_DRIVERS_V4L2_V4L2_IO_H_

#include <poll.h>
#include <sys/types.h>

#include <cstddef>
#include <string>
#include <vector>

namespace raycal {

class V4l2Io {
 public:
  virtual ~V4l2Io() = default;

  virtual int Open(const char* path, int flags) = 0;
  virtual int Close(int fd) = 0;
  virtual int Ioctl(int fd, unsigned long request, void* arg) = 0;
  virtual void* Mmap(size_t length, int prot, int flags, int fd, off_t offset) = 0;
  virtual int Munmap(void* address, size_t length) = 0;
  virtual int Poll(pollfd* fds, nfds_t count, int timeout_ms) = 0;

  // Device nodes present now ("/dev/video0", ...), sorted; the fake reports its own.
  virtual std::vector<std::string> DeviceNodes() = 0;
};

// The kernel, through the C library. Ioctl retries on EINTR. Lives for the whole program.
V4l2Io& SystemV4l2Io();

}  // namespace raycal

#endif  // RAYCAL_DRIVERS_V4L2_V4L2_IO_H_
