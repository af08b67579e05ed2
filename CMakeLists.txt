cmake_minimum_required(VERSION 3.25)
project(semfuse VERSION 0.1.0 LANGUAGES CXX)

# C++20 everywhere; the build type is left to the presets / the user.
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# Executables (the `semfuse` command, tests, benchmarks) land directly in build/<preset>/.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

option(SEMFUSE_WERROR "Treat warnings as errors (CI sets this)" OFF)
option(SEMFUSE_BUILD_TESTS "Build the unit tests" ON)
option(SEMFUSE_BUILD_BENCHMARKS "Build the Google Benchmarks" ON)
option(SEMFUSE_FUZZ "Build the libFuzzer targets in fuzz/ (clang; preset fuzz)" OFF)
# The ROS 1 front-end (ros/): AUTO builds it when the ROS CMake configs are found.
set(SEMFUSE_ROS AUTO CACHE STRING "Build the ROS 1 node and bag tools in ros/ (AUTO, ON, OFF)")
set_property(CACHE SEMFUSE_ROS PROPERTY STRINGS AUTO ON OFF)
set(SEMFUSE_VIEWER AUTO CACHE STRING "Browser viewer (needs cpp-httplib): AUTO, ON or OFF")
set_property(CACHE SEMFUSE_VIEWER PROPERTY STRINGS AUTO ON OFF)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(SemfuseModule)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(fmt REQUIRED)
find_package(spdlog REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs dnn)
find_package(CLI11 REQUIRED)
find_package(TBB REQUIRED)
find_package(embree 3 REQUIRED)
find_package(absl REQUIRED)
find_package(nlohmann_json 3 REQUIRED)  # nuScenes tables (io)
find_package(Threads REQUIRED)

add_subdirectory(src/semfuse)
add_subdirectory(web)
add_subdirectory(apps/semfuse)

if(SEMFUSE_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_subdirectory(tests)
endif()
if(SEMFUSE_BUILD_TESTS OR SEMFUSE_FUZZ)
  add_subdirectory(fuzz)
endif()

if(SEMFUSE_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(benchmarks)
endif()

# Last, and in its own directory: the ROS CMake files (catkin) set variables and targets that must
# not reach the library targets above.
if(NOT SEMFUSE_ROS STREQUAL "OFF")
  add_subdirectory(ros)
endif()
