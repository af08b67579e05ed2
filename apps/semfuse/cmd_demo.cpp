// `semfuse demo`: the main command. Simulates the default scene, runs the whole pipeline on it,
// evaluates against the simulator's ground truth and writes everything to one folder.

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <filesystem>
#include <opencv2/core.hpp>

#include "commands.hpp"
#include "demo.hpp"
#include "perception_setup.hpp"
#include "semfuse/config/pipeline_config.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/pipeline/pipeline.hpp"
#include "semfuse/sim/simulator.hpp"
#include "semfuse/sim/simulator_source.hpp"

namespace semfuse::app {
namespace fs = std::filesystem;

namespace {

/// Fills the model fields `models` leaves empty from `shipped`.
void fill_models(config::ModelsConfig& models, const config::ModelsConfig& shipped) {
  for (auto [field, value] : {std::pair{&models.lidar_segmenter, &shipped.lidar_segmenter},
                              std::pair{&models.image_segmenter, &shipped.image_segmenter},
                              std::pair{&models.rgb_detector, &shipped.rgb_detector},
                              std::pair{&models.thermal_detector, &shipped.thermal_detector}}) {
    if (field->empty()) *field = *value;
  }
}

/// The demo's config for the networks (`networks`) or the simulated perception: --config (its
/// empty model fields filled from configs/default.yaml), else configs/default.yaml for the
/// networks and the built-in defaults (the paper's fusion weights: w_img 0.5, boxes fused) for the
/// simulated perception, whose error models were made for them (default.yaml's are tuned for the
/// networks).
config::PipelineConfig demo_config(const DemoOptions& o, bool networks) {
  config::PipelineConfig cfg;
  if (!o.config.empty()) {
    cfg = load_config_option(o.config);
    if (networks) fill_models(cfg.models, shipped_config("default.yaml").models);
  } else {
    if (networks) cfg = shipped_config("default.yaml");
    // A few clouds and images as examples; the metrics cover every frame.
    cfg.output.clouds_every = 10;
    cfg.output.images_every = 15;
  }
  cfg.perception = networks ? config::PerceptionKind::kModels : config::PerceptionKind::kSimulated;
  if (!o.modules.empty()) {
    try {
      cfg.modules = config::parse_modules(o.modules);
    } catch (const InputError& e) {
      throw UsageError(std::string("--modules: ") + e.what());
    }
  }
  cfg.runtime.threads = o.threads;
  if (o.realtime) cfg.runtime.realtime = true;
  if (!o.models_root.empty()) cfg.models.models_root = o.models_root;
  return cfg;
}

pipeline::RunSummary run_one(const sim::Simulator& simulator, const config::PipelineConfig& cfg,
                             const Taxonomy& tax, const DemoOptions& o, const fs::path& out,
                             LiveView* live) {
  auto models = make_perception_models(cfg, tax, 0);
  spdlog::info("perception: {}", models.description);
  sim::SimulatorSourceOptions so;
  so.render_threads = o.render_threads;
  auto source = sim::make_simulator_source(simulator, so);
  pipeline::Pipeline p(cfg, tax, std::move(models));
  pipeline::RunOptions ro;
  ro.progress = !o.no_progress;
  if (live != nullptr) live->attach(ro);
  return p.run(*source, out, ro);
}

std::string comparison_md(
    const std::vector<std::pair<std::string, const pipeline::RunSummary*>>& runs) {
  std::string md = "## Simulated vs real perception on the same scene (mIoU %)\n\n| |";
  for (const auto& [name, r] : runs) md += fmt::format(" {} |", name);
  md += "\n|---|";
  for (std::size_t i = 0; i < runs.size(); ++i) md += "---:|";
  md += "\n";
  const auto cell = [](double v) { return std::isfinite(v) ? fmt::format("{:.1f}", v) : "–"; };
  const auto row = [&](const std::string& label, auto get) {
    md += fmt::format("| {} |", label);
    for (const auto& [name, r] : runs) md += fmt::format(" {} |", cell(get(*r)));
    md += "\n";
  };
  for (std::size_t k = 0; k < 5; ++k) {
    row("cloud " + runs.front().second->report.cloud.rows()[k].name,
        [k](const pipeline::RunSummary& r) {
          return r.report.cloud.rows()[k].result.miou_percent;
        });
  }
  using S = const pipeline::RunSummary&;
  row("map infinite", [](S r) { return r.report.map.infinite.miou_percent; });
  row("map window", [](S r) { return r.report.map.window.miou_percent; });
  row("image raw", [](S r) { return r.report.image.raw.miou_percent; });
  row("image fused", [](S r) { return r.report.image.fused.miou_percent; });
  row("wall time (s)", [](S r) { return r.report.timing.wall_s; });
  return md;
}

}  // namespace

void run_demo(const DemoOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  const Taxonomy tax = io::default_taxonomy();
  const fs::path out(o.out);
  const config::PipelineConfig base = demo_config(o, o.perception != "simulated");
  // Before the scene is built: a bad --out fails at once.
  pipeline::OutputFolder folder = open_output_folder(o.out, o.overwrite, "semfuse demo");
  cv::setNumThreads(1);
  // The viewer serves from the start and shows the first run (simulated perception with
  // --perception both).
  const auto live = maybe_live_view(o.view, tax, base.map.voxel_size_m, out, "semfuse demo");
  sim::SimConfig sc;
  sc.seed = o.seed;
  sc.seconds = o.seconds;
  spdlog::info("simulating the default scene: seed {}, {:.0f} s of flight", o.seed, o.seconds);
  const sim::Simulator simulator(sc, tax);

  std::vector<std::pair<std::string, pipeline::RunSummary>> runs;
  if (o.perception == "simulated" || o.perception == "both") {
    runs.emplace_back("simulated perception",
                      run_one(simulator, demo_config(o, false), tax, o, out, live.get()));
  }
  if (o.perception == "models" || o.perception == "both") {
    const fs::path mout = o.perception == "both" ? out / "models" : out;
    runs.emplace_back("real networks", run_one(simulator, demo_config(o, true), tax, o, mout,
                                               runs.empty() ? live.get() : nullptr));
    if (o.perception == "both") {
      pipeline::write_report(mout, runs.back().second, tax, "semfuse demo — real networks");
    }
  }
  const pipeline::RunSummary& main_run = runs.front().second;
  std::string extra;
  if (runs.size() > 1) {
    extra = comparison_md({{runs[0].first, &runs[0].second}, {runs[1].first, &runs[1].second}}) +
            "\nThe real-network run's full report: [models/report.md](models/report.md).\n";
  }
  const std::string note =
      main_run.report.perception.rfind("SIMULATED", 0) == 0
          ? "> **Perception in this run is simulated**: the simulator's documented error models "
            "applied to ground truth stand in for the networks (`--perception models` runs the "
            "real ones).\n\n"
          : "";
  pipeline::write_report(out, main_run, tax, "semfuse demo", note + extra);
  folder.complete();
  const double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  for (const auto& [name, r] : runs) {
    fmt::print("== {} ==\n{}\n", name, r.report.to_text());
  }
  fmt::print(
      "Demo finished in {:.0f} s. Open {}/report.md (metrics.json, timing.png, "
      "map_topdown.png, clouds/, images/).\n",
      total, out.string());
  if (live) live->serve_until_done();
}

void add_demo_command(CLI::App& app) {
  auto opt = std::make_shared<DemoOptions>();
  CLI::App* cmd = app.add_subcommand(
      "demo",
      "Simulate the default scene, run the full pipeline, evaluate against ground truth and "
      "write clouds, images, the map, metrics.json and report.md");
  cmd->add_option("--out", opt->out,
                  "Output folder (an earlier run's outputs need --overwrite; INCOMPLETE in it "
                  "until the demo ends)")
      ->capture_default_str();
  cmd->add_flag("--overwrite", opt->overwrite, "Replace the outputs of an earlier run in --out");
  cmd->add_option("--seconds", opt->seconds, "Length of the simulated flight (s)")
      ->check(CLI::Range(1.0, 600.0))
      ->capture_default_str();
  cmd->add_option("--seed", opt->seed, "Scene / flight / noise seed")->capture_default_str();
  cmd->add_option("--perception", opt->perception,
                  "models (networks: by default those of configs/default.yaml, trained on this "
                  "simulator: models/rangeds-os0-128x512, imageds-sim-384x224, "
                  "tinydet-sim-224x128, tinydet-thermal-sim-192x160; --config picks others), "
                  "simulated (the simulator's error "
                  "models applied to ground truth: an ablation) or both (one comparison table)")
      ->check(CLI::IsMember({"simulated", "models", "both"}))
      ->capture_default_str();
  cmd->add_option("--config", opt->config, "Pipeline config YAML (default: built-in defaults)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--modules", opt->modules,
                  "Enabled modules: lidar,image,detect,thermal,cloud,imagefusion,map (or all)");
  cmd->add_option("--models-root", opt->models_root, "Folder with the model files");
  cmd->add_option("--threads", opt->threads, "Pipeline threads (1 = stages in turn)")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  cmd->add_option("--render-threads", opt->render_threads,
                  "Simulator threads rendering frames ahead of the pipeline")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  cmd->add_flag("--realtime", opt->realtime, "Pace by the data's timestamps (drops when behind)");
  cmd->add_flag("--no-progress", opt->no_progress, "No progress output");
  add_view_options(*cmd, opt->view, true);
  cmd->callback([opt] { run_demo(*opt); });
}

}  // namespace semfuse::app
