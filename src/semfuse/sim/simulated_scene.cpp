#include "semfuse/sim/simulated_scene.hpp"

#include "semfuse/sim/config_yaml.hpp"
#include "semfuse/sim/simulator.hpp"
#include "semfuse/sim/simulator_source.hpp"

namespace semfuse::sim {

SimulatedScene::SimulatedScene(const SimulatedSceneOptions& options, const Taxonomy& taxonomy) {
  SimConfig sc = options.config.empty() ? SimConfig{} : load_sim_config(options.config);
  sc.seed = options.seed;
  sc.seconds = options.seconds;
  simulator_ = std::make_unique<Simulator>(sc, taxonomy);
}

SimulatedScene::~SimulatedScene() = default;

std::unique_ptr<data::Source> SimulatedScene::source(int render_threads, double seconds) const {
  SimulatorSourceOptions o;
  o.render_threads = render_threads;
  o.seconds = seconds;
  return make_simulator_source(*simulator_, o);
}

const data::RigCalibration& SimulatedScene::calibration() const {
  return simulator_->calibration();
}

const Trajectory& SimulatedScene::trajectory() const { return simulator_->trajectory(); }

double SimulatedScene::gt_voxel_size_m() const { return simulator_->config().gt_voxel_size_m; }

data::PerceptionModels make_simulated_perception(const std::filesystem::path& perception_config,
                                                 const SimulatedModules& modules,
                                                 const Taxonomy& taxonomy, std::uint64_t seed) {
  SimPerceptionConfig pc;
  if (!perception_config.empty()) pc = load_sim_perception_config(perception_config);
  return make_simulated_models(pc, modules, taxonomy, seed);
}

}  // namespace semfuse::sim
