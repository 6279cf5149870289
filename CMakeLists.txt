cmake_minimum_required(VERSION 3.22)
project(reefmesh VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(REEFMESH_BUILD_TESTS "Build the GoogleTest suite" ON)
option(REEFMESH_BUILD_BENCHMARKS "Build the Google Benchmark binaries" ON)

# Bit-exact MATLAB CLAHE needs IEEE double arithmetic in source order: no FMA contraction.
add_compile_options(-Wall -Wextra -Wpedantic -ffp-contract=off)

find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc imgcodecs videoio features2d calib3d flann)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(CGAL REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 REQUIRED)
find_package(spdlog REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Ceres REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(FFMPEG REQUIRED IMPORTED_TARGET
  libavformat libavcodec libavutil libswscale libswresample)

configure_file(src/util/version.h.in ${CMAKE_BINARY_DIR}/generated/reefmesh/version.h @ONLY)

add_subdirectory(src)
add_subdirectory(pipeline)

if(REEFMESH_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(REEFMESH_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(benchmarks)
endif()
