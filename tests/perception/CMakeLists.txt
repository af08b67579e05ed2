semfuse_test(test_perception
  SOURCES test_detector_post.cpp test_detector_decode.cpp test_bilinear_resize.cpp test_range_projection.cpp test_segmenters.cpp
          test_model_manifest.cpp test_real_models.cpp test_mininet.cpp test_espnet.cpp
  DEPS semfuse::perception semfuse::config semfuse::io)
