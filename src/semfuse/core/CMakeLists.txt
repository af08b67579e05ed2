# Vocabulary types, geometry, the voxel key, the deskew helper and the strict YAML helpers.
semfuse_module(core DEPS Eigen3::Eigen fmt::fmt yaml-cpp)
