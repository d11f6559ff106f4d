# Helpers shared by every folder: one library target per top-level folder, unit tests beside their
# sources registered in ctest case by case as MODULE/NAME/Suite.Case, benchmarks as plain programs
# under build/bin.

include(GoogleTest)

# raycal_add_library(NAME SOURCES ... [PUBLIC_DEPS ...] [PRIVATE_DEPS ...])
function(raycal_add_library NAME)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(${NAME} STATIC ${ARG_SOURCES})
  target_include_directories(${NAME} PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(${NAME} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
endfunction()

# raycal_add_test(MODULE NAME SOURCES ... DEPS ... [LABELS ...] [TIMEOUT seconds])
# Every gtest case is its own ctest entry MODULE/NAME/Suite.Case, run in its own process: one case
# that skips (GTEST_SKIP, ctest "Skipped") cannot hide another that fails. The cases are listed
# when ctest starts (DISCOVERY_MODE PRE_TEST), so a binary that cannot even list its cases fails
# ctest instead of vanishing from it. TIMEOUT (default 300 s) is per case, and must hold the case
# in the sanitizer build too, which runs about 10 times slower (the renderer 17). Labels: MODULE,
# and "slow" (long numeric runs, left out of the sanitizer run) or "hardware" (needs a real device
# and skips without one: the only label whose cases may skip in `./dev.sh test`, see
# cmake/check_skips.py).
function(raycal_add_test MODULE NAME)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;DEPS;LABELS" ${ARGN})
  set(target test_${MODULE}_${NAME})
  add_executable(${target} ${ARG_SOURCES})
  set_target_properties(${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
  target_link_libraries(${target} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gmock GTest::gtest_main)
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  foreach(label IN LISTS ARG_LABELS)
    if(NOT label MATCHES "^(slow|hardware)$")
      message(FATAL_ERROR "raycal_add_test(${MODULE} ${NAME}): unknown label \"${label}\" (slow or hardware)")
    endif()
  endforeach()
  # gtest_discover_tests passes PROPERTIES as one flat list, which would split the list-valued
  # LABELS and ENVIRONMENT: they are set by a script that ctest runs after the discovery, on the
  # list of the binary's cases.
  gtest_discover_tests(${target}
    TEST_PREFIX "${MODULE}/${NAME}/"
    TEST_LIST ${target}_cases
    DISCOVERY_MODE PRE_TEST
    DISCOVERY_TIMEOUT 120
    PROPERTIES TIMEOUT ${ARG_TIMEOUT})
  set(properties ${CMAKE_CURRENT_BINARY_DIR}/${target}_properties.cmake)
  set(labels ${MODULE} ${ARG_LABELS})
  string(CONCAT content
    "if(EXISTS [==[$<TARGET_FILE:${target}>]==])\n"
    "  if(NOT ${target}_cases)\n"
    "    message(FATAL_ERROR [==[$<TARGET_FILE:${target}> lists no test case]==])\n"
    "  endif()\n"
    "  set_tests_properties(\${${target}_cases} PROPERTIES\n"
    "    LABELS [==[${labels}]==]\n"
    "    ENVIRONMENT [==[RAYCAL_SOURCE_DIR=${PROJECT_SOURCE_DIR};RAYCAL_BINARY_DIR=${PROJECT_BINARY_DIR}]==])\n"
    "endif()\n")
  file(GENERATE OUTPUT ${properties} CONTENT "${content}")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${properties})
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
