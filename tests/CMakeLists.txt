# One test executable per module folder: tests/<module>/ (each owns its CMakeLists.txt and the
# naive reference implementations its fast paths are checked against).
foreach(module core io perception fusion map sim eval pipeline app)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
