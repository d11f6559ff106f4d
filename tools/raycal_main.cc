// raycal: generic (one ray per pixel) camera calibration. Dispatches to the subcommands.
#include <cstring>
#include <iostream>
#include <string>

#include "tools/command.h"

namespace {

void PrintUsage(std::ostream& out) {
  out << "raycal: calibrate any camera as one 3D ray per pixel, from images of planar grids.\n\n"
      << "Usage: raycal COMMAND [OPTIONS]   (raycal COMMAND --help for a command's options)\n\n"
      << "Commands:\n";
  for (const raycal::Command& command : raycal::Commands())
    out << "  " << command.name
        << std::string(12 - std::min<size_t>(11, std::strlen(command.name)), ' ') << command.summary
        << "\n";
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    PrintUsage(std::cerr);
    return 2;
  }
  const std::string name = argv[1];
  if (name == "--help" || name == "-h" || name == "help") {
    PrintUsage(std::cout);
    return 0;
  }
  for (const raycal::Command& command : raycal::Commands())
    if (name == command.name || (name == "--version" && std::strcmp(command.name, "version") == 0))
      return command.run(argc - 1, argv + 1);
  std::cerr << "raycal: error: unknown command '" << name
            << "'. Run 'raycal --help' for the list.\n";
  return 2;
}
