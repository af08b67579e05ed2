semfuse_module(eval DEPS semfuse::core semfuse::data semfuse::io opencv_core opencv_imgproc opencv_imgcodecs)
