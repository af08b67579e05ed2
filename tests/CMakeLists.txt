# One test executable per module folder: tests/<module>/ (each owns its CMakeLists.txt and the
# naive reference implementations its fast paths are checked against).
foreach(module core io perception fusion map sim eval pipeline viewer apps)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()

# The layering is a test: every include follows the allowed arrows (scripts/check-layering.py),
# and the check itself catches a planted violation.
add_test(NAME layering COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/scripts/check-layering.py)
add_test(NAME layering_catches_a_violation
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/layering_violation.sh ${PROJECT_SOURCE_DIR}
          ${CMAKE_CURRENT_BINARY_DIR}/layering)
set_tests_properties(layering layering_catches_a_violation PROPERTIES LABELS layering)
