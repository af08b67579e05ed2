#pragma once
/// Simulated perception (the simulator's error models applied to the ground truth carried by each
/// message) behind the runtime's model interfaces. An ablation, never evidence of quality.

#include <cstdint>

#include "semfuse/core/taxonomy.hpp"
#include "semfuse/data/models.hpp"
#include "semfuse/sim/perception.hpp"

namespace semfuse::sim {

/// Which simulated models to make.
struct SimulatedModules {
  bool lidar = true;
  bool image = true;
  bool rgb_detector = true;
  bool thermal_detector = true;
};

/// The simulator's LiDAR / image / detector error models; `seed` != 0 shifts every model's noise
/// seed. The models throw InputError on messages without ground truth.
[[nodiscard]] data::PerceptionModels make_simulated_models(SimPerceptionConfig config,
                                                           const SimulatedModules& modules,
                                                           const Taxonomy& taxonomy,
                                                           std::uint64_t seed);

}  // namespace semfuse::sim
