#pragma once
/// The real networks a pipeline config names (perception:: behind the data:: model interfaces).
/// Simulated perception is made by the front-end that owns a simulator
/// (sim::make_simulated_perception); the runtime never includes a simulator header.

#include "semfuse/config/pipeline_config.hpp"
#include "semfuse/core/taxonomy.hpp"
#include "semfuse/data/models.hpp"

namespace semfuse::pipeline {

/// The real networks of config.models (manifests under models/, files under the models root).
[[nodiscard]] data::PerceptionModels make_network_models(const config::PipelineConfig& config,
                                                         const Taxonomy& taxonomy);

}  // namespace semfuse::pipeline
