// `semfuse segment`: runs one image-segmentation manifest on one image; writes the label PNG
// (8-bit taxonomy indices) and a colour overlay.

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "commands.hpp"
#include "semfuse/config/model_manifest.hpp"
#include "semfuse/io/image_io.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/perception/image_segmenter.hpp"

namespace semfuse::app {

namespace {

struct SegmentOptions {
  std::string model;
  std::string image;
  std::string labels_out;
  std::string overlay_out;
  std::string models_root;
  int threads = 1;
};

void run_segment(const SegmentOptions& opt) {
  const Taxonomy taxonomy = io::default_taxonomy();
  const config::ModelManifest manifest =
      config::load_model_manifest(opt.model, io::resolve_models_root(opt.models_root), taxonomy);
  if (manifest.task != config::ModelTask::kImageSegmentation) {
    throw UsageError(
        fmt::format("{}: task is '{}', 'semfuse segment' needs an image_segmentation "
                    "model",
                    opt.model, config::task_name(manifest.task)));
  }
  // OpenCV's thread pool is process-wide: the front-end sets it (the library never does).
  cv::setNumThreads(opt.threads);
  perception::ImageSegmenter segmenter(manifest.image_segmenter);
  const cv::Mat image = io::read_image(opt.image, cv::IMREAD_UNCHANGED);
  const auto t0 = std::chrono::steady_clock::now();
  const ProbabilityImage probs = segmenter.segment(image);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const std::vector<Label> labels = probs.argmax();
  const cv::Mat label_mat = io::labels_to_mat(labels, probs.width(), probs.height());

  fmt::print("{} on {} ({}x{}): {}x{} labels in {:.1f} ms\n", manifest.name, opt.image, image.cols,
             image.rows, probs.width(), probs.height(), ms);
  std::vector<std::size_t> counts(taxonomy.size(), 0);
  for (Label l : labels) ++counts[l];
  fmt::print("  {:<14} {:>7}\n", "class", "pixels");
  for (std::size_t c = 0; c < taxonomy.size(); ++c) {
    if (counts[c] == 0) continue;
    fmt::print("  {:<14} {:>6.1f}%\n", taxonomy[c].name,
               100.0 * static_cast<double>(counts[c]) / static_cast<double>(labels.size()));
  }
  if (!opt.labels_out.empty()) {
    io::write_png(opt.labels_out, label_mat);
    spdlog::info("wrote {}", opt.labels_out);
  }
  if (!opt.overlay_out.empty()) {
    cv::Mat base = perception::to_bgr8(image, opt.image);
    if (base.cols != label_mat.cols || base.rows != label_mat.rows) {
      cv::resize(base, base, label_mat.size());
    }
    io::write_png(opt.overlay_out, io::overlay_labels(base, label_mat, taxonomy));
    spdlog::info("wrote {}", opt.overlay_out);
  }
}

}  // namespace

void add_segment_command(CLI::App& app) {
  auto opt = std::make_shared<SegmentOptions>();
  CLI::App* cmd = app.add_subcommand(
      "segment", "Run one image-segmentation model (models/*.yaml) on one image");
  cmd->add_option("--model", opt->model, "Segmentation manifest (e.g. models/enet-cityscapes.yaml)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--image", opt->image, "Image file")->required()->check(CLI::ExistingFile);
  cmd->add_option("--labels", opt->labels_out,
                  "Write the label image (8-bit taxonomy indices, PNG)");
  cmd->add_option("--overlay", opt->overlay_out, "Write a colour overlay (PNG)");
  cmd->add_option("--models-root", opt->models_root,
                  "Folder the manifest's model files are relative to (default: "
                  "$SEMFUSE_MODELS_ROOT, else ../shared/data next to the repository)");
  cmd->add_option("--threads", opt->threads, "OpenCV inference threads (default 1)")
      ->check(CLI::Range(1, 256));
  cmd->callback([opt] { run_segment(*opt); });
}

}  // namespace semfuse::app
