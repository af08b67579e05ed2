semfuse_module(perception DEPS semfuse::core opencv_core opencv_imgproc opencv_dnn TBB::tbb)
