#include <cstdlib>
#include <iostream>
#include <memory>

#include "drivers/frame_source.h"
#include "tools/command.h"

namespace raycal {
namespace {

// Opens `uri` and prints what `raycal capture` can set on it, with the device's ranges. False with
// the reason in *error when it cannot be opened (busy, gone).
bool PrintControls(const std::string& uri, std::string* error) {
  std::unique_ptr<FrameSource> source;
  if (Status status = OpenFrameSource(uri, &source); !status.ok()) {
    *error = status.ToString();
    return false;
  }
  std::cout << "    controls:\n";
  for (const std::string& line : source->Controls().Lines()) std::cout << "      " << line << "\n";
  return true;
}

}  // namespace

int RunDevices(int argc, char** argv) {
  auto app = MakeApp("devices",
                     "Lists the cameras of every capture backend built in, with the source URI to "
                     "pass to 'raycal capture --source', their pixel formats and sizes, and the "
                     "controls 'raycal capture' can set (frame rate, exposure in us, gain in dB, "
                     "automatic exposure and its lock, triggers) with their ranges. Sends nothing "
                     "on the network unless --gige is given.");
  bool gige = false;
  std::string only;
  app->add_flag("--gige", gige,
                "also run GigE Vision discovery, which BROADCASTS discovery packets on every "
                "network interface; use it only on a camera network you may probe");
  app->add_option("--source", only,
                  "list only this camera, opened by its URI (e.g. aravis:192.168.1.20, which "
                  "sends packets to that address only)");
  if (int code = ParseCommandLine(*app, argc, argv); code >= 0) return code;

  std::string error;
  if (!only.empty()) {
    std::cout << only << "\n";
    if (!PrintControls(only, &error)) return Fail("devices", "cannot open " + only + ": " + error);
    return 0;
  }

  ListDevicesOptions options;
  options.network_discovery = gige;
  // The Aravis lister has its own guard against accidental broadcasts; --gige is the consent.
  if (gige) ::setenv("RAYCAL_GIGE_DISCOVERY", "1", /*overwrite=*/1);
  std::vector<std::string> warnings;
  std::vector<BackendSearch> searches;
  const std::vector<DeviceInfo> devices = ListDevices(&warnings, options, &searches);
  for (const std::string& warning : warnings)
    std::cerr << "raycal devices: warning: " << warning << "\n";

  for (const DeviceInfo& device : devices) {
    std::cout << device.uri << "  " << device.description << "\n";
    for (const std::string& format : device.formats) std::cout << "    " << format << "\n";
    if (!PrintControls(device.uri, &error))
      std::cout << "    controls: cannot open it to read them (" << error << ")\n";
  }
  std::string searched, not_searched;
  for (const BackendSearch& search : searches) {
    if (search.searched) {
      searched += (searched.empty() ? "" : ", ") + search.scheme;
    } else {
      std::string why = search.why_not;
      if (search.scheme == "aravis" && why.find("network") != std::string::npos)
        why += "; pass --gige";
      not_searched += (not_searched.empty() ? "" : "; ") + search.scheme + " (" + why + ")";
    }
  }
  // Which backends were looked at matters most when nothing was found, so it goes to stdout then.
  std::ostream& summary = devices.empty() ? std::cout : std::cerr;
  if (devices.empty()) summary << "No cameras found.\n";
  summary << "Searched: " << (searched.empty() ? "no backend" : searched) << ".\n";
  if (!not_searched.empty()) summary << "Not searched: " << not_searched << ".\n";
  return 0;
}

}  // namespace raycal
