foreach(part cloud image)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench_${part}_fusion.cpp)
    file(GLOB naive CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tests/fusion/naive_${part}*.cpp)
    semfuse_benchmark(bench_${part}_fusion SOURCES bench_${part}_fusion.cpp ${naive}
      DEPS semfuse::fusion)
    target_include_directories(bench_${part}_fusion PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  endif()
endforeach()
