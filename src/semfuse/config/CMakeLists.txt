# YAML → config structs: the pipeline config (with each stage's own Config struct) and the model
# manifests. Sees the stages' config headers only.
semfuse_module(config DEPS semfuse::core semfuse::data semfuse::io yaml-cpp)
target_compile_definitions(semfuse_config PRIVATE SEMFUSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
