semfuse_test(test_sim
  SOURCES test_raycast.cpp test_sensors.cpp test_sequence_io.cpp test_perception.cpp
          test_sim_config.cpp
  DEPS semfuse::sim semfuse::eval semfuse::io)
# The runtime end to end on a simulated sequence (simulator-driven, so it lives here).
semfuse_test(test_pipeline_on_sim SOURCES test_pipeline_on_sim.cpp
  DEPS semfuse::pipeline semfuse::sim semfuse::config semfuse::io semfuse::eval semfuse::core)
