#include <cstdlib>
#include <iostream>

#include "drivers/frame_source.h"
#include "tools/command.h"

namespace raycal {

int RunDevices(int argc, char** argv) {
  auto app = MakeApp("devices",
                     "Lists the cameras of every capture backend built in, with the source URI to "
                     "pass to 'raycal capture --source' and their pixel formats and sizes. Sends "
                     "nothing on the network unless --gige is given.");
  bool gige = false;
  app->add_flag("--gige", gige,
                "also run GigE Vision discovery, which BROADCASTS discovery packets on every "
                "network interface; use it only on a camera network you may probe");
  if (int code = ParseCommandLine(*app, argc, argv); code >= 0) return code;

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
