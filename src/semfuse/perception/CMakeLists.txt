semfuse_module(perception DEPS semfuse::core semfuse::data opencv_core opencv_imgproc opencv_dnn TBB::tbb)
