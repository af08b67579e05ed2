# Fuzz targets: one fuzz_<name>.cpp per reader / parser, each defining LLVMFuzzerTestOneInput.
#  - SEMFUSE_FUZZ=ON (preset `fuzz`, clang): libFuzzer executables fuzz_<name> with ASan and
#    UBSan (scripts/fuzz.sh builds and runs them).
#  - always (any compiler, with the tests): replay_<name>, the same entry point driven by
#    replay_main.cpp over fuzz/regress/<name>/ (inputs that crashed once) and fuzz/seeds/<name>/,
#    registered as ctest fuzz_regress_<name> with label fuzz-regress.
file(GLOB fuzz_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_*.cpp)
set(fuzz_deps semfuse::io semfuse::config semfuse::map semfuse::sim semfuse::core)

if(SEMFUSE_BUILD_TESTS)
  add_library(semfuse_fuzz_replay_main OBJECT replay_main.cpp)
  semfuse_warnings(semfuse_fuzz_replay_main)
endif()

foreach(src ${fuzz_sources})
  get_filename_component(stem ${src} NAME_WE)   # fuzz_<name>
  string(REGEX REPLACE "^fuzz_" "" name ${stem})
  if(SEMFUSE_FUZZ)
    add_executable(${stem} ${src})
    target_link_libraries(${stem} PRIVATE ${fuzz_deps})
    target_include_directories(${stem} PRIVATE ${PROJECT_SOURCE_DIR}/src)
    target_link_options(${stem} PRIVATE -fsanitize=fuzzer)
    semfuse_warnings(${stem})
  endif()
  if(SEMFUSE_BUILD_TESTS)
    add_executable(replay_${name} ${src} $<TARGET_OBJECTS:semfuse_fuzz_replay_main>)
    target_link_libraries(replay_${name} PRIVATE ${fuzz_deps})
    target_include_directories(replay_${name} PRIVATE ${PROJECT_SOURCE_DIR}/src)
    semfuse_warnings(replay_${name})
    add_test(NAME fuzz_regress_${name}
      COMMAND replay_${name} ${CMAKE_CURRENT_SOURCE_DIR}/regress/${name}
              ${CMAKE_CURRENT_SOURCE_DIR}/seeds/${name})
    set_tests_properties(fuzz_regress_${name} PROPERTIES LABELS fuzz-regress TIMEOUT 120)
  endif()
endforeach()
