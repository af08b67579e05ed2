semfuse_benchmark(bench_perception SOURCES bench_perception.cpp
  DEPS semfuse::perception semfuse::config semfuse::io)
target_compile_definitions(bench_perception PRIVATE
  SEMFUSE_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
