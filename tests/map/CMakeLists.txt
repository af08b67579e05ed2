# Map tests; naive_map.hpp (the std::unordered_map reference and the product form of eq. 6)
# is test-support code shared with benchmarks/map.
semfuse_test(test_map
  SOURCES test_map.cpp
  DEPS semfuse::map semfuse::io)
target_include_directories(test_map PRIVATE ${PROJECT_SOURCE_DIR}/tests)
