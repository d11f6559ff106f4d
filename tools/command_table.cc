#include "tools/command.h"

namespace raycal {

// One declaration and one table row per subcommand, in the order `raycal --help` lists them.
int RunVersion(int argc, char** argv);

namespace {

const Command kCommands[] = {
    {"version", "print the version of raycal and of the libraries it was built with", RunVersion},
};

}  // namespace

std::span<const Command> Commands() { return kCommands; }

}  // namespace raycal
