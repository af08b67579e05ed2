<?xml version="1.0"?>
<package format="2">
  <name>semfuse</name>
  <version>0.1.0</version>
  <description>
    Real-time multi-modal semantic fusion (LiDAR, RGB-D, thermal) as a ROS 1 node: semantic
    point clouds, fused images and a semantic voxel map. Built by the semfuse CMake project
    (SEMFUSE_ROS), not by catkin; see docs/ros.md.
  </description>
  <maintainer email="semfuse@example.org">semfuse developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>cmake</buildtool_depend>
  <depend>roscpp</depend>
  <depend>rosbag</depend>
  <depend>tf2_ros</depend>
  <depend>sensor_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>visualization_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>cv_bridge</depend>
  <exec_depend>rviz</exec_depend>

  <export>
    <build_type>cmake</build_type>
  </export>
</package>
