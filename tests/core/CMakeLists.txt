semfuse_test(test_core
  SOURCES test_pose.cpp test_trajectory.cpp test_camera.cpp test_probabilities.cpp
          test_lidar_model.cpp test_scan_poses.cpp test_allocator.cpp
  DEPS semfuse::core opencv_core opencv_calib3d)
