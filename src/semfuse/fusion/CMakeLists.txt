semfuse_module(fusion DEPS semfuse::core semfuse::data TBB::tbb opencv_core)
