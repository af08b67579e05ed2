// The one file of the runtime that includes simulator headers (see simulated.hpp).
#include "semfuse/pipeline/simulated.hpp"

#include "semfuse/sim/config_yaml.hpp"
#include "semfuse/sim/simulated_models.hpp"
#include "semfuse/sim/simulator.hpp"
#include "semfuse/sim/simulator_source.hpp"

namespace semfuse::pipeline {

SimulatedScene::SimulatedScene(const SimulatedSceneOptions& options, const Taxonomy& taxonomy) {
  sim::SimConfig sc =
      options.config.empty() ? sim::SimConfig{} : sim::load_sim_config(options.config);
  sc.seed = options.seed;
  sc.seconds = options.seconds;
  simulator_ = std::make_unique<sim::Simulator>(sc, taxonomy);
}

SimulatedScene::~SimulatedScene() = default;

std::unique_ptr<data::Source> SimulatedScene::source(int render_threads, double seconds) const {
  sim::SimulatorSourceOptions o;
  o.render_threads = render_threads;
  o.seconds = seconds;
  return sim::make_simulator_source(*simulator_, o);
}

const data::RigCalibration& SimulatedScene::calibration() const {
  return simulator_->calibration();
}

const Trajectory& SimulatedScene::trajectory() const { return simulator_->trajectory(); }

double SimulatedScene::gt_voxel_size_m() const { return simulator_->config().gt_voxel_size_m; }

data::PerceptionModels make_simulated_perception(const config::PipelineConfig& cfg,
                                                 const Taxonomy& taxonomy, std::uint64_t seed) {
  sim::SimPerceptionConfig pc;
  if (!cfg.sim_perception_config.empty()) {
    pc = sim::load_sim_perception_config(cfg.sim_perception_config);
  }
  sim::SimulatedModules modules;
  modules.lidar = cfg.modules.lidar_segmentation;
  modules.image = cfg.modules.image_segmentation;
  modules.rgb_detector = cfg.modules.rgb_detection;
  modules.thermal_detector = cfg.modules.thermal_detection;
  return sim::make_simulated_models(pc, modules, taxonomy, seed);
}

}  // namespace semfuse::pipeline
