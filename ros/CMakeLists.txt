# The ROS 1 front-end: semfuse_node (live topics and bags) and semfuse-export-bag (sequence /
# KITTI / SemanticKITTI → rosbag). A consumer of the library like apps/semfuse: it converts
# messages into data::* and publishes what the runtime's sinks receive (docs/ros.md).
#
# Debian 12's ROS 1 is found through its CMake configs (variables, no imported targets). Finding
# tf2 runs catkin's all.cmake, which sets BUILD_SHARED_LIBS, enable_testing and more: that is why
# every ROS find_package lives in this directory, added last by the top-level CMakeLists.txt.

# catkin's python.cmake runs the first python3 on PATH unless told otherwise; a non-Debian one
# cannot import catkin_pkg and fails the configure.
if(NOT DEFINED PYTHON_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(PYTHON_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python for the ROS CMake files")
endif()
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python for the ROS CMake files")
endif()

# A cheap probe first, so that AUTO without ROS costs one status line and nothing else.
find_package(roscpp CONFIG QUIET)
if(NOT roscpp_FOUND)
  if(SEMFUSE_ROS STREQUAL "ON")
    message(FATAL_ERROR "SEMFUSE_ROS=ON but ROS 1 (roscpp) was not found: install the ROS "
                        "packages (scripts/install-deps.sh) or configure with -DSEMFUSE_ROS=AUTO")
  endif()
  message(STATUS "ROS 1 node: off (no roscpp CMake config; scripts/install-deps.sh installs ROS)")
  return()
endif()

# catkin leaves BUILD_SHARED_LIBS=ON in the cache, where a later configure would hand it to every
# add_library of the project: remember whether the user set it and restore that afterwards.
if(DEFINED CACHE{BUILD_SHARED_LIBS})
  set(semfuse_user_shared_libs ON)
endif()
set(semfuse_ros_packages roscpp rosbag rosbag_storage tf2 tf2_ros tf2_msgs std_msgs
  geometry_msgs sensor_msgs nav_msgs visualization_msgs diagnostic_msgs cv_bridge)
set(SEMFUSE_ROS_INCLUDE_DIRS "")
set(SEMFUSE_ROS_LIBRARIES "")
foreach(pkg IN LISTS semfuse_ros_packages)
  find_package(${pkg} REQUIRED CONFIG)
  list(APPEND SEMFUSE_ROS_INCLUDE_DIRS ${${pkg}_INCLUDE_DIRS})
  list(APPEND SEMFUSE_ROS_LIBRARIES ${${pkg}_LIBRARIES})
endforeach()
list(REMOVE_DUPLICATES SEMFUSE_ROS_INCLUDE_DIRS)
list(REMOVE_DUPLICATES SEMFUSE_ROS_LIBRARIES)
if(NOT semfuse_user_shared_libs)
  unset(BUILD_SHARED_LIBS CACHE)
endif()
message(STATUS "ROS 1 node: on (roscpp ${roscpp_VERSION}; targets semfuse_node, semfuse-export-bag)")

# ROS 1's generated message headers use std::allocator<void>::rebind, which C++20 removed from
# libstdc++ (the ROS libraries themselves are C++17). The ROS targets see a copy of the
# compiler's own bits/allocator.h that keeps those C++17 members: the same declarations C++17
# code gets, so the layout and the ABI are the libstdc++ ones. Nothing else sees it.
set(SEMFUSE_ROS_COMPAT_DIR ${CMAKE_CURRENT_BINARY_DIR}/cxx20-compat)
find_file(SEMFUSE_LIBSTDCXX_ALLOCATOR bits/allocator.h
  PATHS ${CMAKE_CXX_IMPLICIT_INCLUDE_DIRECTORIES} NO_DEFAULT_PATH)
if(SEMFUSE_LIBSTDCXX_ALLOCATOR)
  file(READ ${SEMFUSE_LIBSTDCXX_ALLOCATOR} allocator_h)
  string(REPLACE "#if __cplusplus <= 201703L" "#if 1 // semfuse ros/: C++17 members kept"
    allocator_h_compat "${allocator_h}")
  if(allocator_h_compat STREQUAL allocator_h)
    message(FATAL_ERROR "ROS 1 node: ${SEMFUSE_LIBSTDCXX_ALLOCATOR} has no C++17-only block to "
                        "keep; configure with -DSEMFUSE_ROS=OFF")
  endif()
  # Written only when it changes, so that a reconfigure rebuilds nothing.
  file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/allocator.h.new "${allocator_h_compat}")
  configure_file(${CMAKE_CURRENT_BINARY_DIR}/allocator.h.new
    ${SEMFUSE_ROS_COMPAT_DIR}/bits/allocator.h COPYONLY)
endif()

# Message conversions (PointCloud2, Image, CameraInfo, tf) shared by the node and the bag tools.
add_library(semfuse_ros_bridge STATIC src/conversions.cpp src/bag_export.cpp)
target_include_directories(semfuse_ros_bridge BEFORE PUBLIC ${SEMFUSE_ROS_COMPAT_DIR})
target_include_directories(semfuse_ros_bridge PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
# ROS headers are system headers: their warnings are not ours to fix.
target_include_directories(semfuse_ros_bridge SYSTEM PUBLIC ${SEMFUSE_ROS_INCLUDE_DIRS})
target_link_libraries(semfuse_ros_bridge PUBLIC semfuse::io semfuse::data semfuse::core
  ${SEMFUSE_ROS_LIBRARIES})
semfuse_warnings(semfuse_ros_bridge)

# `semfuse export-bag` runs this from its own directory (the `semfuse` command links no ROS).
add_executable(semfuse-export-bag src/export_bag_main.cpp)
target_link_libraries(semfuse-export-bag PRIVATE semfuse_ros_bridge semfuse::io CLI11::CLI11
  spdlog::spdlog)
semfuse_warnings(semfuse-export-bag)

# The node. It makes simulated perception (for simulated bags) as the CLI does, so it compiles
# the CLI's perception set-up instead of repeating it.
add_executable(semfuse_node src/node_main.cpp src/node.cpp src/ros_sink.cpp
  src/message_buffer.cpp src/frame_assembler.cpp src/node_params.cpp ${PROJECT_SOURCE_DIR}/apps/semfuse/perception_setup.cpp)
target_include_directories(semfuse_node PRIVATE ${PROJECT_SOURCE_DIR}/apps/semfuse)
target_link_libraries(semfuse_node PRIVATE semfuse_ros_bridge semfuse::pipeline semfuse::config
  semfuse::sim semfuse::io spdlog::spdlog)
semfuse_warnings(semfuse_node)

# roslaunch finds a package through ROS_PACKAGE_PATH and its executables anywhere under the
# package folder: build/<preset>/ros-package/semfuse holds package.xml, launch/, rviz/ and the
# node (links into the source and build trees), see docs/ros.md.
set(SEMFUSE_ROS_PACKAGE_DIR ${CMAKE_BINARY_DIR}/ros-package/semfuse)
file(MAKE_DIRECTORY ${SEMFUSE_ROS_PACKAGE_DIR})
foreach(item package.xml launch rviz)
  file(CREATE_LINK ${CMAKE_CURRENT_SOURCE_DIR}/${item} ${SEMFUSE_ROS_PACKAGE_DIR}/${item} SYMBOLIC)
endforeach()
file(CREATE_LINK ${CMAKE_BINARY_DIR}/semfuse_node ${SEMFUSE_ROS_PACKAGE_DIR}/semfuse_node SYMBOLIC)

if(SEMFUSE_BUILD_TESTS)
  add_subdirectory(tests)
endif()
