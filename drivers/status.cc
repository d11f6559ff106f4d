#include "drivers/status.h"

namespace raycal {

const char* StatusCodeName(StatusCode code) {
  switch (code) {
    case StatusCode::kOk:
      return "ok";
    case StatusCode::kTimeout:
      return "timeout";
    case StatusCode::kEndOfStream:
      return "end of stream";
    case StatusCode::kDeviceLost:
      return "device lost";
    case StatusCode::kIncompleteFrame:
      return "incomplete frame";
    case StatusCode::kInvalidArgument:
      return "invalid argument";
    case StatusCode::kNotFound:
      return "not found";
    case StatusCode::kUnsupported:
      return "unsupported";
    case StatusCode::kBusy:
      return "busy";
    case StatusCode::kIoError:
      return "i/o error";
    case StatusCode::kWrongState:
      return "wrong state";
  }
  return "unknown";
}

std::string Status::ToString() const {
  if (ok()) return "ok";
  return std::string(StatusCodeName(code_)) + ": " + message_;
}

}  // namespace raycal
