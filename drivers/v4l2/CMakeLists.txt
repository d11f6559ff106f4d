# The V4L2 backend (its pixel formats convert through drivers/pixel_conversion.h).
if(NOT RAYCAL_WITH_V4L2)
  return()
endif()
target_sources(raycal_drivers PRIVATE v4l2_io.cc v4l2_source.cc)
target_compile_definitions(raycal_drivers PRIVATE RAYCAL_WITH_V4L2=1)

# The fake kernel device, for tests and the benchmark only.
add_library(raycal_fake_v4l2 STATIC fake_v4l2_device.cc)
target_link_libraries(raycal_fake_v4l2 PUBLIC raycal_drivers PRIVATE opencv_imgcodecs opencv_imgproc)

raycal_add_test(drivers fake_v4l2_device SOURCES fake_v4l2_device_test.cc DEPS raycal_fake_v4l2)
raycal_add_test(drivers v4l2_source SOURCES v4l2_source_test.cc
  DEPS raycal_fake_v4l2 opencv_imgcodecs opencv_imgproc)
raycal_add_test(drivers v4l2_hardware SOURCES v4l2_hardware_test.cc DEPS raycal_drivers LABELS hardware)
raycal_add_benchmark(v4l2 SOURCES v4l2_benchmark.cc DEPS raycal_fake_v4l2)
