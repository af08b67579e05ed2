#include "semfuse/pipeline/bench.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <filesystem>

#include "semfuse/config/model_manifest.hpp"
#include "semfuse/core/error.hpp"
#include "semfuse/eval/timing.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/io/sources.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/perception/lidar_geometry.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"
#include "semfuse/pipeline/models.hpp"
#include "semfuse/pipeline/pipeline.hpp"

namespace semfuse::pipeline {
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

template <typename F>
std::vector<double> time_calls(int n, F&& f) {
  std::vector<double> v;
  for (int i = 0; i < n; ++i) {
    const auto t0 = Clock::now();
    f(static_cast<std::size_t>(i));
    v.push_back(ms_since(t0));
  }
  return v;
}

/// The scene's messages by kind, with their camera calibration.
struct Frames {
  const data::RigCalibration* rig = nullptr;
  std::vector<const data::SourceMessage*> scans, rgb, thermal;

  const data::CameraCalibration& camera(const data::SourceMessage* m) const {
    return rig->cameras[*rig->find_camera(m->image->camera)];
  }
};

Frames sort_frames(const BenchScene& scene) {
  Frames f;
  f.rig = scene.calibration.get();
  for (const auto& m : *scene.messages) {
    if (m.scan) f.scans.push_back(&m);
    if (m.image) {
      (f.camera(&m).kind == SensorKind::kThermal ? f.thermal : f.rgb).push_back(&m);
    }
  }
  return f;
}

/// bench.json and bench.md as the rows come in.
struct Report {
  io::Json json;
  std::string md;
  bool timing_networks = false;                          // set once the simulated ones are done
  std::vector<std::pair<std::string, double>> networks;  // name, ms median

  void model(const std::string& name, const std::string& task, const std::string& input,
             const std::vector<double>& ms) {
    io::Json& mj = json["models"][name];
    const double median = eval::quantile(ms, 0.5), p95 = eval::quantile(ms, 0.95);
    mj["task"] = task;
    mj["input"] = input;
    mj["ms_median"] = median;
    mj["ms_p95"] = p95;
    mj["calls"] = ms.size();
    if (timing_networks) networks.emplace_back(name, median);
    fmt::print("{:<34} {:<20} {:>10.2f} {:>10.2f}\n", name, task, median, p95);
    md += fmt::format("| {} | {} | {} | {:.2f} | {:.2f} |\n", name, task, input, median, p95);
  }
};

void write_header(const BenchScene& scene, const Frames& frames, const std::string& perception,
                  Report& r) {
  r.json["scene"]["seconds"] = scene.seconds;
  r.json["scene"]["seed"] = scene.seed;
  r.json["scene"]["scans"] = frames.scans.size();
  r.json["scene"]["rgb_frames"] = frames.rgb.size();
  r.json["scene"]["messages"] = scene.messages->size();
  r.json["perception"] = perception;
  r.json["mode"] = "offline (every message processed; rate = sustained throughput)";
  r.md = fmt::format(
      "# semfuse bench\n\nDefault scene, seed {}, {:.0f} s of data ({} scans, {} RGB frames); "
      "perception: {}; offline mode, frames pre-rendered into memory (rendering took {:.1f} "
      "s and is not timed). `rate_hz`: LiDAR scans (or RGB frames when no scan stage runs) "
      "processed per second of wall time; `cpu_percent`: whole-process CPU / wall (100 = one "
      "core).\n\n| modules | threads | rate (Hz) | CPU (%) | wall (s) "
      "|\n|---|---:|---:|---:|---:|\n",
      scene.seed, scene.seconds, frames.scans.size(), frames.rgb.size(), perception,
      scene.prepare_s);
  fmt::print("perception: {}\n", perception);
  fmt::print("{:<36} {:>7} {:>10} {:>8} {:>8}\n", "modules", "threads", "rate Hz", "CPU %",
             "wall s");
}

/// One module combination at one thread count: the replay's sustained rate and CPU load.
void bench_combination(const BenchScene& scene, const Taxonomy& tax, const Frames& frames,
                       config::PipelineConfig cfg, const std::string& combo, int threads,
                       const ModelFactory& factory, Report& r) {
  cfg.runtime.threads = threads;
  auto src = io::make_memory_source(scene.messages, scene.calibration, scene.trajectory,
                                    "pre-recorded scene", true);
  Pipeline p(cfg, tax, factory(cfg));
  RunOptions ro;
  ro.progress = false;
  const eval::RunReport s = p.run(*src, {}, ro).report;
  const bool scan_stage =
      cfg.modules.lidar_segmentation || cfg.modules.cloud_fusion || cfg.modules.map;
  const double outputs = static_cast<double>(scan_stage ? s.counts.scans : frames.rgb.size());
  const double rate = s.timing.wall_s > 0 ? outputs / s.timing.wall_s : 0.0;
  io::Json& tj = r.json["combinations"][combo]["threads"][std::to_string(threads)];
  tj["rate_hz"] = rate;
  tj["cpu_percent"] = s.timing.process_cpu_percent;
  tj["wall_s"] = s.timing.wall_s;
  tj["rate_unit"] = scan_stage ? "scans/s" : "rgb frames/s";
  tj["stages"] = eval::timing_to_json(s.timing.stages);
  fmt::print("{:<36} {:>7} {:>10.2f} {:>8.1f} {:>8.2f}\n", combo, threads, rate,
             s.timing.process_cpu_percent, s.timing.wall_s);
  r.md += fmt::format("| {} | {} | {:.2f} | {:.1f} | {:.2f} |\n", combo, threads, rate,
                      s.timing.process_cpu_percent, s.timing.wall_s);
}

void time_simulated_models(const Frames& frames, const ModelFactory& factory, int n, Report& r) {
  config::PipelineConfig cfg;
  cfg.perception = config::PerceptionKind::kSimulated;
  data::PerceptionModels sm = factory(cfg);
  if (!frames.scans.empty() && sm.lidar) {
    r.model("simulated-lidar-segmenter", "lidar_segmentation", "OS0-128 scan",
            time_calls(n, [&](std::size_t i) {
              (void)sm.lidar->segment(*frames.scans[i % frames.scans.size()]->scan, *frames.rig);
            }));
  }
  if (frames.rgb.empty()) return;
  const auto* m0 = frames.rgb.front();
  const auto rgb = [&](std::size_t i) { return frames.rgb[i % frames.rgb.size()]; };
  if (sm.image) {
    r.model("simulated-image-segmenter", "image_segmentation",
            fmt::format("{}x{}", m0->image->image.cols, m0->image->image.rows),
            time_calls(n, [&](std::size_t i) {
              (void)sm.image->segment(*rgb(i)->image, frames.camera(rgb(i)));
            }));
  }
  if (sm.rgb_detector) {
    r.model("simulated-detector", "detection", "GT boxes", time_calls(n, [&](std::size_t i) {
              (void)sm.rgb_detector->detect(*rgb(i)->image, frames.camera(rgb(i)));
            }));
  }
}

/// A LiDAR network is timed on scans of the sensor it was trained for: the scene's own when its
/// geometry fits (a network trained on the simulated OS0-128), else a real KITTI HDL-64 scan.
void time_lidar_network(const config::ModelManifest& mf, const fs::path& root, const Frames& frames,
                        int n, Report& r) {
  perception::LidarSegmenterConfig lc = mf.lidar_segmenter;
  if (!frames.scans.empty() && perception::check_lidar_geometry(frames.rig->lidar, lc).matches) {
    perception::LidarSegmenter net(lc);
    const auto scan = [&](std::size_t i) -> const PointCloud& {
      return frames.scans[i % frames.scans.size()]->scan->cloud;
    };
    (void)net.segment(scan(0));  // warm-up
    r.model(mf.name, "lidar_segmentation",
            fmt::format("scene {} scan ({} pts) at {}x{}", frames.rig->lidar.name, scan(0).size(),
                        mf.lidar_input_height, mf.lidar_input_width),
            time_calls(n, [&](std::size_t i) { (void)net.segment(scan(i)); }));
    return;
  }
  const fs::path scan_file = root / "kitti_object_samples" / "velodyne" / "000002.bin";
  if (!fs::exists(scan_file)) {
    spdlog::warn("model {} not timed: no KITTI scan at {}", mf.name, scan_file.string());
    return;
  }
  const LidarModel hdl64 = LidarModel::velodyne_hdl64();
  if (!mf.lidar_projection_given) {
    lc.projection =
        perception::projection_for_lidar(hdl64, mf.lidar_input_height, mf.lidar_input_width);
  }
  (void)perception::require_lidar_geometry(hdl64, lc);
  perception::LidarSegmenter net(lc);
  const PointCloud scan = io::read_kitti_velodyne(scan_file);
  (void)net.segment(scan);  // warm-up
  r.model(mf.name, "lidar_segmentation",
          fmt::format("KITTI HDL-64 scan ({} pts) at {}x{}", scan.size(), mf.lidar_input_height,
                      mf.lidar_input_width),
          time_calls(n, [&](std::size_t) { (void)net.segment(scan); }));
}

/// An image network (segmenter or detector) on the scene's RGB or thermal frames.
void time_camera_network(const config::ModelManifest& mf, const fs::path& manifest,
                         const fs::path& root, const Taxonomy& tax, const Frames& frames, int n,
                         Report& r) {
  const bool thermal = mf.name.find("thermal") != std::string::npos;
  const auto& list = thermal && !frames.thermal.empty() ? frames.thermal : frames.rgb;
  if (list.empty()) return;
  const auto* m0 = list.front();
  const auto frame = [&](std::size_t i) { return list[i % list.size()]; };
  const std::string input =
      fmt::format("{}x{} image", m0->image->image.cols, m0->image->image.rows);
  config::PipelineConfig cfg;
  cfg.perception = config::PerceptionKind::kModels;
  cfg.models.models_root = root.string();
  if (mf.task == config::ModelTask::kDetection) {
    cfg.models.rgb_detector = manifest.string();
    cfg.modules = config::parse_modules("detect");
    auto pm = make_network_models(cfg, tax);
    (void)pm.rgb_detector->detect(*m0->image, frames.camera(m0));  // warm-up
    r.model(mf.name, "detection",
            fmt::format("{} at {}x{}", input, mf.detector.input.width, mf.detector.input.height),
            time_calls(n, [&](std::size_t i) {
              (void)pm.rgb_detector->detect(*frame(i)->image, frames.camera(frame(i)));
            }));
  } else if (mf.task == config::ModelTask::kImageSegmentation) {
    cfg.models.image_segmenter = manifest.string();
    cfg.modules = config::parse_modules("image");
    auto pm = make_network_models(cfg, tax);
    (void)pm.image->segment(*m0->image, frames.camera(m0));  // warm-up
    r.model(mf.name, "image_segmentation",
            fmt::format("{} at {}x{}", input, mf.image_segmenter.input.width,
                        mf.image_segmenter.input.height),
            time_calls(n, [&](std::size_t i) {
              (void)pm.image->segment(*frame(i)->image, frames.camera(frame(i)));
            }));
  }
}

void time_network_models(const BenchOptions& o, const Taxonomy& tax, const Frames& frames,
                         Report& r) {
  const fs::path root = io::resolve_models_root(o.models_root);
  std::vector<fs::path> manifests;  // models/*.yaml and the project's models/NAME/NAME.yaml
  if (fs::is_directory(o.models_dir)) {
    for (const auto& e : fs::directory_iterator(o.models_dir)) {
      const fs::path beside = e.path() / (e.path().filename().string() + ".yaml");
      if (e.path().extension() == ".yaml") manifests.push_back(e.path());
      if (e.is_directory() && fs::is_regular_file(beside)) manifests.push_back(beside);
    }
  }
  std::sort(manifests.begin(), manifests.end());
  for (const auto& path : manifests) {
    try {
      const config::ModelManifest mf = config::load_model_manifest(path, root, tax);
      if (mf.task == config::ModelTask::kLidarSegmentation) {
        time_lidar_network(mf, root, frames, o.model_repeats, r);
      } else {
        time_camera_network(mf, path, root, tax, frames, o.model_repeats, r);
      }
    } catch (const std::exception& e) {
      spdlog::warn("model {} not timed: {}", path.filename().string(), e.what());
    }
  }
}

/// The reference comparison: bench.json models.<name>.speedup_vs_enet / default_config, a
/// bench.md table and a stdout summary of the default networks.
void write_comparison(const BenchOptions& o, Report& r) {
  const auto rows = compare_with_reference(r.networks, o.reference_model, o.default_models);
  r.md += fmt::format("\n## Speed against {} (same run, one thread)\n\n", o.reference_model);
  if (rows.empty()) {
    r.md += fmt::format("{} was not timed (--no-real-models, or its files are missing).\n",
                        o.reference_model);
    return;
  }
  r.json["reference_model"] = o.reference_model;
  r.md += fmt::format(
      "| model | median ms | × faster than {} | used by configs/default.yaml |\n"
      "|---|---:|---:|---|\n",
      o.reference_model);
  std::string summary;
  for (const SpeedComparison& c : rows) {
    io::Json& mj = r.json["models"][c.name];
    mj["speedup_vs_enet"] = c.speedup;
    mj["default_config"] = c.in_default;
    r.md += fmt::format("| {} | {:.2f} | {:.1f} | {} |\n", c.name, c.ms_median, c.speedup,
                        c.in_default ? "yes" : "");
    if (c.in_default) {
      summary += fmt::format("{}{} {:.2f} ms ({:.1f}x)", summary.empty() ? "" : ", ", c.name,
                             c.ms_median, c.speedup);
    }
  }
  if (!summary.empty()) {
    fmt::print("\ndefault networks against {}: {}\n", o.reference_model, summary);
  }
}

}  // namespace

std::vector<SpeedComparison> compare_with_reference(
    const std::vector<std::pair<std::string, double>>& medians, const std::string& reference,
    const std::vector<std::string>& default_models) {
  const auto ref = std::find_if(medians.begin(), medians.end(),
                                [&](const auto& m) { return m.first == reference; });
  std::vector<SpeedComparison> out;
  if (ref == medians.end() || !(ref->second > 0)) return out;
  for (const auto& [name, ms] : medians) {
    if (!(ms > 0)) continue;  // nothing measurable
    const bool in_default =
        std::find(default_models.begin(), default_models.end(), name) != default_models.end();
    out.push_back({name, ms, ref->second / ms, in_default});
  }
  return out;
}

BenchResult run_bench(const BenchScene& scene, const Taxonomy& tax, const BenchOptions& o,
                      const ModelFactory& factory) {
  ensure<InputError>(scene.messages && scene.calibration, "bench: no recorded messages");
  config::PipelineConfig base;  // the perception of every combination
  base.perception = o.perception;
  if (o.perception == config::PerceptionKind::kModels) base.models = o.models;
  base.eval.enabled = false;
  base.output.report = false;
  std::vector<config::PipelineConfig> configs;  // every combination parsed before any run
  for (const auto& combo : o.combinations) {
    config::PipelineConfig& cfg = configs.emplace_back(base);
    cfg.modules = config::parse_modules(combo);
  }
  config::PipelineConfig every = base;  // loads each network once, before anything is timed
  every.modules = config::parse_modules("all");
  std::string perception = factory(every).description;
  if (o.perception == config::PerceptionKind::kSimulated) {
    perception += " — an ablation, not what semfuse runs by default";
  }
  const Frames frames = sort_frames(scene);
  Report r;
  write_header(scene, frames, perception, r);
  for (std::size_t c = 0; c < configs.size(); ++c) {
    for (const int t : o.threads) {
      bench_combination(scene, tax, frames, configs[c], o.combinations[c], t, factory, r);
    }
  }
  r.md +=
      "\n## Models (ms per call, one thread)\n\n| model | task | input | median | p95 |\n"
      "|---|---|---|---:|---:|\n";
  fmt::print("\n{:<34} {:<20} {:>10} {:>10}\n", "model", "task", "median ms", "p95 ms");
  time_simulated_models(frames, factory, o.model_repeats, r);
  r.timing_networks = true;
  if (o.real_models) time_network_models(o, tax, frames, r);
  write_comparison(o, r);
  return {std::move(r.json), std::move(r.md)};
}

}  // namespace semfuse::pipeline
