cmake_minimum_required(VERSION 3.25)
project(raycal VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(RAYCAL_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(RAYCAL_WITH_V4L2 "Build the V4L2 capture backend" ON)
option(RAYCAL_WITH_LIBCAMERA "Build the libcamera capture backend" ON)
option(RAYCAL_WITH_ARAVIS "Build the GigE Vision (Aravis) capture backend" ON)
option(RAYCAL_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(RAYCAL_FUZZ "Build only the fuzz targets of the file parsers (fuzz/README.md)" OFF)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  set(CMAKE_C_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

if(RAYCAL_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
# -Wno-restrict: GCC 12 false positive inside std::string (GCC bug 105651).
add_compile_options(-Wall -Wextra -Wno-unused-parameter -Wno-restrict)

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Ceres 2.1 REQUIRED)
find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc imgcodecs videoio calib3d highgui features2d aruco)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(spdlog REQUIRED)
find_package(Threads REQUIRED)
# CHOLMOD (SuiteSparse, also a dependency of Ceres): the supernodal sparse Cholesky of the
# interpolant's linear fits (calib/generic_camera.cc).
find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(CHOLMOD_LIBRARY cholmod REQUIRED)
add_library(raycal_cholmod INTERFACE)
target_include_directories(raycal_cholmod SYSTEM INTERFACE ${CHOLMOD_INCLUDE_DIR})
target_link_libraries(raycal_cholmod INTERFACE ${CHOLMOD_LIBRARY})
find_package(PkgConfig REQUIRED)
find_package(GTest REQUIRED)
if(RAYCAL_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()

include(cmake/raycal.cmake)
enable_testing()

# The fuzz configuration builds its targets and their sources only.
if(RAYCAL_FUZZ)
  add_subdirectory(fuzz)
  return()
endif()

add_subdirectory(calib)
add_subdirectory(drivers)
add_subdirectory(acquire)
add_subdirectory(tools)
add_subdirectory(tests)
