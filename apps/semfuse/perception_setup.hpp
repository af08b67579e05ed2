#pragma once
/// The perception a pipeline config asks for, as the front-end builds it: the real networks
/// (pipeline::make_network_models) or the simulator's error models (sim::), which only the
/// front-end may make because only it may include the simulator.

#include <cstdint>

#include "semfuse/config/pipeline_config.hpp"
#include "semfuse/core/taxonomy.hpp"
#include "semfuse/data/models.hpp"

namespace semfuse::app {

/// Real networks load their manifests (InputError naming the file); simulated perception needs
/// the ground truth the simulator puts in each message (its models throw InputError otherwise).
[[nodiscard]] data::PerceptionModels make_perception_models(const config::PipelineConfig& config,
                                                            const Taxonomy& taxonomy,
                                                            std::uint64_t seed);

}  // namespace semfuse::app
