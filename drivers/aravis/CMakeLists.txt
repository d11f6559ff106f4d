# The GigE Vision backend (aravis:) and the GigE Vision server behind `raycal serve-gige`, built
# into raycal_drivers. RAYCAL_WITH_ARAVIS=1 is public so that tools can offer serve-gige.
pkg_check_modules(ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)
target_sources(raycal_drivers PRIVATE
  aravis_source.cc
  genicam_format.cc
  gige_server.cc
  private_network.cc)
target_link_libraries(raycal_drivers PRIVATE PkgConfig::ARAVIS opencv_imgproc)
target_compile_definitions(raycal_drivers PUBLIC RAYCAL_WITH_ARAVIS=1)

raycal_add_test(drivers aravis_genicam_format SOURCES genicam_format_test.cc DEPS raycal_drivers)
raycal_add_test(drivers aravis_source SOURCES aravis_source_test.cc
  DEPS raycal_drivers opencv_imgproc TIMEOUT 120)
raycal_add_benchmark(gige SOURCES gige_benchmark.cc DEPS raycal_drivers opencv_core)
