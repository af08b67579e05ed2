# Map tests; naive_map.hpp (the std::unordered_map reference and the product form of eq. 6)
# is test-support code shared with benchmarks/map.
semfuse_test(test_map
  SOURCES test_map.cpp
  DEPS semfuse::map semfuse::io)
target_include_directories(test_map PRIVATE ${PROJECT_SOURCE_DIR}/tests)
# The map-save helper killed at random points by tests/apps/kill9_test.sh.
add_executable(map_save_loop map_save_loop.cpp)
target_link_libraries(map_save_loop PRIVATE semfuse::map semfuse::io)
semfuse_warnings(map_save_loop)
