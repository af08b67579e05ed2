# Google Benchmarks, one folder per module (benchmarks/<module>/CMakeLists.txt).
foreach(module map fusion sim perception pipeline)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
