// `semfuse bench`: the paper's Table II analogue on the default scene — for each module
// combination and thread count the sustained output rate and CPU load of the pipeline (offline,
// frames pre-rendered into memory so the simulator is not timed) with configs/default.yaml's
// networks (or, --perception simulated, the simulator's error models), and per model ms per call.

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <filesystem>
#include <opencv2/core.hpp>

#include "commands.hpp"
#include "perception_setup.hpp"
#include "semfuse/config/model_manifest.hpp"
#include "semfuse/io/atomic_file.hpp"
#include "semfuse/io/sources.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/pipeline/bench.hpp"
#include "semfuse/sim/simulated_scene.hpp"

namespace semfuse::app {
namespace fs = std::filesystem;

namespace {

struct BenchOptions {
  std::string out = "semfuse-bench";
  double seconds = 4.0;
  std::uint64_t seed = 7;
  std::string perception = "models";
  pipeline::BenchOptions bench;
};

void run_bench(BenchOptions o) {
  for (const std::string& combo : o.bench.combinations) {  // usage errors before any work
    try {
      (void)config::parse_modules(combo);
    } catch (const InputError& e) {
      throw UsageError(std::string("--combinations: ") + e.what());
    }
  }
  const Taxonomy tax = io::default_taxonomy();
  cv::setNumThreads(1);
  sim::SimulatedSceneOptions so;
  so.seed = o.seed;
  so.seconds = o.seconds;
  const sim::SimulatedScene scene(so, tax);
  const auto t0 = std::chrono::steady_clock::now();
  auto source = scene.source(2);
  pipeline::BenchScene bs;
  bs.messages = io::read_all(*source);
  bs.calibration = source->calibration();
  bs.trajectory = scene.trajectory();
  bs.seed = o.seed;
  bs.seconds = o.seconds;
  bs.prepare_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  spdlog::info("pre-rendered {} messages ({:.0f} s of data) in {:.1f} s", bs.messages->size(),
               o.seconds, bs.prepare_s);
  o.bench.models_dir = (io::config_dir().parent_path() / "models").string();
  o.bench.perception = o.perception == "simulated" ? config::PerceptionKind::kSimulated
                                                   : config::PerceptionKind::kModels;
  if (o.bench.perception == config::PerceptionKind::kModels) {  // what demo / run use
    o.bench.models = shipped_config("default.yaml").models;
    if (!o.bench.models_root.empty()) o.bench.models.models_root = o.bench.models_root;
  }
  try {  // the networks configs/default.yaml uses, marked in the comparison with ENet
    const config::ModelsConfig m = shipped_config("default.yaml").models;
    const fs::path root = io::resolve_models_root(o.bench.models_root);
    for (const std::string& path :
         {m.lidar_segmenter, m.image_segmenter, m.rgb_detector, m.thermal_detector}) {
      if (!path.empty()) {
        o.bench.default_models.push_back(config::load_model_manifest(path, root, tax).name);
      }
    }
  } catch (const std::exception& e) {
    spdlog::warn("configs/default.yaml: its networks are not marked in bench.md: {}", e.what());
  }
  const pipeline::BenchResult r = pipeline::run_bench(
      bs, tax, o.bench,
      [&](const config::PipelineConfig& cfg) { return make_perception_models(cfg, tax, 0); });
  const fs::path out(o.out);
  io::write_file_atomic(out / "bench.json", r.json.dump());
  io::write_file_atomic(out / "bench.md", r.markdown);
  fmt::print("\nWrote {}/bench.json and bench.md\n", out.string());
}

}  // namespace

void add_bench_command(CLI::App& app) {
  auto opt = std::make_shared<BenchOptions>();
  CLI::App* cmd = app.add_subcommand(
      "bench",
      "Table II analogue: output rate and CPU load per module combination and thread count on "
      "the default scene, and ms per call of each model; writes bench.json and bench.md");
  cmd->add_option("--out", opt->out, "Output folder")->capture_default_str();
  cmd->add_option("--seconds", opt->seconds, "Simulated data per run (s)")
      ->check(CLI::Range(1.0, 120.0))
      ->capture_default_str();
  cmd->add_option("--seed", opt->seed, "Scene seed")->capture_default_str();
  cmd->add_option("--perception", opt->perception,
                  "Perception of the module combinations: models (configs/default.yaml's "
                  "networks, as demo and run) or simulated (the simulator's error models on "
                  "ground truth: an ablation)")
      ->check(CLI::IsMember({"models", "simulated"}))
      ->capture_default_str();
  cmd->add_option("--combinations", opt->bench.combinations,
                  "Module combinations (each a comma list like lidar,cloud,map)")
      ->delimiter(';')
      ->capture_default_str();
  cmd->add_option("--threads", opt->bench.threads, "Pipeline thread counts to run")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  cmd->add_option("--model-repeats", opt->bench.model_repeats, "Calls per model")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  cmd->add_flag("!--no-real-models", opt->bench.real_models,
                "Skip timing each model manifest (the combinations still run --perception)");
  cmd->add_option("--models-root", opt->bench.models_root, "Folder with the model files");
  cmd->callback([opt] { run_bench(*opt); });
}

}  // namespace semfuse::app
