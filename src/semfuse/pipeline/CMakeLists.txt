# The runtime: stage graph, queues, scheduling, statistics, sinks. Links the simulator only for the
# one simulator adapter (simulated.cpp).
semfuse_module(pipeline DEPS semfuse::core semfuse::data semfuse::perception semfuse::fusion
  semfuse::map semfuse::sim semfuse::io semfuse::config semfuse::eval TBB::tbb Threads::Threads
  spdlog::spdlog)
