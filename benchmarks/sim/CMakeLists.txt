semfuse_benchmark(bench_sim SOURCES bench_sim.cpp DEPS semfuse::sim semfuse::io)
