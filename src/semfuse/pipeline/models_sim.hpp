#pragma once
/// Simulated perception for the runtime (the simulator's error models on ground truth).

#include "semfuse/pipeline/models.hpp"

namespace semfuse::pipeline {

/// The simulator's LiDAR / image / detector error models, applied to the ground truth carried by
/// each message. Throws InputError when the simulator does not provide them.
[[nodiscard]] PerceptionModels make_simulated_models(const io::PipelineConfig& config,
                                                     const Taxonomy& taxonomy, std::uint64_t seed);

}  // namespace semfuse::pipeline
