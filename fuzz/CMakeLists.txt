# The fuzz configuration (fuzz/README.md): only the fuzz targets of the parsers a user feeds files
# to, and the sources they need, under AddressSanitizer and UndefinedBehaviorSanitizer. Configured
# from the top level with -DRAYCAL_FUZZ=ON, which adds this folder and nothing else.
#
# Engine: clang's libFuzzer when the compiler is clang and links -fsanitize=fuzzer (Debian:
# clang-14 and libclang-rt-14-dev); otherwise fuzz/driver.cc, a coverage-guided mutation driver,
# with GCC's -fsanitize-coverage=trace-pc on the parser sources.
include(CheckCXXSourceCompiles)

set(RAYCAL_FUZZ_SANITIZERS -fsanitize=address,undefined -fno-sanitize-recover=undefined
    -fno-omit-frame-pointer -g)

set(CMAKE_REQUIRED_FLAGS "-fsanitize=fuzzer")
check_cxx_source_compiles("
  #include <cstddef>
  #include <cstdint>
  extern \"C\" int LLVMFuzzerTestOneInput(const uint8_t*, size_t) { return 0; }"
  RAYCAL_HAVE_LIBFUZZER)
unset(CMAKE_REQUIRED_FLAGS)
if(RAYCAL_HAVE_LIBFUZZER)
  message(STATUS "raycal fuzz targets: libFuzzer")
  set(RAYCAL_FUZZ_COVERAGE -fsanitize=fuzzer-no-link)
else()
  message(STATUS "raycal fuzz targets: fuzz/driver.cc (no libFuzzer: needs clang and libclang-rt-dev)")
  set(RAYCAL_FUZZ_COVERAGE -fsanitize-coverage=trace-pc)
endif()

# The parsers and what they call, instrumented for coverage.
add_library(raycal_fuzz_parsers STATIC
  ${PROJECT_SOURCE_DIR}/calib/atomic_file.cc
  ${PROJECT_SOURCE_DIR}/calib/board.cc
  ${PROJECT_SOURCE_DIR}/calib/generic_camera.cc
  ${PROJECT_SOURCE_DIR}/calib/json_input.cc
  ${PROJECT_SOURCE_DIR}/calib/model_io.cc
  ${PROJECT_SOURCE_DIR}/calib/parametric_camera.cc
  ${PROJECT_SOURCE_DIR}/calib/uncertainty.cc
  ${PROJECT_SOURCE_DIR}/acquire/captured_set.cc
  ${PROJECT_SOURCE_DIR}/acquire/corners_vnl.cc
  ${PROJECT_SOURCE_DIR}/acquire/detection_corrections.cc
  ${PROJECT_SOURCE_DIR}/drivers/replay/image_folder.cc
  ${PROJECT_SOURCE_DIR}/drivers/status.cc)
target_include_directories(raycal_fuzz_parsers PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_options(raycal_fuzz_parsers PRIVATE ${RAYCAL_FUZZ_SANITIZERS} ${RAYCAL_FUZZ_COVERAGE})
target_link_libraries(raycal_fuzz_parsers PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json
  raycal_cholmod opencv_core opencv_imgcodecs opencv_imgproc)

if(NOT RAYCAL_HAVE_LIBFUZZER)
  add_library(raycal_fuzz_driver STATIC driver.cc)
  target_compile_options(raycal_fuzz_driver PRIVATE ${RAYCAL_FUZZ_SANITIZERS})
endif()

# run.sh reads which engine the targets were built with.
if(RAYCAL_HAVE_LIBFUZZER)
  file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/engine "libfuzzer\n")
else()
  file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/engine "driver\n")
endif()

add_custom_target(raycal_fuzz)
foreach(name session_json corners_vnl model corrections board_spec image_folder)
  add_executable(fuzz_${name} fuzz_${name}.cc)
  target_compile_options(fuzz_${name} PRIVATE ${RAYCAL_FUZZ_SANITIZERS} ${RAYCAL_FUZZ_COVERAGE})
  target_link_libraries(fuzz_${name} PRIVATE raycal_fuzz_parsers)
  if(RAYCAL_HAVE_LIBFUZZER)
    target_link_options(fuzz_${name} PRIVATE ${RAYCAL_FUZZ_SANITIZERS} -fsanitize=fuzzer)
  else()
    target_link_libraries(fuzz_${name} PRIVATE raycal_fuzz_driver)
    target_link_options(fuzz_${name} PRIVATE ${RAYCAL_FUZZ_SANITIZERS})
  endif()
  add_dependencies(raycal_fuzz fuzz_${name})
endforeach()
