# Tests of the ROS front-end (ctest -L ros), registered only when ROS is built.
# Unit tests: message conversions, the reorder buffer, the frame assembler (no master needed).
add_executable(ros_unit_tests conversions_test.cpp message_buffer_test.cpp
  frame_assembler_test.cpp ${PROJECT_SOURCE_DIR}/ros/src/message_buffer.cpp
  ${PROJECT_SOURCE_DIR}/ros/src/frame_assembler.cpp)
target_link_libraries(ros_unit_tests PRIVATE semfuse_ros_bridge GTest::gtest GTest::gtest_main)
semfuse_warnings(ros_unit_tests)
gtest_discover_tests(ros_unit_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ros)

# The semantic clouds a node published (recorded in a bag) against the offline run's clouds.
add_executable(semfuse-ros-check check_clouds.cpp)
target_link_libraries(semfuse-ros-check PRIVATE semfuse_ros_bridge semfuse::io CLI11::CLI11)
semfuse_warnings(semfuse-ros-check)

# The node on a private master with a simulated bag (ros/tests/node_integration.sh).
add_test(NAME ros_node_integration
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/node_integration.sh ${CMAKE_BINARY_DIR}
          ${CMAKE_CURRENT_BINARY_DIR}/integration)
set_tests_properties(ros_node_integration PROPERTIES LABELS ros TIMEOUT 480)

# Odometry input, the tf error, the launch file and the RViz config (ros/tests/node_trajectory.sh).
add_test(NAME ros_node_trajectory
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/node_trajectory.sh ${CMAKE_BINARY_DIR}
          ${CMAKE_CURRENT_BINARY_DIR}/trajectory)
# Label wall-clock: it replays a bag in real time against the launched node and RViz and
# checks what arrives when; the sanitizer runs (scripts/sanitizers.sh) leave it out.
set_tests_properties(ros_node_trajectory PROPERTIES LABELS "ros;wall-clock" TIMEOUT 480)

# semfuse export-bag on the KITTI object samples and a SemanticKITTI scan (../shared/data).
add_test(NAME ros_export_kitti
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/export_kitti.sh $<TARGET_FILE:semfuse>
          ${CMAKE_CURRENT_BINARY_DIR}/export_kitti)
set_tests_properties(ros_export_kitti PROPERTIES LABELS ros SKIP_RETURN_CODE 77 TIMEOUT 300)
