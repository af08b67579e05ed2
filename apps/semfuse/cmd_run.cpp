// `semfuse run`: the pipeline on a data folder (semfuse sequence, KITTI object / odometry,
// SemanticKITTI) with a YAML config; writes clouds, images, map, metrics.json and report.md.

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <opencv2/core.hpp>

#include "commands.hpp"
#include "live_view.hpp"
#include "perception_setup.hpp"
#include "semfuse/config/pipeline_config.hpp"
#include "semfuse/io/nuscenes.hpp"
#include "semfuse/io/sources.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/pipeline/models.hpp"
#include "semfuse/pipeline/monitor.hpp"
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
  ViewOptions view;
  int loop = 1;
  double duration_s = 0.0;
  std::string monitor;
  double monitor_interval_s = 60.0;
  bool overwrite = false;
};

/// The command line's overrides of the config.
void apply_options(const RunOptions& o, config::PipelineConfig& cfg) {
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
}

/// Without --config the data decides. The simulator's sensors get configs/default.yaml (its
/// networks are trained on the simulator), data from other sensors configs/real-networks.yaml;
/// the command line's options apply to either. Simulated perception
/// applies the simulator's error models to its ground truth: on any other data it would label
/// nothing.
void choose_perception(const RunOptions& o, const data::Source& source,
                       config::PipelineConfig& cfg) {
  // (--perception simulated keeps the built-in defaults: the paper's fusion weights, which the
  // simulated perception's error models were made for.)
  if (o.config.empty() && o.perception != "simulated") {
    const std::filesystem::path file = io::shipped_config_for(source.simulated());
    cfg = config::load_pipeline_config(file);
    apply_options(o, cfg);
    if (o.perception.empty()) cfg.perception = config::PerceptionKind::kModels;
    const auto& m = cfg.models;
    const auto name = [](const std::string& manifest) {
      return manifest.empty() ? std::string("none") : manifest;
    };
    spdlog::info(
        "perception: {} (the data is {} the simulator; no --config, so the networks of {}: "
        "lidar {}, image {}, boxes {})",
        cfg.perception == config::PerceptionKind::kModels ? "models" : "simulated",
        source.simulated() ? "from" : "not from", file.string(), name(m.lidar_segmenter),
        name(m.image_segmenter), name(m.rgb_detector));
  }
  if (cfg.perception == config::PerceptionKind::kSimulated && !source.simulated()) {
    throw UsageError(fmt::format(
        "simulated perception needs the simulator's ground truth, and {} is not simulator data "
        "(use --perception models: the networks)",
        o.data));
  }
}

/// A nuScenes root is imported first, into OUT/sequence (what `semfuse import nuscenes` does, with
/// its first scene); any other folder is read as it is.
std::string import_if_nuscenes(const RunOptions& o, const std::string& format,
                               const Taxonomy& taxonomy) {
  if (!format.empty() || !io::is_nuscenes_root(o.data)) return o.data;
  io::NuScenesImportOptions io_opt;
  io_opt.root = o.data;
  io_opt.out = std::filesystem::path(o.out) / "sequence";
  io_opt.mapping = io::config_dir() / "mappings" / "nuscenes.yaml";
  spdlog::info(
      "data layout: nuScenes root (detected from the folder: v1.0-*/sample_data.json); "
      "importing its first scene into {} (`semfuse import nuscenes --scene` picks "
      "another)",
      io_opt.out.string());
  const io::NuScenesImportSummary s = io::import_nuscenes(io_opt, taxonomy);
  spdlog::info("imported nuScenes {}: {} LiDAR key frames, {} images of {} cameras", s.scene,
               s.scans, s.images, s.cameras);
  return io_opt.out.string();
}

/// The data folder's source; with --loop / --duration, replayed pass after pass.
std::unique_ptr<data::Source> open_run_source(const RunOptions& o, const std::string& data,
                                              const std::string& format, const Taxonomy& tax) {
  const auto open = [&o, data, format, &tax] {
    return io::open_source(data, format, tax, o.semantic_kitti_yaml);
  };
  if (o.loop == 1 && o.duration_s <= 0) return open();
  io::LoopOptions lo;
  lo.passes = o.duration_s > 0 && o.loop == 1 ? 0 : o.loop;
  lo.duration_s = o.duration_s;
  if (lo.passes == 0 && lo.duration_s <= 0) throw UsageError("--loop 0 needs --duration");
  return io::make_looping_source(open, lo);
}

void run_run(const RunOptions& o) {
  config::PipelineConfig cfg;
  if (!o.config.empty()) cfg = load_config_option(o.config);
  apply_options(o, cfg);
  const Taxonomy taxonomy =
      cfg.taxonomy.empty() ? io::default_taxonomy() : io::load_taxonomy(cfg.taxonomy);
  pipeline::OutputFolder out = open_output_folder(o.out, o.overwrite, "semfuse run");

  const std::string data = import_if_nuscenes(o, cfg.format, taxonomy);
  auto source = open_run_source(o, data, cfg.format, taxonomy);
  spdlog::info("data: {}", source->description());
  choose_perception(o, *source, cfg);
  // OpenCV's thread pool is process-wide: the front-end sets it once.
  cv::setNumThreads(cfg.models.threads);
  auto models = make_perception_models(cfg, taxonomy, 0);
  spdlog::info("perception: {}", models.description);
  const auto live =
      maybe_live_view(o.view, taxonomy, cfg.map.voxel_size_m, o.out, source->description());
  pipeline::Pipeline p(cfg, taxonomy, std::move(models));
  pipeline::RunOptions ro;
  ro.progress = !o.no_progress;
  if (live) live->attach(ro);
  std::optional<pipeline::RunMonitor> monitor;
  if (!o.monitor.empty()) {
    monitor.emplace(pipeline::MonitorOptions{o.monitor, o.monitor_interval_s, true});
    ro.extra_sinks.push_back(&*monitor);
  }
  const pipeline::RunSummary s = p.run(*source, o.out, ro);
  if (cfg.output.report) {
    pipeline::write_report(o.out, s, taxonomy, "semfuse run");
  }
  out.complete();
  fmt::print("{}\nOutputs in {} (report.md, metrics.json, clouds/, images/)\n", s.report.to_text(),
             o.out);
  // A run whose every input was damaged or dropped wrote a report of nothing: that is a failure
  // (exit 1), not a result.
  const eval::RunCounts& c = s.report.counts;
  ensure(c.scans + c.images > 0,
         "{}: nothing usable was processed (0 scans, 0 images; {} damaged inputs skipped, {} "
         "messages failed: see the warnings)",
         o.data, c.skipped_inputs, c.failed_messages);
  if (live) live->serve_until_done();
}

}  // namespace

void add_run_command(CLI::App& app) {
  auto opt = std::make_shared<RunOptions>();
  CLI::App* cmd = app.add_subcommand(
      "run",
      "Run the fusion pipeline on a data folder (semfuse sequence, plain folder with rig.yaml, "
      "KITTI object / odometry, SemanticKITTI) and write semantic clouds, images, map, metrics and "
      "a report");
  cmd->add_option("--config", opt->config,
                  "Pipeline config YAML (configs/default.yaml documents every field)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--data", opt->data, "Data folder")->required()->check(CLI::ExistingDirectory);
  cmd->add_option("--out", opt->out,
                  "Output folder (created; an earlier run's outputs need --overwrite; INCOMPLETE "
                  "in it until the run ends)")
      ->required();
  cmd->add_flag("--overwrite", opt->overwrite, "Replace the outputs of an earlier run in --out");
  cmd->add_option("--format", opt->format, "Data format (default: detected from the folder)")
      ->check(
          CLI::IsMember({"semfuse", "plain", "kitti-object", "kitti-odometry", "semantic-kitti"}));
  cmd->add_option("--modules", opt->modules,
                  "Enabled modules, comma-separated: lidar,image,detect,thermal,cloud,imagefusion,"
                  "map (or all)");
  cmd->add_option("--perception", opt->perception,
                  "models (the networks of the config; without --config those of "
                  "configs/default.yaml on simulator data, of configs/real-networks.yaml "
                  "otherwise) or simulated (the simulator's error models: an ablation, simulator "
                  "data only). Default: models")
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
  add_view_options(*cmd, opt->view, true);
  cmd->add_option("--loop", opt->loop,
                  "Replay the data this many times, stamps continuing forward (0: until "
                  "--duration); a soak from a short recording")
      ->check(CLI::Range(0, 100000));
  cmd->add_option("--duration", opt->duration_s,
                  "Stop after this many seconds of data (looping the data as often as needed)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--monitor", opt->monitor,
                  "CSV of scan-to-cloud latency p50/p99, scan rate, drops, RSS and CPU per "
                  "--monitor-interval, rewritten atomically after every row");
  cmd->add_option("--monitor-interval", opt->monitor_interval_s,
                  "Seconds of wall time per --monitor row")
      ->check(CLI::Range(0.1, 86400.0));
  cmd->callback([opt] { run_run(*opt); });
}

}  // namespace semfuse::app
