<!-- semfuse_node with the same YAML config as `semfuse run`. With a bag exported by
     `semfuse export-bag` (docs/ros.md): roslaunch semfuse semfuse.launch calibration:=$PWD/seq
     config:=$PWD/configs/default.yaml, then rosbag play with the clock option (use_sim_time).
     Topic names follow ros/src/topics.hpp; remap them for your drivers below. -->
<launch>
  <arg name="config" default="" doc="pipeline YAML (configs/default.yaml documents it); empty: configs/default.yaml for simulator data, else configs/real-networks.yaml"/>
  <arg name="calibration" doc="the data folder the bag came from, or a rig.yaml (docs/own-data.md)"/>
  <arg name="perception" default="" doc="simulated | models; empty: as the config says"/>
  <arg name="models_root" default="" doc="folder with the model files (perception models)"/>
  <arg name="lidar_topic" default="/lidar/points"/>
  <arg name="odom_topic" default="" doc="nav_msgs/Odometry; empty: tf world_frame → base_frame"/>
  <arg name="world_frame" default="odom"/>
  <arg name="base_frame" default="base_link"/>
  <arg name="map_rate_hz" default="1.0"/>
  <arg name="publish_probabilities" default="false"/>
  <arg name="use_sim_time" default="true" doc="true when a bag is played with its clock (rosbag play, clock option)"/>
  <arg name="rviz" default="false"/>

  <param name="/use_sim_time" value="$(arg use_sim_time)"/>
  <node pkg="semfuse" type="semfuse_node" name="semfuse" output="screen" required="true">
    <param name="config" value="$(arg config)"/>
    <param name="calibration" value="$(arg calibration)"/>
    <param name="perception" value="$(arg perception)"/>
    <param name="models_root" value="$(arg models_root)"/>
    <param name="lidar_topic" value="$(arg lidar_topic)"/>
    <param name="odom_topic" value="$(arg odom_topic)"/>
    <param name="world_frame" value="$(arg world_frame)"/>
    <param name="base_frame" value="$(arg base_frame)"/>
    <param name="map_rate_hz" value="$(arg map_rate_hz)"/>
    <param name="publish_probabilities" value="$(arg publish_probabilities)"/>
  </node>
  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz" args="-d $(find semfuse)/rviz/semfuse.rviz"/>
</launch>
