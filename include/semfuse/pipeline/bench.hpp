#pragma once
/// The `semfuse bench` harness (the paper's Table II analogue): for each module combination and
/// thread count the sustained output rate and CPU load of the runtime over pre-recorded
/// messages (so producing them is not timed) with the perception users run (the default
/// configuration's networks, or the simulated perception as an ablation), and per perception
/// model the ms per call.

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "semfuse/config/pipeline_config.hpp"
#include "semfuse/core/taxonomy.hpp"
#include "semfuse/core/trajectory.hpp"
#include "semfuse/data/models.hpp"
#include "semfuse/data/source.hpp"
#include "semfuse/io/json_writer.hpp"

namespace semfuse::pipeline {

/// Makes the perception a config asks for (the front-end's factory: it may own a simulator):
/// the networks of `config.models`, or the simulated perception.
using ModelFactory = std::function<data::PerceptionModels(const config::PipelineConfig&)>;

/// Messages recorded once and replayed from memory for every run.
struct BenchScene {
  std::shared_ptr<const std::vector<data::SourceMessage>> messages;
  std::shared_ptr<const data::RigCalibration> calibration;
  Trajectory trajectory;
  std::uint64_t seed = 0;
  double seconds = 0.0;    ///< length of the recorded data
  double prepare_s = 0.0;  ///< time it took to produce the messages (reported, not timed)
};

struct BenchOptions {
  std::vector<std::string> combinations = {"lidar", "lidar,cloud,map",
                                           "image,detect,thermal,imagefusion",
                                           "image,detect,thermal,cloud,map", "all"};
  std::vector<int> threads = {1, 2};
  /// Perception of the module combinations: the networks of `models` (what `semfuse demo` and
  /// `run` use by default), or the simulator's error models (an ablation, labelled so).
  config::PerceptionKind perception = config::PerceptionKind::kModels;
  config::ModelsConfig models;  ///< the networks (perception kModels)
  bool real_models = true;      ///< also time every manifest in models_dir
  /// Timed calls per model after one warm-up call (the median of an odd count is a call).
  int model_repeats = 7;
  std::string models_dir;   ///< folder of manifests (*.yaml and NAME/NAME.yaml)
  std::string models_root;  ///< folder of model files (empty: the default root)
  /// The model every other is compared with (bench.json models.<name>.speedup_vs_enet).
  std::string reference_model = "enet-cityscapes";
  /// Names of the networks the default configuration uses (marked in the comparison).
  std::vector<std::string> default_models;
};

/// A model's median time against the reference model's, measured in the same run.
struct SpeedComparison {
  std::string name;
  double ms_median = 0;
  double speedup = 0;       ///< reference ms / this model's ms
  bool in_default = false;  ///< one of BenchOptions::default_models
};

/// Speed-ups against `reference` of every model with a positive median (in the given order);
/// empty when the reference was not timed.
[[nodiscard]] std::vector<SpeedComparison> compare_with_reference(
    const std::vector<std::pair<std::string, double>>& medians, const std::string& reference,
    const std::vector<std::string>& default_models);

struct BenchResult {
  io::Json json;         ///< bench.json: scene, combinations.<modules>.threads.<n>, models.<name>
                         ///< (ms_median, ms_p95, calls; speedup_vs_enet, default_config)
  std::string markdown;  ///< bench.md
};

/// Runs every combination with `factory`'s perception for options.perception / models, then
/// times the simulated perception's models and (options.real_models) each network manifest.
/// Rows are printed to stdout as they complete; a bad combination or a network that does not
/// load throws InputError naming it.
[[nodiscard]] BenchResult run_bench(const BenchScene& scene, const Taxonomy& taxonomy,
                                    const BenchOptions& options, const ModelFactory& factory);

}  // namespace semfuse::pipeline
