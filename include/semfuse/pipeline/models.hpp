#pragma once
/// The perception models a pipeline config asks for: the real networks of the manifests
/// (perception::) or the simulator's error models (through the simulator adapter).

#include <cstdint>

#include "semfuse/config/pipeline_config.hpp"
#include "semfuse/core/taxonomy.hpp"
#include "semfuse/data/models.hpp"

namespace semfuse::pipeline {

/// Builds the models the config asks for. Simulated perception needs the ground truth of the
/// data (InputError otherwise); real models load their manifests (InputError naming the file).
[[nodiscard]] data::PerceptionModels make_perception_models(const config::PipelineConfig& config,
                                                            const Taxonomy& taxonomy,
                                                            std::uint64_t seed);

/// The real networks of config.models (manifests under models/, files under the models root).
[[nodiscard]] data::PerceptionModels make_network_models(const config::PipelineConfig& config,
                                                         const Taxonomy& taxonomy);

}  // namespace semfuse::pipeline
