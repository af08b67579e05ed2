#include "perception_setup.hpp"

#include "semfuse/pipeline/models.hpp"
#include "semfuse/sim/simulated_scene.hpp"

namespace semfuse::app {

data::PerceptionModels make_perception_models(const config::PipelineConfig& cfg,
                                              const Taxonomy& taxonomy, std::uint64_t seed) {
  if (cfg.perception != config::PerceptionKind::kSimulated) {
    return pipeline::make_network_models(cfg, taxonomy);
  }
  sim::SimulatedModules modules;
  modules.lidar = cfg.modules.lidar_segmentation;
  modules.image = cfg.modules.image_segmentation;
  modules.rgb_detector = cfg.modules.rgb_detection;
  modules.thermal_detector = cfg.modules.thermal_detection;
  return sim::make_simulated_perception(cfg.sim_perception_config, modules, taxonomy, seed);
}

}  // namespace semfuse::app
