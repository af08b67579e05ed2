# The runtime: stage graph, queues, scheduling, statistics, sinks, the benchmark harness. Knows
# nothing of the simulator: front-ends hand it sources and models.
semfuse_module(pipeline DEPS semfuse::core semfuse::data semfuse::perception semfuse::fusion
  semfuse::map semfuse::io semfuse::config semfuse::eval TBB::tbb Threads::Threads
  spdlog::spdlog)
