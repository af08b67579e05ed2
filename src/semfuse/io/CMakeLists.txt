# The default taxonomy is compiled in from configs/taxonomy/uav15.yaml (the single source of
# truth), so the binary works from any folder.
file(READ ${PROJECT_SOURCE_DIR}/configs/taxonomy/uav15.yaml SEMFUSE_DEFAULT_TAXONOMY_YAML)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
  ${PROJECT_SOURCE_DIR}/configs/taxonomy/uav15.yaml)
configure_file(default_taxonomy.inc.in ${CMAKE_CURRENT_BINARY_DIR}/generated/default_taxonomy.inc @ONLY)
# io: format codecs and dataset sources; depends on core and data only.
semfuse_module(io DEPS semfuse::core semfuse::data yaml-cpp spdlog::spdlog nlohmann_json::nlohmann_json opencv_core opencv_imgproc
  opencv_imgcodecs)
target_include_directories(semfuse_io PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_compile_definitions(semfuse_io PRIVATE SEMFUSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
