// The `raycal` program's subcommands. Each is a library function `int RunX(int argc, char** argv)`
// (argv[0] is the subcommand's name) so that tests can call it; raycal_main.cc only dispatches.
//
// Adding a subcommand: write tools/X_command.cc with RunX, parse its options with CLI11 through
// MakeApp() so it has --help, add it to kCommands in command_table.cc and to tools/CMakeLists.txt.
#ifndef RAYCAL_TOOLS_COMMAND_H_
#define RAYCAL_TOOLS_COMMAND_H_

#include <CLI/CLI.hpp>
#include <memory>
#include <span>
#include <string>

namespace raycal {

struct Command {
  const char* name;
  const char* summary;  // one line for `raycal --help`
  int (*run)(int argc, char** argv);
};

std::span<const Command> Commands();

// A CLI11 app for subcommand `name`, with the project's --help format.
std::unique_ptr<CLI::App> MakeApp(const std::string& name, const std::string& description);

// Parses argv with `app`. Returns -1 when the command should go on, otherwise the exit code
// (0 after --help, 2 after a usage error, which is printed to stderr).
int ParseCommandLine(CLI::App& app, int argc, char** argv);

// Prints "raycal NAME: error: MESSAGE" to stderr and returns the exit code 1.
int Fail(const std::string& command, const std::string& message);

}  // namespace raycal

#endif  // RAYCAL_TOOLS_COMMAND_H_
