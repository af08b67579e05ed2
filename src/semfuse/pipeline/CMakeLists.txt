semfuse_module(pipeline DEPS semfuse::core semfuse::perception semfuse::fusion semfuse::map
  semfuse::sim semfuse::io semfuse::eval TBB::tbb Threads::Threads spdlog::spdlog)
