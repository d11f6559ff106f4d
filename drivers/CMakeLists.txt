# raycal_drivers: the FrameSource interface and its backends, one folder each, each behind a CMake
# option. Knows nothing of boards or calibration.
raycal_add_library(raycal_drivers
  SOURCES
    frame_source.cc
    pixel_conversion.cc
    source_lifecycle.cc
    status.cc
    replay/image_folder.cc
    replay/replay_source.cc
    replay/video_file.cc
  PUBLIC_DEPS opencv_core Threads::Threads
  PRIVATE_DEPS opencv_imgcodecs opencv_imgproc opencv_videoio)

raycal_add_test(drivers pixel_conversion SOURCES pixel_conversion_test.cc
  DEPS raycal_drivers opencv_imgcodecs opencv_imgproc)
raycal_add_test(drivers image_folder SOURCES replay/image_folder_test.cc
  DEPS raycal_drivers opencv_imgcodecs)
raycal_add_test(drivers replay SOURCES replay/replay_source_test.cc
  DEPS raycal_drivers opencv_imgcodecs)
raycal_add_test(drivers video_file SOURCES replay/video_file_test.cc
  DEPS raycal_drivers opencv_videoio)

if(RAYCAL_WITH_ARAVIS)
  add_subdirectory(aravis)
endif()

# V4L2 and libcamera backends (each folder checks its RAYCAL_WITH_ option).
add_subdirectory(v4l2)
add_subdirectory(libcamera)

# One contract, every backend that runs here: replay, the fake V4L2 device, the fake libcamera
# adapter, and Aravis against its camera simulator in a private network namespace.
set(conformance_deps raycal_drivers opencv_imgcodecs)
if(RAYCAL_WITH_V4L2)
  list(APPEND conformance_deps raycal_fake_v4l2)
endif()
if(RAYCAL_WITH_LIBCAMERA)
  list(APPEND conformance_deps raycal_fake_libcamera)
endif()
raycal_add_test(drivers frame_source_conformance SOURCES frame_source_conformance_test.cc
  DEPS ${conformance_deps} TIMEOUT 180)
target_compile_definitions(test_drivers_frame_source_conformance PRIVATE
  $<$<BOOL:${RAYCAL_WITH_V4L2}>:RAYCAL_WITH_V4L2=1>
  $<$<BOOL:${RAYCAL_WITH_LIBCAMERA}>:RAYCAL_WITH_LIBCAMERA=1>)
