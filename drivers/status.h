// The drivers' error policy: every call returns a Status; no driver throws, least of all on a
// capture thread. A Status carries one sentence for the user naming what is wrong and what to do.
#ifndef RAYCAL_DRIVERS_STATUS_H_
#define RAYCAL_DRIVERS_STATUS_H_

#include <string>
#include <utility>

namespace raycal {

enum class StatusCode {
  kOk,
  kTimeout,          // no frame within the timeout; the stream may still deliver later
  kEndOfStream,      // a finite source (replay without loop) has delivered its last frame
  kDeviceLost,       // the camera disappeared (unplugged, heartbeat lost, ENODEV); reopen to go on
  kIncompleteFrame,  // a frame arrived damaged (lost packets); the stream goes on
  kInvalidArgument,  // a malformed URI or an impossible configuration
  kNotFound,         // no such device or file
  kUnsupported,      // the device cannot do what was asked (format, trigger, control)
  kBusy,             // the device is used by another process
  kIoError,          // any other system error
  kWrongState,       // a call out of order (Start before Configure, NextFrame before Start)
};

const char* StatusCodeName(StatusCode code);

class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(StatusCode code, std::string message) : code_(code), message_(std::move(message)) {}
  static Status Ok() { return Status(); }

  bool ok() const { return code_ == StatusCode::kOk; }
  StatusCode code() const { return code_; }
  const std::string& message() const { return message_; }
  // "device lost: camera 127.0.0.1 stopped answering (heartbeat timeout 3000 ms)".
  std::string ToString() const;

 private:
  StatusCode code_ = StatusCode::kOk;
  std::string message_;
};

}  // namespace raycal

#endif  // RAYCAL_DRIVERS_STATUS_H_
