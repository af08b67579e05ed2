semfuse_test(test_pipeline SOURCES test_queue.cpp test_config.cpp test_pipeline.cpp test_kitti_fusion.cpp
  test_monitor.cpp test_bench.cpp
  DEPS semfuse::pipeline semfuse::config semfuse::io semfuse::eval semfuse::core)
