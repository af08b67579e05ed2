semfuse_test(test_eval SOURCES test_confusion.cpp test_label_flip.cpp test_timing_report.cpp
  test_kitti.cpp test_nuscenes_boxes.cpp DEPS semfuse::eval semfuse::io semfuse::core)
