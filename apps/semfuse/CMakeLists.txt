# The `semfuse` command. Each subcommand lives in its own cmd_<name>.cpp and is wired in main.cpp.
file(GLOB command_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(semfuse ${command_sources})
target_link_libraries(semfuse PRIVATE semfuse::pipeline semfuse::config semfuse::io semfuse::eval semfuse::sim semfuse::data
  semfuse::perception semfuse::fusion semfuse::map semfuse::core CLI11::CLI11 spdlog::spdlog)
target_compile_definitions(semfuse PRIVATE SEMFUSE_VERSION="${PROJECT_VERSION}"
  SEMFUSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
semfuse_warnings(semfuse)
# The browser viewer: the viewer library always; its HTTP front-end when cpp-httplib was found.
target_link_libraries(semfuse PRIVATE semfuse::viewer)
if(SEMFUSE_HAVE_VIEWER)
  target_link_libraries(semfuse PRIVATE semfuse::web)
  target_compile_definitions(semfuse PRIVATE SEMFUSE_HAVE_VIEWER)
endif()
