#pragma once
/// The built-in simulated scene as a data::Source, and the simulated perception (the
/// simulator's error models on ground truth) built from a perception-config file. Front-ends
/// (apps/) hand both to the runtime; the runtime itself never includes a simulator header.

#include <cstdint>
#include <filesystem>
#include <memory>

#include "semfuse/core/taxonomy.hpp"
#include "semfuse/core/trajectory.hpp"
#include "semfuse/data/models.hpp"
#include "semfuse/data/source.hpp"
#include "semfuse/sim/simulated_models.hpp"

namespace semfuse::sim {

class Simulator;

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
  [[nodiscard]] const Simulator& simulator() const { return *simulator_; }

 private:
  std::unique_ptr<Simulator> simulator_;
};

/// The simulator's error models for `modules`, with the parameters of the YAML file
/// `perception_config` (empty: defaults); `seed` != 0 shifts their noise.
[[nodiscard]] data::PerceptionModels make_simulated_perception(
    const std::filesystem::path& perception_config, const SimulatedModules& modules,
    const Taxonomy& taxonomy, std::uint64_t seed);

}  // namespace semfuse::sim
