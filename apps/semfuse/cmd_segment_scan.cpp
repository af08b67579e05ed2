// `semfuse segment-scan`: runs one LiDAR range-image segmentation manifest (SalsaNext / RangeNet++
// contract) on one KITTI-format scan and optionally writes a semantic PLY.
// `semfuse lidar-stats`: measures the range-image channel statistics (mean / std of range, x, y,
// z, intensity) of the user's own scans, for the adapted normalisation of the paper (§III-B).

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <fstream>
#include <memory>
#include <opencv2/core.hpp>

#include "commands.hpp"
#include "semfuse/config/model_manifest.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/io/ply.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/perception/lidar_geometry.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"
#include "semfuse/perception/range_projection.hpp"
#include "semfuse/pipeline/stage_stats.hpp"

namespace semfuse::app {

namespace {

struct SegmentScanOptions {
  std::string model;
  std::string scan;
  std::string lidar;
  std::string ply_out;
  std::string models_root;
  int threads = 1;
  bool allow_other_lidar = false;
  int repeat = 1;
};

void run_segment_scan(const SegmentScanOptions& opt) {
  const Taxonomy taxonomy = io::default_taxonomy();
  const config::ModelManifest manifest =
      config::load_model_manifest(opt.model, io::resolve_models_root(opt.models_root), taxonomy);
  if (manifest.task != config::ModelTask::kLidarSegmentation) {
    throw UsageError(
        fmt::format("{}: task is '{}', 'semfuse segment-scan' needs a "
                    "lidar_segmentation model",
                    opt.model, config::task_name(manifest.task)));
  }
  perception::LidarSegmenterConfig cfg = manifest.lidar_segmenter;
  const LidarModel lidar = LidarModel::preset(opt.lidar);
  if (!manifest.lidar_projection_given) {
    // The sensor decides the rows (OS0-128 → every 2nd beam pair per row at 64 rows).
    cfg.projection = perception::projection_for_lidar(lidar, manifest.lidar_input_height,
                                                      manifest.lidar_input_width);
  }
  // A network trained on another sensor's geometry is refused unless --allow-other-lidar.
  if (const std::string w = perception::require_lidar_geometry(lidar, cfg, opt.allow_other_lidar);
      !w.empty()) {
    spdlog::warn("{} (--allow-other-lidar: labels are unmeasured for this sensor)", w);
  }
  cv::setNumThreads(opt.threads);  // process-wide: set by the front-end only
  perception::LidarSegmenter segmenter(cfg);
  SemanticCloud cloud;
  cloud.points = io::read_kitti_velodyne(opt.scan);
  // Median over --repeat calls of the wall time and of the process CPU time (on a busy machine
  // the CPU time is the better estimate of what a free core needs).
  std::vector<double> wall_ms, cpu_ms;
  for (int r = 0; r < opt.repeat; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = pipeline::process_cpu_seconds();
    cloud.probabilities = segmenter.segment(cloud.points);
    cpu_ms.push_back((pipeline::process_cpu_seconds() - c0) * 1e3);
    wall_ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(wall_ms.begin(), wall_ms.end());
  std::sort(cpu_ms.begin(), cpu_ms.end());
  const double ms = wall_ms[wall_ms.size() / 2], cpu = cpu_ms[cpu_ms.size() / 2];
  cloud.update_labels();
  const perception::RangeImage& img = segmenter.last_range_image();
  const auto in_window = static_cast<std::size_t>(
      std::count_if(img.point_row.begin(), img.point_row.end(), [](int r) { return r >= 0; }));
  fmt::print(
      "{} on {} ({} points, {}): {}x{} range image, {} pixels filled, {} points in the "
      "projection window, {:.1f} ms wall, {:.1f} ms CPU ({} thread{}, median of {})\n",
      manifest.name, opt.scan, cloud.size(), lidar.name, img.height, img.width, img.filled(),
      in_window, ms, cpu, opt.threads, opt.threads > 1 ? "s" : "", opt.repeat);
  std::vector<std::size_t> counts(taxonomy.size(), 0);
  for (Label l : cloud.labels) ++counts[l];
  fmt::print("  {:<14} {:>7}\n", "class", "points");
  for (std::size_t c = 0; c < taxonomy.size(); ++c) {
    if (counts[c] == 0) continue;
    fmt::print("  {:<14} {:>6.1f}%\n", taxonomy[c].name,
               100.0 * static_cast<double>(counts[c]) / static_cast<double>(cloud.size()));
  }
  if (!opt.ply_out.empty()) {
    io::SemanticPlyOptions ply;
    ply.with_intensity = true;
    io::write_semantic_ply(opt.ply_out, cloud, taxonomy, ply);
    spdlog::info("wrote {} (KITTI object frame? `semfuse eval --kitti DIR --clouds {} --frame ID`)",
                 opt.ply_out, opt.ply_out);
  }
}

struct LidarStatsOptions {
  std::vector<std::string> scans;
  std::string lidar;
  int height = 64;
  int width = 2048;
  float intensity_scale = 1.f;
};

void run_lidar_stats(const LidarStatsOptions& opt) {
  const LidarModel lidar = LidarModel::preset(opt.lidar);
  const perception::RangeProjection proj(
      perception::projection_for_lidar(lidar, opt.height, opt.width));
  perception::RangeStatisticsAccumulator acc;
  perception::RangeImage img;
  std::size_t pixels = 0;
  for (const std::string& s : opt.scans) {
    proj.project(io::read_kitti_velodyne(s), &img);
    acc.add(img, opt.intensity_scale);
    const std::size_t now = acc.result().pixels;
    if (now == pixels) spdlog::warn("{}: no finite point in range: the scan adds nothing", s);
    pixels = now;
  }
  const perception::RangeChannelStatistics st = acc.result();
  // A manifest divides by these: statistics of nothing (empty or all-NaN scans) are no result.
  ensure<InputError>(st.pixels > 1,
                     "lidar-stats: the {} scan(s) have {} finite point(s) in the {}x{} range image "
                     "of {} (empty or all-NaN scans?): no statistics",
                     opt.scans.size(), st.pixels, opt.height, opt.width, lidar.name);
  constexpr std::array<const char*, 5> kChannel = {"range", "x", "y", "z", "intensity"};
  for (std::size_t k = 0; k < kChannel.size(); ++k) {
    if (st.std[k] > 0) continue;
    spdlog::warn(
        "lidar-stats: {} is the same at every point (std 0): a manifest cannot normalise "
        "by it; keep the training set's value for that channel",
        kChannel[k]);
  }
  fmt::print("# {} scans, {} filled pixels of {}x{} range images ({})\n", st.scans, st.pixels,
             opt.height, opt.width, lidar.name);
  fmt::print(
      "# paste into a LiDAR model manifest's 'input' (the paper adapts z and intensity;\n"
      "# keep the training set's range, x and y statistics):\n");
  fmt::print("mean: [{:.4f}, {:.4f}, {:.4f}, {:.4f}, {:.4f}]   # range, x, y, z, intensity\n",
             st.mean[0], st.mean[1], st.mean[2], st.mean[3], st.mean[4]);
  fmt::print("std: [{:.4f}, {:.4f}, {:.4f}, {:.4f}, {:.4f}]\n", st.std[0], st.std[1], st.std[2],
             st.std[3], st.std[4]);
}

}  // namespace

void add_segment_scan_command(CLI::App& app) {
  auto opt = std::make_shared<SegmentScanOptions>();
  CLI::App* cmd = app.add_subcommand(
      "segment-scan",
      "Run one LiDAR range-image segmentation model (SalsaNext contract) on one KITTI .bin scan");
  cmd->add_option("--model", opt->model, "LiDAR segmentation manifest (models/*.yaml)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--scan", opt->scan, "KITTI-format scan (.bin, float32 x y z reflectance)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--lidar", opt->lidar, "Sensor preset")
      ->required()
      ->check(CLI::IsMember(LidarModel::preset_names()));
  cmd->add_option("--ply", opt->ply_out, "Write the labelled cloud (binary PLY)");
  cmd->add_option("--models-root", opt->models_root,
                  "Folder the manifest's model files are relative to (default: "
                  "$SEMFUSE_MODELS_ROOT, else ../shared/data next to the repository)");
  cmd->add_option("--threads", opt->threads, "OpenCV inference threads (default 1)")
      ->check(CLI::Range(1, 256));
  cmd->add_option("--repeat", opt->repeat, "Run the network this often, report the median time")
      ->check(CLI::Range(1, 1000));
  cmd->add_flag("--allow-other-lidar", opt->allow_other_lidar,
                "Run a network on a sensor other than the one it was trained for (a warning "
                "instead of an error; its labels are unmeasured there)");
  cmd->callback([opt] { run_segment_scan(*opt); });

  auto st = std::make_shared<LidarStatsOptions>();
  CLI::App* stats = app.add_subcommand(
      "lidar-stats",
      "Measure range-image channel mean / std of your own scans (adapted normalisation, paper "
      "III-B)");
  stats->add_option("--scan", st->scans, "KITTI-format scans (.bin), one or more")
      ->required()
      ->check(CLI::ExistingFile);
  stats->add_option("--lidar", st->lidar, "Sensor preset")
      ->required()
      ->check(CLI::IsMember(LidarModel::preset_names()));
  stats->add_option("--height", st->height, "Range-image rows (default 64)")
      ->check(CLI::Range(1, 4096));
  stats->add_option("--width", st->width, "Range-image columns (default 2048)")
      ->check(CLI::Range(1, 16384));
  stats->add_option("--intensity-scale", st->intensity_scale,
                    "Multiply intensity by this first (e.g. 0.00392 for 8-bit reflectivity)");
  stats->callback([st] { run_lidar_stats(*st); });
}

}  // namespace semfuse::app
