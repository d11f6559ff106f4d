#include "drivers/frame_source.h"

#include <cmath>
#include <cstdio>
#include <sstream>

#include "drivers/replay/replay_source.h"
#if RAYCAL_WITH_ARAVIS
#include "drivers/aravis/aravis_source.h"
#endif
#if RAYCAL_WITH_V4L2
#include "drivers/v4l2/v4l2_source.h"
#endif
#if RAYCAL_WITH_LIBCAMERA
#include "drivers/libcamera/libcamera_source.h"
#endif

namespace raycal {
namespace {

struct Backend {
  const char* scheme;
  const char* cmake_option;  // where the backend is switched off
  Status (*open)(const SourceUri& uri, std::unique_ptr<FrameSource>* source);
  // Cameras present now; nullptr for backends without enumeration (replay).
  Status (*list)(std::vector<DeviceInfo>* devices);
  // True when `list` only looks at this machine; false (the default, so a row that forgets it
  // stays safe) when it sends network packets, and runs only with network_discovery.
  bool lists_locally = false;
};

// The registry of backends. Each backend adds one line here, inside its CMake option's #if.
// Replay is always built: tests and CI run on it.
const Backend kBackends[] = {
    {"replay", "", OpenReplaySource, nullptr},
#if RAYCAL_WITH_ARAVIS
    {"aravis", "RAYCAL_WITH_ARAVIS", OpenAravisSource, ListAravisDevices},
#else
    {"aravis", "RAYCAL_WITH_ARAVIS", nullptr, nullptr},
#endif
#if RAYCAL_WITH_V4L2
    {"v4l2", "RAYCAL_WITH_V4L2", OpenV4l2Source, ListV4l2Devices, true},
#else
    {"v4l2", "RAYCAL_WITH_V4L2", nullptr, nullptr, true},
#endif
#if RAYCAL_WITH_LIBCAMERA
    {"libcamera", "RAYCAL_WITH_LIBCAMERA", OpenLibcameraSource, ListLibcameraDevices, true},
#else
    {"libcamera", "RAYCAL_WITH_LIBCAMERA", nullptr, nullptr, true},
#endif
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
  return Status(StatusCode::kInvalidArgument, "unknown source scheme '" + parsed.scheme + "' in '" +
                                                  uri +
                                                  "': use replay:, v4l2:, libcamera: or aravis:");
}

namespace {

std::string RangeText(const char* name, const ControlRange& range, bool lockable) {
  std::string line = name;
  if (!range.available) return line + (range.has_auto ? " auto only" : " -");
  char text[96];
  if (std::isnan(range.min) || std::isnan(range.max))
    std::snprintf(text, sizeof text, " (range not reported)");
  else
    std::snprintf(text, sizeof text, " %g..%g", range.min, range.max);
  line += text;
  if (range.has_auto) line += lockable ? " (auto, lock)" : " (auto)";
  return line;
}

}  // namespace

std::vector<std::string> SourceControls::Lines() const {
  std::vector<std::string> lines;
  for (const std::string& format : formats) lines.push_back("format " + format);
  if (max_region_width > 0 && max_region_height > 0)
    lines.push_back("region up to " + std::to_string(max_region_width) + "x" +
                    std::to_string(max_region_height) + " (centred)");
  lines.push_back(RangeText("fps", frames_per_second, false));
  lines.push_back(RangeText("exposure_us", exposure_us, auto_exposure_lock));
  lines.push_back(RangeText("gain_db", gain_db, auto_exposure_lock));
  std::string trigger = "trigger";
  if (software_trigger) trigger += " software";
  for (const std::string& line : trigger_lines) trigger += " " + line;
  lines.push_back(trigger == "trigger" ? "trigger - (free-running)" : trigger);
  return lines;
}

std::vector<DeviceInfo> ListDevices(std::vector<std::string>* warnings,
                                    const ListDevicesOptions& options,
                                    std::vector<BackendSearch>* searches) {
  std::vector<DeviceInfo> devices;
  for (const Backend& backend : kBackends) {
    // Backends left out of the build have no lister either, but are reported as such.
    if (backend.list == nullptr && backend.open != nullptr) continue;
    BackendSearch search{backend.scheme, false, ""};
    if (backend.list == nullptr) {
      search.why_not =
          std::string("not built in (configure with -D") + backend.cmake_option + "=ON)";
    } else if (!backend.lists_locally && !options.network_discovery) {
      search.why_not = "its discovery sends packets on the network; not requested";
    } else {
      search.searched = true;
      if (Status status = backend.list(&devices); !status.ok())
        warnings->push_back(std::string(backend.scheme) + ": " + status.ToString());
    }
    if (searches != nullptr) searches->push_back(std::move(search));
  }
  return devices;
}

}  // namespace raycal
