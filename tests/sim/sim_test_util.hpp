#pragma once
// Shared helpers of the simulator tests: a small, fast configuration.

#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/sim/simulator.hpp"

namespace semfuse::sim::test {

/// 2 s, default town and LiDAR, cameras at a quarter of their size (fast, same geometry).
inline SimConfig small_config(std::uint64_t seed = 7) {
  SimConfig c;
  c.seed = seed;
  c.seconds = 2.0;
  for (CameraSimConfig& cam : c.cameras) {
    cam.width /= 4;
    cam.height /= 4;
  }
  return c;
}

}  // namespace semfuse::sim::test
