# raycal_tools: the subcommands as library functions; the `raycal` program only dispatches.
raycal_add_library(raycal_tools
  SOURCES
    command.cc
    command_table.cc
    version_command.cc
  PUBLIC_DEPS raycal_acquire raycal_calib raycal_drivers CLI11::CLI11
  PRIVATE_DEPS Ceres::ceres)
target_compile_definitions(raycal_tools PRIVATE RAYCAL_VERSION="${PROJECT_VERSION}")

add_executable(raycal raycal_main.cc)
target_link_libraries(raycal PRIVATE raycal_tools)
