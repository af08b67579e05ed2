// `semfuse bench`: the paper's Table II analogue on the default scene — for each module
// combination and thread count the sustained output rate and CPU load of the pipeline (offline,
// frames pre-rendered into memory so the simulator is not timed), and per model ms per call.

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <filesystem>
#include <opencv2/core.hpp>

#include "commands.hpp"
#include "semfuse/config/model_manifest.hpp"
#include "semfuse/config/pipeline_config.hpp"
#include "semfuse/eval/timing.hpp"
#include "semfuse/io/atomic_file.hpp"
#include "semfuse/io/json_writer.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/io/sources.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/perception/lidar_geometry.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"
#include "semfuse/pipeline/models.hpp"
#include "semfuse/pipeline/pipeline.hpp"
#include "semfuse/pipeline/simulated.hpp"
#include "semfuse/sim/simulator.hpp"
#include "semfuse/sim/simulator_source.hpp"

namespace semfuse::app {
namespace fs = std::filesystem;

namespace {

struct BenchOptions {
  std::string out = "semfuse-bench";
  double seconds = 4.0;
  std::uint64_t seed = 7;
  std::vector<std::string> combinations = {"lidar", "lidar,cloud,map",
                                           "image,detect,thermal,imagefusion",
                                           "image,detect,thermal,cloud,map", "all"};
  std::vector<int> threads = {1, 2};
  bool real_models = true;
  int model_repeats = 5;
  std::string models_root;
};

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

template <typename F>
std::vector<double> time_calls(int n, F&& f) {
  std::vector<double> v;
  for (int i = 0; i < n; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    f(i);
    v.push_back(ms_since(t0));
  }
  return v;
}

void run_bench(const BenchOptions& o) {
  const Taxonomy tax = io::default_taxonomy();
  cv::setNumThreads(1);
  sim::SimConfig sc;
  sc.seed = o.seed;
  sc.seconds = o.seconds;
  const sim::Simulator simulator(sc, tax);
  const auto tr = std::chrono::steady_clock::now();
  sim::SimulatorSourceOptions so;
  so.render_threads = 2;
  auto sim_source = sim::make_simulator_source(simulator, so);
  const auto messages = io::read_all(*sim_source);
  const double render_s = ms_since(tr) * 1e-3;
  spdlog::info("pre-rendered {} messages ({:.0f} s of data) in {:.1f} s", messages->size(),
               o.seconds, render_s);
  std::size_t scans = 0, rgb = 0;
  for (const auto& m : *messages) {
    scans += m.scan ? 1 : 0;
    rgb += m.image && simulator.calibration()
                              .cameras[*simulator.calibration().find_camera(m.image->camera)]
                              .kind == SensorKind::kRgb
               ? 1
               : 0;
  }
  io::Json j;
  j["scene"]["seconds"] = o.seconds;
  j["scene"]["seed"] = o.seed;
  j["scene"]["scans"] = scans;
  j["scene"]["rgb_frames"] = rgb;
  j["scene"]["messages"] = messages->size();
  j["perception"] = "simulated (sim::Simulated*), frames pre-rendered into memory";
  j["mode"] = "offline (every message processed; rate = sustained throughput)";
  std::string md = fmt::format(
      "# semfuse bench\n\nDefault scene, seed {}, {:.0f} s of data ({} scans, {} RGB frames); "
      "simulated perception; offline mode, frames pre-rendered into memory (rendering took {:.1f} "
      "s and is not timed). `rate_hz`: LiDAR scans (or RGB frames when no scan stage runs) "
      "processed per second of wall time; `cpu_percent`: whole-process CPU / wall (100 = one "
      "core).\n\n| modules | threads | rate (Hz) | CPU (%) | wall (s) "
      "|\n|---|---:|---:|---:|---:|\n",
      o.seed, o.seconds, scans, rgb, render_s);
  fmt::print("{:<36} {:>7} {:>10} {:>8} {:>8}\n", "modules", "threads", "rate Hz", "CPU %",
             "wall s");
  for (const auto& combo : o.combinations) {
    config::PipelineConfig cfg;
    try {
      cfg.modules = config::parse_modules(combo);
    } catch (const InputError& e) {
      throw UsageError(std::string("--combinations: ") + e.what());
    }
    cfg.eval.enabled = false;
    cfg.output.report = false;
    io::Json& cj = j["combinations"][combo];
    for (const int t : o.threads) {
      cfg.runtime.threads = t;
      auto models = pipeline::make_perception_models(cfg, tax, 0);
      auto src = io::make_memory_source(messages, sim_source->calibration(), simulator.trajectory(),
                                        "pre-rendered scene", true);
      pipeline::Pipeline p(cfg, tax, std::move(models));
      pipeline::RunOptions ro;
      ro.progress = false;
      const pipeline::RunSummary run = p.run(*src, {}, ro);
      const eval::RunReport& s = run.report;
      const bool scan_stage =
          cfg.modules.lidar_segmentation || cfg.modules.cloud_fusion || cfg.modules.map;
      const double outputs = static_cast<double>(scan_stage ? s.counts.scans : rgb);
      const double rate = s.timing.wall_s > 0 ? outputs / s.timing.wall_s : 0.0;
      io::Json& tj = cj["threads"][std::to_string(t)];
      tj["rate_hz"] = rate;
      tj["cpu_percent"] = s.timing.process_cpu_percent;
      tj["wall_s"] = s.timing.wall_s;
      tj["rate_unit"] = scan_stage ? "scans/s" : "rgb frames/s";
      tj["stages"] = eval::timing_to_json(s.timing.stages);
      fmt::print("{:<36} {:>7} {:>10.2f} {:>8.1f} {:>8.2f}\n", combo, t, rate,
                 s.timing.process_cpu_percent, s.timing.wall_s);
      md += fmt::format("| {} | {} | {:.2f} | {:.1f} | {:.2f} |\n", combo, t, rate,
                        s.timing.process_cpu_percent, s.timing.wall_s);
    }
  }

  // Per model: ms per call on one thread.
  md +=
      "\n## Models (ms per call, one thread)\n\n| model | task | input | median | p95 |\n"
      "|---|---|---|---:|---:|\n";
  fmt::print("\n{:<34} {:<20} {:>10} {:>10}\n", "model", "task", "median ms", "p95 ms");
  const auto record = [&](const std::string& name, const std::string& task,
                          const std::string& input, const std::vector<double>& ms) {
    io::Json& mj = j["models"][name];
    mj["task"] = task;
    mj["input"] = input;
    mj["ms_median"] = eval::quantile(ms, 0.5);
    mj["ms_p95"] = eval::quantile(ms, 0.95);
    mj["calls"] = ms.size();
    fmt::print("{:<34} {:<20} {:>10.2f} {:>10.2f}\n", name, task, eval::quantile(ms, 0.5),
               eval::quantile(ms, 0.95));
    md += fmt::format("| {} | {} | {} | {:.2f} | {:.2f} |\n", name, task, input,
                      eval::quantile(ms, 0.5), eval::quantile(ms, 0.95));
  };
  std::vector<const data::SourceMessage*> scan_msgs, rgb_msgs, thermal_msgs;
  const auto& cal = *sim_source->calibration();
  for (const auto& m : *messages) {
    if (m.scan) scan_msgs.push_back(&m);
    if (m.image) {
      const auto& cc = cal.cameras[*cal.find_camera(m.image->camera)];
      (cc.kind == SensorKind::kThermal ? thermal_msgs : rgb_msgs).push_back(&m);
    }
  }
  const int n = o.model_repeats;
  const auto cam_of = [&](const data::SourceMessage* m) -> const data::CameraCalibration& {
    return cal.cameras[*cal.find_camera(m->image->camera)];
  };
  {
    config::PipelineConfig cfg;
    auto sm = pipeline::make_simulated_perception(cfg, tax, 0);
    if (!scan_msgs.empty()) {
      record("simulated-lidar-segmenter", "lidar_segmentation", "OS0-128 scan",
             time_calls(n, [&](int i) {
               (void)sm.lidar->segment(
                   *scan_msgs[static_cast<std::size_t>(i) % scan_msgs.size()]->scan, cal);
             }));
    }
    if (!rgb_msgs.empty()) {
      const auto* m0 = rgb_msgs.front();
      record("simulated-image-segmenter", "image_segmentation",
             fmt::format("{}x{}", m0->image->image.cols, m0->image->image.rows),
             time_calls(n, [&](int i) {
               const auto* m = rgb_msgs[static_cast<std::size_t>(i) % rgb_msgs.size()];
               (void)sm.image->segment(*m->image, cam_of(m));
             }));
      record("simulated-detector", "detection", "GT boxes", time_calls(n, [&](int i) {
               const auto* m = rgb_msgs[static_cast<std::size_t>(i) % rgb_msgs.size()];
               (void)sm.rgb_detector->detect(*m->image, cam_of(m));
             }));
    }
  }
  if (o.real_models) {
    const fs::path models_dir = io::config_dir().parent_path() / "models";
    const fs::path root = io::resolve_models_root(o.models_root);
    std::vector<fs::path> manifests;
    if (fs::is_directory(models_dir)) {
      for (const auto& e : fs::directory_iterator(models_dir)) {
        if (e.path().extension() == ".yaml") manifests.push_back(e.path());
      }
    }
    std::sort(manifests.begin(), manifests.end());
    for (const auto& path : manifests) {
      try {
        config::PipelineConfig cfg;
        cfg.perception = config::PerceptionKind::kModels;
        cfg.models.models_root = root.string();
        const config::ModelManifest mf = config::load_model_manifest(path, root, tax);
        if (mf.task == config::ModelTask::kLidarSegmentation) {
          // Real LiDAR networks are timed on a real scan of the sensor they were trained for.
          const fs::path scan_file = root / "kitti_object_samples" / "velodyne" / "000002.bin";
          if (!fs::exists(scan_file)) {
            spdlog::warn("model {} not timed: no KITTI scan at {}", path.filename().string(),
                         scan_file.string());
            continue;
          }
          perception::LidarSegmenterConfig lc = mf.lidar_segmenter;
          const LidarModel hdl64 = LidarModel::velodyne_hdl64();
          if (!mf.lidar_projection_given) {
            lc.projection = perception::projection_for_lidar(hdl64, mf.lidar_input_height,
                                                             mf.lidar_input_width);
          }
          (void)perception::require_lidar_geometry(hdl64, lc);
          perception::LidarSegmenter net(lc);
          const PointCloud scan = io::read_kitti_velodyne(scan_file);
          (void)net.segment(scan);  // warm-up
          record(mf.name, "lidar_segmentation",
                 fmt::format("KITTI HDL-64 scan ({} pts) at {}x{}", scan.size(),
                             mf.lidar_input_height, mf.lidar_input_width),
                 time_calls(std::max(2, n / 2), [&](int) { (void)net.segment(scan); }));
          continue;
        }
        const bool thermal = mf.name.find("thermal") != std::string::npos;
        const auto& frames = thermal && !thermal_msgs.empty() ? thermal_msgs : rgb_msgs;
        if (frames.empty()) continue;
        const auto* m0 = frames.front();
        const std::string input_img =
            fmt::format("{}x{} image", m0->image->image.cols, m0->image->image.rows);
        if (mf.task == config::ModelTask::kDetection) {
          cfg.models.rgb_detector = path.string();
          cfg.modules = config::parse_modules("detect");
          auto pm = pipeline::make_perception_models(cfg, tax, 0);
          (void)pm.rgb_detector->detect(*m0->image, cam_of(m0));  // warm-up
          record(mf.name, "detection",
                 fmt::format("{} at {}x{}", input_img, mf.detector.input.width,
                             mf.detector.input.height),
                 time_calls(n, [&](int i) {
                   const auto* m = frames[static_cast<std::size_t>(i) % frames.size()];
                   (void)pm.rgb_detector->detect(*m->image, cam_of(m));
                 }));
        } else if (mf.task == config::ModelTask::kImageSegmentation) {
          cfg.models.image_segmenter = path.string();
          cfg.modules = config::parse_modules("image");
          auto pm = pipeline::make_perception_models(cfg, tax, 0);
          record(mf.name, "image_segmentation",
                 fmt::format("{} at {}x{}", input_img, mf.image_segmenter.input.width,
                             mf.image_segmenter.input.height),
                 time_calls(std::max(2, n / 2), [&](int i) {
                   const auto* m = frames[static_cast<std::size_t>(i) % frames.size()];
                   (void)pm.image->segment(*m->image, cam_of(m));
                 }));
        }
      } catch (const std::exception& e) {
        spdlog::warn("model {} not timed: {}", path.filename().string(), e.what());
      }
    }
  }
  const fs::path out(o.out);
  io::write_file_atomic(out / "bench.json", j.dump());
  io::write_file_atomic(out / "bench.md", md);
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
  cmd->add_option("--combinations", opt->combinations,
                  "Module combinations (each a comma list like lidar,cloud,map)")
      ->delimiter(';')
      ->capture_default_str();
  cmd->add_option("--threads", opt->threads, "Pipeline thread counts to run")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  cmd->add_option("--model-repeats", opt->model_repeats, "Calls per model")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  cmd->add_flag("!--no-real-models", opt->real_models, "Skip timing the real networks");
  cmd->add_option("--models-root", opt->models_root, "Folder with the model files");
  cmd->callback([opt] { run_bench(*opt); });
}

}  // namespace semfuse::app
