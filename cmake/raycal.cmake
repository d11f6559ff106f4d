# Helpers shared by every folder: one library target per top-level folder, unit tests beside their
# sources registered in ctest as MODULE/NAME, benchmarks as plain programs under build/bin.

# raycal_add_library(NAME SOURCES ... [PUBLIC_DEPS ...] [PRIVATE_DEPS ...])
function(raycal_add_library NAME)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(${NAME} STATIC ${ARG_SOURCES})
  target_include_directories(${NAME} PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(${NAME} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
endfunction()

# raycal_add_test(MODULE NAME SOURCES ... DEPS ... [LABELS ...] [TIMEOUT seconds])
# A test skips (ctest "Skipped") by printing gtest's "[  SKIPPED ]" or by exiting 77.
function(raycal_add_test MODULE NAME)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;DEPS;LABELS" ${ARGN})
  set(target test_${MODULE}_${NAME})
  add_executable(${target} ${ARG_SOURCES})
  set_target_properties(${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
  target_link_libraries(${target} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gmock GTest::gtest_main)
  add_test(NAME ${MODULE}/${NAME} COMMAND ${target})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  set_tests_properties(${MODULE}/${NAME} PROPERTIES
    SKIP_RETURN_CODE 77
    SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]"
    TIMEOUT ${ARG_TIMEOUT}
    LABELS "${MODULE};${ARG_LABELS}"
    ENVIRONMENT "RAYCAL_SOURCE_DIR=${PROJECT_SOURCE_DIR};RAYCAL_BINARY_DIR=${PROJECT_BINARY_DIR}")
endfunction()

# raycal_add_benchmark(NAME SOURCES ... DEPS ...)
function(raycal_add_benchmark NAME)
  if(NOT RAYCAL_BUILD_BENCHMARKS)
    return()
  endif()
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(bench_${NAME} ${ARG_SOURCES})
  target_link_libraries(bench_${NAME} PRIVATE ${ARG_DEPS} benchmark::benchmark)
endfunction()
