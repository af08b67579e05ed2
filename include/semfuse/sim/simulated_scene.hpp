#pragma once
/// The one adapter between the runtime and the simulator: the built-in simulated scene as a
/// data::Source and the simulated perception (the simulator's error models on ground truth).
/// Nothing outside the simulator and this adapter includes a simulator header (apps aside).

#include <cstdint>
#include <filesystem>
#include <memory>

#include "semfuse/config/pipeline_config.hpp"
#include "semfuse/core/taxonomy.hpp"
#include "semfuse/core/trajectory.hpp"
#include "semfuse/data/models.hpp"
#include "semfuse/data/source.hpp"

namespace semfuse::sim {
class Simulator;
}

namespace semfuse::pipeline {

/// The simulated scene of one seed (procedural town, UAV flight, sensors).
struct SimulatedSceneOptions {
  std::uint64_t seed = 7;
  double seconds = 15.0;         ///< length of the flight
  std::filesystem::path config;  ///< simulator config YAML (empty: built-in defaults)
};

/// Owns a simulator; sources made from it must not outlive it.
class SimulatedScene {
 public:
  SimulatedScene(const SimulatedSceneOptions& options, const Taxonomy& taxonomy);
  ~SimulatedScene();
  SimulatedScene(const SimulatedScene&) = delete;
  SimulatedScene& operator=(const SimulatedScene&) = delete;

  /// Renders the scene's frames in stamp order; `render_threads` frames ahead in parallel;
  /// `seconds` > 0 stops earlier than the flight.
  [[nodiscard]] std::unique_ptr<data::Source> source(int render_threads = 1,
                                                     double seconds = 0.0) const;
  [[nodiscard]] const data::RigCalibration& calibration() const;
  [[nodiscard]] const Trajectory& trajectory() const;
  [[nodiscard]] double gt_voxel_size_m() const;
  [[nodiscard]] const sim::Simulator& simulator() const { return *simulator_; }

 private:
  std::unique_ptr<sim::Simulator> simulator_;
};

/// The simulator's error models for the modules `config` enables, with the parameters of
/// config.sim_perception_config (empty: defaults); `seed` != 0 shifts their noise.
[[nodiscard]] data::PerceptionModels make_simulated_perception(const config::PipelineConfig& config,
                                                               const Taxonomy& taxonomy,
                                                               std::uint64_t seed);

}  // namespace semfuse::pipeline
