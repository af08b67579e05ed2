semfuse_test(test_sim
  SOURCES test_raycast.cpp test_sensors.cpp test_sequence_io.cpp test_perception.cpp
          test_sim_config.cpp
  DEPS semfuse::sim semfuse::eval semfuse::io)
