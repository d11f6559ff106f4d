# raycal_drivers: the FrameSource interface and its backends, one folder each, each behind a CMake
# option. Knows nothing of boards or calibration.
raycal_add_library(raycal_drivers
  SOURCES
    frame_source.cc
    status.cc
  PUBLIC_DEPS opencv_core Threads::Threads)
