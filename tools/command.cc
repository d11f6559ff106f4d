#include "tools/command.h"

#include <iostream>

namespace raycal {

std::unique_ptr<CLI::App> MakeApp(const std::string& name, const std::string& description) {
  auto app = std::make_unique<CLI::App>(description, "raycal " + name);
  app->get_formatter()->column_width(34);
  return app;
}

int ParseCommandLine(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    std::cout << app.help();
    return 0;
  } catch (const CLI::ParseError& e) {
    std::cerr << app.get_name() << ": error: " << e.what() << "\n"
              << "Run '" << app.get_name() << " --help' for the options.\n";
    return 2;
  }
  return -1;
}

int Fail(const std::string& command, const std::string& message) {
  std::cerr << "raycal " << command << ": error: " << message << "\n";
  return 1;
}

}  // namespace raycal
