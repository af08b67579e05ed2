# Helpers shared by every target of the project.

# Warnings are set per target (never directory-wide).
function(semfuse_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic)
  if(SEMFUSE_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

# semfuse_module(<name> [DEPS <targets...>])
# One library target per folder of src/semfuse/: semfuse_<name> with alias semfuse::<name>.
# Sources are the folder's .cpp files (the folder is the unit of ownership, so adding a file
# needs no edit here). A folder without sources yet is an INTERFACE library.
function(semfuse_module name)
  cmake_parse_arguments(ARG "" "" "DEPS" ${ARGN})
  file(GLOB_RECURSE sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
  set(target semfuse_${name})
  if(sources)
    add_library(${target} STATIC ${sources})
    # Public headers: include/semfuse/<module>/. Private headers and SIMD kernels stay beside the
    # sources (src/semfuse/<module>/{detail,simd}/) and are visible to the module itself only.
    target_include_directories(${target} PUBLIC ${PROJECT_SOURCE_DIR}/include
                                         PRIVATE ${PROJECT_SOURCE_DIR}/src)
    target_link_libraries(${target} PUBLIC ${ARG_DEPS})
    semfuse_warnings(${target})
  else()
    add_library(${target} INTERFACE)
    target_include_directories(${target} INTERFACE ${PROJECT_SOURCE_DIR}/include)
    target_link_libraries(${target} INTERFACE ${ARG_DEPS})
  endif()
  add_library(semfuse::${name} ALIAS ${target})
endfunction()

# semfuse_test(<name> SOURCES... DEPS... [LABEL l]) : a GoogleTest executable registered with
# CTest, labelled with its name (or LABEL).
function(semfuse_test name)
  cmake_parse_arguments(ARG "" "LABEL" "SOURCES;DEPS" ${ARGN})
  if(NOT ARG_LABEL)
    set(ARG_LABEL ${name})
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main GTest::gmock)
  # Tests check private kernels against their scalar references, so they see src/ too.
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_compile_definitions(${name} PRIVATE
    SEMFUSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    SEMFUSE_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
  semfuse_warnings(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${ARG_LABEL})
endfunction()

# semfuse_benchmark(<name> SOURCES... DEPS...) : a Google Benchmark executable.
function(semfuse_benchmark name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} benchmark::benchmark)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_compile_definitions(${name} PRIVATE SEMFUSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  semfuse_warnings(${name})
endfunction()
