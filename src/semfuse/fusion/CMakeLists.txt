semfuse_module(fusion DEPS semfuse::core TBB::tbb opencv_core)
