// `semfuse run`: the pipeline on a data folder (semfuse sequence, KITTI object / odometry,
// SemanticKITTI) with a YAML config; writes clouds, images, map, metrics.json and report.md.

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <opencv2/core.hpp>

#include "commands.hpp"
#include "semfuse/config/pipeline_config.hpp"
#include "semfuse/io/sources.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/pipeline/models.hpp"
#include "semfuse/pipeline/pipeline.hpp"

namespace semfuse::app {

namespace {

struct RunOptions {
  std::string config;
  std::string data;
  std::string out;
  std::string format;
  std::string modules;
  std::string perception;
  std::string models_root;
  std::string semantic_kitti_yaml;
  bool realtime = false;
  int threads = 0;
  int max_scans = -1;
  bool no_progress = false;
};

void run_run(const RunOptions& o) {
  config::PipelineConfig cfg;
  if (!o.config.empty()) cfg = config::load_pipeline_config(o.config);
  if (!o.format.empty()) cfg.format = o.format;
  if (!o.modules.empty()) {
    try {
      cfg.modules = config::parse_modules(o.modules);
    } catch (const InputError& e) {
      throw UsageError(std::string("--modules: ") + e.what());
    }
  }
  if (!o.perception.empty()) {
    cfg.perception = o.perception == "models" ? config::PerceptionKind::kModels
                                              : config::PerceptionKind::kSimulated;
  }
  if (!o.models_root.empty()) cfg.models.models_root = o.models_root;
  if (o.realtime) cfg.runtime.realtime = true;
  if (o.threads > 0) cfg.runtime.threads = o.threads;
  if (o.max_scans >= 0) cfg.runtime.max_scans = o.max_scans;
  const Taxonomy taxonomy =
      cfg.taxonomy.empty() ? io::default_taxonomy() : io::load_taxonomy(cfg.taxonomy);
  // OpenCV's thread pool is process-wide: the front-end sets it once.
  cv::setNumThreads(cfg.models.threads);

  auto source = io::open_source(o.data, cfg.format, taxonomy, o.semantic_kitti_yaml);
  spdlog::info("data: {}", source->description());
  auto models = pipeline::make_perception_models(cfg, taxonomy, 0);
  spdlog::info("perception: {}", models.description);
  pipeline::Pipeline p(cfg, taxonomy, std::move(models));
  pipeline::RunOptions ro;
  ro.progress = !o.no_progress;
  const pipeline::RunSummary s = p.run(*source, o.out, ro);
  if (cfg.output.report) {
    pipeline::write_report(o.out, s, taxonomy, "semfuse run");
  }
  fmt::print("{}\nOutputs in {} (report.md, metrics.json, clouds/, images/)\n", s.report.to_text(),
             o.out);
  // A run whose every input was damaged or dropped wrote a report of nothing: that is a failure
  // (exit 1), not a result.
  const eval::RunCounts& c = s.report.counts;
  ensure(c.scans + c.images > 0,
         "{}: nothing usable was processed (0 scans, 0 images; {} damaged inputs skipped, {} "
         "messages failed: see the warnings)",
         o.data, c.skipped_inputs, c.failed_messages);
}

}  // namespace

void add_run_command(CLI::App& app) {
  auto opt = std::make_shared<RunOptions>();
  CLI::App* cmd = app.add_subcommand(
      "run",
      "Run the fusion pipeline on a data folder (semfuse sequence, KITTI object / odometry, "
      "SemanticKITTI) and write semantic clouds, images, map, metrics and a report");
  cmd->add_option("--config", opt->config,
                  "Pipeline config YAML (configs/default.yaml documents every field)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--data", opt->data, "Data folder")->required()->check(CLI::ExistingDirectory);
  cmd->add_option("--out", opt->out, "Output folder (created)")->required();
  cmd->add_option("--format", opt->format, "Data format (default: detected from the folder)")
      ->check(CLI::IsMember({"semfuse", "kitti-object", "kitti-odometry", "semantic-kitti"}));
  cmd->add_option("--modules", opt->modules,
                  "Enabled modules, comma-separated: lidar,image,detect,thermal,cloud,imagefusion,"
                  "map (or all)");
  cmd->add_option("--perception", opt->perception,
                  "simulated (the simulator's error models, semfuse sequences) or models (real "
                  "networks from the manifests)")
      ->check(CLI::IsMember({"simulated", "models"}));
  cmd->add_option(
      "--models-root", opt->models_root,
      "Folder with the model files (default $SEMFUSE_MODELS_ROOT, else ../shared/data)");
  cmd->add_option("--semantic-kitti-yaml", opt->semantic_kitti_yaml,
                  "semantic-kitti.yaml learning map for SemanticKITTI labels");
  cmd->add_flag("--realtime", opt->realtime,
                "Pace by the data's timestamps; stages that fall behind drop their oldest input");
  cmd->add_option("--threads", opt->threads,
                  "Pipeline threads: 1 = stages in turn, >= 2 = one thread per stage")
      ->check(CLI::Range(1, 64));
  cmd->add_option("--max-scans", opt->max_scans, "Stop after this many LiDAR scans (0 = all)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_flag("--no-progress", opt->no_progress, "No progress output");
  cmd->callback([opt] { run_run(*opt); });
}

}  // namespace semfuse::app
