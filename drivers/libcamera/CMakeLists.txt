# The libcamera backend (libcamera 0.0.3 through pkg-config). The capture logic and its tests
# against the fake adapter need no camera; the manager test starts the real camera manager.
if(NOT RAYCAL_WITH_LIBCAMERA)
  return()
endif()
pkg_check_modules(LIBCAMERA REQUIRED IMPORTED_TARGET libcamera)
target_sources(raycal_drivers PRIVATE libcamera_source.cc libcamera_0_0_3.cc)
target_link_libraries(raycal_drivers PRIVATE PkgConfig::LIBCAMERA)
target_compile_definitions(raycal_drivers PRIVATE RAYCAL_WITH_LIBCAMERA=1)

add_library(raycal_fake_libcamera STATIC fake_camera_adapter.cc)
target_link_libraries(raycal_fake_libcamera PUBLIC raycal_drivers PRIVATE opencv_imgproc)

raycal_add_test(drivers libcamera_source SOURCES libcamera_source_test.cc
  DEPS raycal_fake_libcamera opencv_imgproc)
raycal_add_test(drivers libcamera_manager SOURCES libcamera_manager_test.cc DEPS raycal_drivers
  LABELS hardware)
