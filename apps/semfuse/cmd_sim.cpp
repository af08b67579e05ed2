// `semfuse sim`: generate a simulated sequence (procedural town, UAV flight, LiDAR, two RGB-D
// cameras, thermal camera, ground truth) and write it in the semfuse sequence format.

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <memory>
#include <string>

#include "commands.hpp"
#include "semfuse/eval/gt_voxel_map.hpp"
#include "semfuse/io/sequence.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/sim/config_yaml.hpp"
#include "semfuse/sim/simulator.hpp"

namespace semfuse::app {

namespace {

struct SimOptions {
  std::uint64_t seed = 7;
  double seconds = 20.0;
  std::string out;
  std::string config_file;
  std::string taxonomy_file;
  int threads = 0;
  bool no_progress = false;
};

/// Forwards the simulator's frames to the sequence writer (both are thread-safe).
/// Writes each frame into the sequence folder and adds each scan to the GT voxel map.
class WriterSink : public sim::SequenceSink {
 public:
  WriterSink(io::SequenceWriter& writer, const sim::Simulator& simulator)
      : writer_(writer),
        simulator_(simulator),
        gt_(simulator.config().gt_voxel_size_m, simulator.taxonomy().size()) {}
  void write_scan(const data::LidarScan& scan) override {
    gt_.add(scan, simulator_.trajectory(), simulator_.calibration().T_B_L);
    writer_.write_scan(scan);
  }
  void write_image(std::size_t camera, const data::CameraFrame& image) override {
    writer_.write_image(camera, image);
  }

  [[nodiscard]] data::GtVoxelMap gt_map() const { return gt_.result(); }

 private:
  io::SequenceWriter& writer_;
  const sim::Simulator& simulator_;
  eval::GtVoxelAccumulator gt_;  // thread-safe add()
};

/// Progress on stderr: a self-updating line with rate and ETA on a terminal, plain lines every
/// 10 % otherwise (logs, CI).
class Progress {
 public:
  explicit Progress(bool enabled) : enabled_(enabled), tty_(::isatty(::fileno(stderr)) != 0) {}
  void update(const sim::GenerateProgress& p) {
    if (!enabled_ || p.total == 0) return;
    const double rate = p.elapsed_s > 0 ? static_cast<double>(p.done) / p.elapsed_s : 0.0;
    const double eta = rate > 0 ? static_cast<double>(p.total - p.done) / rate : 0.0;
    const int percent = static_cast<int>(100 * p.done / p.total);
    if (tty_) {
      if (p.done != p.total && p.elapsed_s - last_s_ < 0.1) return;
      last_s_ = p.elapsed_s;
      std::fprintf(stderr, "\rsim: %3d%%  %zu/%zu frames  %.1f frames/s  ETA %.0f s   ", percent,
                   p.done, p.total, rate, eta);
      if (p.done == p.total) std::fprintf(stderr, "\n");
      std::fflush(stderr);
    } else if (percent / 10 > last_decile_ || p.done == p.total) {
      last_decile_ = percent / 10;
      std::fprintf(stderr, "sim: %d%% (%zu/%zu frames, %.1f frames/s, ETA %.0f s)\n", percent,
                   p.done, p.total, rate, eta);
    }
  }

 private:
  bool enabled_, tty_;
  double last_s_ = -1.0;
  int last_decile_ = 0;
};

void run_sim(const SimOptions& opt, bool seed_given, bool seconds_given) {
  sim::SimConfig config;
  if (!opt.config_file.empty()) config = sim::load_sim_config(opt.config_file);
  if (seed_given || opt.config_file.empty()) config.seed = opt.seed;
  if (seconds_given || opt.config_file.empty()) config.seconds = opt.seconds;
  const Taxonomy taxonomy =
      opt.taxonomy_file.empty() ? io::default_taxonomy() : io::load_taxonomy(opt.taxonomy_file);

  const auto t0 = std::chrono::steady_clock::now();
  const sim::Simulator simulator(config, taxonomy);
  std::vector<std::vector<Stamp>> image_stamps;
  for (std::size_t c = 0; c < simulator.num_cameras(); ++c) {
    image_stamps.push_back(simulator.image_stamps(c));
  }
  io::SequenceInfo info;
  info.name = fmt::format("sim-seed{}", config.seed);
  info.source = "semfuse sim (simulated: procedural town, simulated sensors)";
  info.seed = config.seed;
  info.duration_s = config.seconds;
  info.taxonomy = taxonomy.name();
  for (const ClassInfo& c : taxonomy.classes()) info.class_names.push_back(c.name);
  io::SequenceWriter writer(opt.out, info, simulator.calibration(), simulator.trajectory(),
                            simulator.scan_stamps(), std::move(image_stamps));
  spdlog::info(
      "sim: seed {}, {:.1f} s: {} scans, {} camera frames; town of {} triangles, {} objects",
      config.seed, config.seconds, simulator.num_scans(),
      [&] {
        std::size_t n = 0;
        for (std::size_t c = 0; c < simulator.num_cameras(); ++c) n += simulator.num_images(c);
        return n;
      }(),
      simulator.ray_caster().triangle_count(), simulator.scene().objects.size());

  WriterSink sink(writer, simulator);
  Progress progress(!opt.no_progress);
  sim::GenerateOptions gen;
  gen.threads = opt.threads;
  gen.on_progress = [&](const sim::GenerateProgress& p) { progress.update(p); };
  const sim::GenerateResult result = sim::generate_sequence(simulator, sink, gen);
  const data::GtVoxelMap gt_map = sink.gt_map();
  writer.finish(&gt_map);
  const double total_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  spdlog::info("sim: wrote {} ({} scans, {} images, {:.1f} M points, GT map {} voxels) in {:.1f} s",
               opt.out, result.scans, result.images,
               static_cast<double>(result.lidar_points) * 1e-6, gt_map.voxels.size(), total_s);
}

}  // namespace

void add_sim_command(CLI::App& app) {
  auto opt = std::make_shared<SimOptions>();
  CLI::App* cmd = app.add_subcommand(
      "sim",
      "Generate a simulated sequence: procedural town, UAV flight, Ouster OS0-128 LiDAR, two "
      "RGB-D cameras (rgb0, rgb1), a thermal camera, and ground truth (labels, boxes, poses, "
      "voxel map), written in the semfuse sequence format (docs/sequence-format.md). The same "
      "seed gives byte-identical files.");
  cmd->add_option("--seed", opt->seed, "Seed of the town, the flight and all sensor noise")
      ->capture_default_str();
  cmd->add_option("--seconds", opt->seconds, "Duration of the sequence in seconds, (0, 3600]")
      ->check(CLI::Range(0.001, 3600.0))
      ->capture_default_str();
  cmd->add_option("--out", opt->out, "Output folder (created; existing frame files are replaced)")
      ->required();
  cmd->add_option("--config", opt->config_file,
                  "Simulator YAML (scene, flight, sensors; see configs/sim/default.yaml). "
                  "--seed / --seconds given on the command line override it")
      ->check(CLI::ExistingFile);
  cmd->add_option("--taxonomy", opt->taxonomy_file, "Taxonomy YAML (default: built-in uav15)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--threads", opt->threads, "Worker threads (0 = all cores)")
      ->check(CLI::Range(0, 256))
      ->capture_default_str();
  cmd->add_flag("--no-progress", opt->no_progress, "Do not print progress on stderr");
  cmd->callback(
      [opt, cmd] { run_sim(*opt, cmd->count("--seed") > 0, cmd->count("--seconds") > 0); });
}

}  // namespace semfuse::app
