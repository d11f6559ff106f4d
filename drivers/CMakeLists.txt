# raycal_drivers: the FrameSource interface and its backends, one folder each, each behind a CMake
# option. Knows nothing of boards or calibration.
raycal_add_library(raycal_drivers
  SOURCES
    frame_source.cc
    status.cc
    replay/image_folder.cc
    replay/replay_source.cc
  PUBLIC_DEPS opencv_core Threads::Threads
  PRIVATE_DEPS opencv_imgcodecs opencv_imgproc)

raycal_add_test(drivers image_folder SOURCES replay/image_folder_test.cc
  DEPS raycal_drivers opencv_imgcodecs)
raycal_add_test(drivers replay SOURCES replay/replay_source_test.cc
  DEPS raycal_drivers opencv_imgcodecs)

if(RAYCAL_WITH_ARAVIS)
  add_subdirectory(aravis)
endif()

# V4L2 and libcamera backends (each folder checks its RAYCAL_WITH_ option).
add_subdirectory(v4l2)
add_subdirectory(libcamera)
