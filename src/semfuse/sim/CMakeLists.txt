# Simulator: procedural town, Embree ray casting, sensor and perception simulation.
semfuse_module(sim DEPS semfuse::core embree TBB::tbb opencv_core)
