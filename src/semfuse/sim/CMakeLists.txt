# Simulator: procedural town, Embree ray casting, sensor and perception simulation; a producer of
# the data model (core, data).
semfuse_module(sim DEPS semfuse::core semfuse::data embree TBB::tbb opencv_core)
