# Two executables: cloud fusion (test_cloud*.cpp, naive_cloud*.cpp) and image fusion
# (test_image*.cpp, naive_image*.cpp), so that each can be built and run on its own.
foreach(part cloud image)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_${part}*.cpp
       ${CMAKE_CURRENT_SOURCE_DIR}/naive_${part}*.cpp)
  if(sources)
    semfuse_test(test_${part}_fusion SOURCES ${sources} DEPS semfuse::fusion)
  endif()
endforeach()
