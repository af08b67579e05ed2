semfuse_module(sim DEPS semfuse::core embree TBB::tbb)
