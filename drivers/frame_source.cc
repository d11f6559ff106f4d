#include "drivers/frame_source.h"

#include <sstream>

namespace raycal {
namespace {

struct Backend {
  const char* scheme;
  const char* cmake_option;  // where the backend is switched off
  Status (*open)(const SourceUri& uri, std::unique_ptr<FrameSource>* source);
  // Cameras present now; nullptr for backends without enumeration (replay).
  Status (*list)(std::vector<DeviceInfo>* devices);
};

// The registry of backends. Each backend adds one line here, inside its CMake option's #if.
const Backend kBackends[] = {
    {"", "", nullptr, nullptr},  // placeholder so the array is never empty
};

}  // namespace

Status SourceUri::Parse(const std::string& uri, SourceUri* parsed) {
  const size_t colon = uri.find(':');
  if (colon == std::string::npos || colon == 0) {
    return Status(StatusCode::kInvalidArgument,
                  "source '" + uri +
                      "' is not a URI: expected replay:PATH, v4l2:/dev/videoN, "
                      "libcamera:CAMERA_ID or aravis:ADDRESS_OR_DEVICE_ID");
  }
  SourceUri result;
  result.scheme = uri.substr(0, colon);
  std::string rest = uri.substr(colon + 1);
  const size_t question = rest.find('?');
  result.path = rest.substr(0, question);
  if (question != std::string::npos) {
    std::istringstream query(rest.substr(question + 1));
    std::string pair;
    while (std::getline(query, pair, '&')) {
      if (pair.empty()) continue;
      const size_t eq = pair.find('=');
      if (eq == std::string::npos || eq == 0) {
        return Status(StatusCode::kInvalidArgument,
                      "source '" + uri + "': query item '" + pair + "' is not key=value");
      }
      result.params[pair.substr(0, eq)] = pair.substr(eq + 1);
    }
  }
  if (result.path.empty()) {
    return Status(StatusCode::kInvalidArgument, "source '" + uri + "' names no device or path");
  }
  *parsed = std::move(result);
  return Status::Ok();
}

std::string SourceUri::ToString() const {
  std::string uri = scheme + ":" + path;
  char sep = '?';
  for (const auto& [key, value] : params) {
    uri += sep + key + "=" + value;
    sep = '&';
  }
  return uri;
}

Status OpenFrameSource(const std::string& uri, std::unique_ptr<FrameSource>* source) {
  SourceUri parsed;
  if (Status status = SourceUri::Parse(uri, &parsed); !status.ok()) return status;
  for (const Backend& backend : kBackends) {
    if (parsed.scheme != backend.scheme) continue;
    if (backend.open == nullptr) {
      return Status(StatusCode::kUnsupported, "the " + parsed.scheme +
                                                  " backend is not built in; configure with -D" +
                                                  backend.cmake_option + "=ON");
    }
    return backend.open(parsed, source);
  }
  return Status(StatusCode::kInvalidArgument,
                "unknown source scheme '" + parsed.scheme + "' in '" + uri +
                    "': use replay:, v4l2:, libcamera: or aravis:");
}

std::vector<DeviceInfo> ListDevices(std::vector<std::string>* warnings) {
  std::vector<DeviceInfo> devices;
  for (const Backend& backend : kBackends) {
    if (backend.list == nullptr) continue;
    if (Status status = backend.list(&devices); !status.ok())
      warnings->push_back(std::string(backend.scheme) + ": " + status.ToString());
  }
  return devices;
}

}  // namespace raycal
