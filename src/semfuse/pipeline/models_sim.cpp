#include "semfuse/pipeline/models_sim.hpp"
#include "semfuse/core/error.hpp"

namespace semfuse::pipeline {

PerceptionModels make_simulated_models(const io::PipelineConfig&, const Taxonomy&, std::uint64_t) {
  fail<InputError>("simulated perception is not available in this build (sim module missing)");
}

}  // namespace semfuse::pipeline
