// `semfuse detect`: runs one detector manifest on one image (RGB, or 8-bit thermal) and prints a
// table; optionally writes the detections as JSON and an overlay PNG.

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "commands.hpp"
#include "semfuse/config/model_manifest.hpp"
#include "semfuse/io/atomic_file.hpp"
#include "semfuse/io/image_io.hpp"
#include "semfuse/io/json_writer.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/perception/detector.hpp"

namespace semfuse::app {

namespace {

struct DetectOptions {
  std::string model;
  std::string image;
  std::string json_out;
  std::string overlay_out;
  std::string models_root;
  std::string input_size;  // "WxH"
  float score_threshold = -1.f;
  int threads = 1;
};

void run_detect(const DetectOptions& opt) {
  const Taxonomy taxonomy = io::default_taxonomy();
  config::ModelManifest manifest =
      config::load_model_manifest(opt.model, io::resolve_models_root(opt.models_root), taxonomy);
  if (manifest.task != config::ModelTask::kDetection) {
    throw UsageError(fmt::format("{}: task is '{}', 'semfuse detect' needs a detection model",
                                 opt.model, config::task_name(manifest.task)));
  }
  perception::DetectorConfig cfg = manifest.detector;
  if (opt.score_threshold > 0.f) cfg.score_threshold = opt.score_threshold;
  int in_w = 0, in_h = 0;
  if (!opt.input_size.empty()) {
    char x = 0;
    if (std::sscanf(opt.input_size.c_str(), "%d%c%d", &in_w, &x, &in_h) != 3 || x != 'x') {
      throw UsageError(
          fmt::format("--input-size '{}': expected WIDTHxHEIGHT, e.g. 832x256", opt.input_size));
    }
  }
  // OpenCV's thread pool is process-wide: the front-end sets it (the library never does).
  cv::setNumThreads(opt.threads);
  perception::Detector detector(std::move(cfg));
  if (in_w > 0) detector.set_input_size(in_w, in_h);

  const cv::Mat image = io::read_image(opt.image, cv::IMREAD_UNCHANGED);
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<Detection> dets = detector.detect(image);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();

  fmt::print("{} on {} ({}x{}, {} channel{}), input {}x{}: {} detection{} in {:.1f} ms\n",
             manifest.name, opt.image, image.cols, image.rows, image.channels(),
             image.channels() == 1 ? "" : "s", detector.config().input.width,
             detector.config().input.height, dets.size(), dets.size() == 1 ? "" : "s", ms);
  if (!dets.empty()) {
    fmt::print("  {:<10} {:<14} {:>6}  {:>7} {:>7} {:>7} {:>7}\n", "label", "native", "score", "x0",
               "y0", "x1", "y1");
  }
  for (const Detection& d : dets) {
    fmt::print("  {:<10} {:<14} {:>6.3f}  {:>7.1f} {:>7.1f} {:>7.1f} {:>7.1f}\n",
               taxonomy[d.label].name, d.native_name, d.score, d.box.x0, d.box.y0, d.box.x1,
               d.box.y1);
  }

  if (!opt.json_out.empty()) {
    // Scores to 4 decimals and boxes to 1/100 px: enough for any check, and stable diffs.
    const auto rounded = [](double v, double scale) { return std::round(v * scale) / scale; };
    io::Json doc = io::Json::object();
    doc["image"] = opt.image;
    doc["width"] = image.cols;
    doc["height"] = image.rows;
    io::Json list = io::Json::array();
    for (const Detection& d : dets) {
      io::Json det = io::Json::object();
      det["label"] = taxonomy[d.label].name;
      det["native_label"] = d.native_name;
      det["score"] = rounded(d.score, 1e4);
      io::Json box = io::Json::array();
      for (float v : {d.box.x0, d.box.y0, d.box.x1, d.box.y1}) box.push_back(rounded(v, 1e2));
      det["box"] = std::move(box);
      list.push_back(std::move(det));
    }
    doc["detections"] = std::move(list);
    io::write_file_atomic(opt.json_out, doc.dump(-1) + "\n");
    spdlog::info("wrote {}", opt.json_out);
  }
  if (!opt.overlay_out.empty()) {
    cv::Mat canvas = perception::to_bgr8(image, opt.image).clone();
    io::draw_detections(canvas, dets, taxonomy);
    io::write_png(opt.overlay_out, canvas);
    spdlog::info("wrote {}", opt.overlay_out);
  }
}

}  // namespace

void add_detect_command(CLI::App& app) {
  auto opt = std::make_shared<DetectOptions>();
  CLI::App* cmd = app.add_subcommand(
      "detect", "Run one detector (models/*.yaml) on one RGB or 8-bit thermal image");
  cmd->add_option("--model", opt->model, "Detector manifest (e.g. models/yolo-fastest-1.1.yaml)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--image", opt->image, "Image file (colour, or 8-bit gray thermal)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--json", opt->json_out, "Write the detections as JSON to this file");
  cmd->add_option("--overlay", opt->overlay_out, "Write the image with boxes drawn (PNG)");
  cmd->add_option("--models-root", opt->models_root,
                  "Folder the manifest's model files are relative to (default: "
                  "$SEMFUSE_MODELS_ROOT, else ../shared/data next to the repository)");
  cmd->add_option("--input-size", opt->input_size,
                  "Network input WIDTHxHEIGHT (multiples of 32; Darknet YOLO models only)");
  cmd->add_option("--score-threshold", opt->score_threshold,
                  "Minimum detection score (default: the manifest's)")
      ->check(CLI::Range(0.001f, 0.999f));
  cmd->add_option("--threads", opt->threads, "OpenCV inference threads (default 1)")
      ->check(CLI::Range(1, 256));
  cmd->callback([opt] { run_detect(*opt); });
}

}  // namespace semfuse::app
