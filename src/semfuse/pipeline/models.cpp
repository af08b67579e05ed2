#include "semfuse/pipeline/models.hpp"

#include <fmt/format.h>

#include "semfuse/core/error.hpp"
#include "semfuse/io/model_manifest.hpp"
#include "semfuse/perception/detector.hpp"
#include "semfuse/perception/image_segmenter.hpp"
#include "semfuse/perception/lidar_geometry.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"
#include "semfuse/pipeline/models_sim.hpp"

namespace semfuse::pipeline {

namespace {

class NetLidar final : public LidarSegmentationModel {
 public:
  NetLidar(perception::LidarSegmenterConfig c, std::string name)
      : net_(std::move(c)), name_(std::move(name)) {}
  ClassProbabilities segment(const SequenceScan& scan, const SequenceCalibration& calib) override {
    // A network trained on another sensor's geometry is refused (lidar_geometry.hpp).
    if (!geometry_checked_) (void)perception::require_lidar_geometry(calib.lidar, net_.config());
    geometry_checked_ = true;
    return net_.segment(scan.cloud);
  }
  std::string name() const override { return name_; }

 private:
  perception::LidarSegmenter net_;
  std::string name_;
  bool geometry_checked_ = false;
};

class NetImage final : public ImageSegmentationModel {
 public:
  NetImage(perception::ImageSegmenterConfig c, std::string name)
      : net_(std::move(c)), name_(std::move(name)) {}
  ProbabilityImage segment(const SequenceImage& image, const CameraCalibration&) override {
    return net_.segment(image.image);
  }
  std::string name() const override { return name_; }

 private:
  perception::ImageSegmenter net_;
  std::string name_;
};

class NetDetector final : public DetectionModel {
 public:
  NetDetector(perception::DetectorConfig c, std::string name)
      : net_(std::move(c)), name_(std::move(name)) {}
  std::vector<Detection> detect(const SequenceImage& image, const CameraCalibration&) override {
    return net_.detect(image.image);
  }
  std::string name() const override { return name_; }

 private:
  perception::Detector net_;
  std::string name_;
};

io::ModelManifest load(const std::string& path, io::ModelTask task, const std::string& field,
                       const std::filesystem::path& root, const Taxonomy& taxonomy) {
  io::ModelManifest m = io::load_model_manifest(path, root, taxonomy);
  ensure<InputError>(m.task == task, "models.{}: manifest '{}' is a {} model, expected {}", field,
                     path, io::task_name(m.task), io::task_name(task));
  return m;
}

}  // namespace

PerceptionModels make_perception_models(const io::PipelineConfig& config, const Taxonomy& taxonomy,
                                        std::uint64_t seed) {
  if (config.perception == io::PerceptionKind::kSimulated) {
    return make_simulated_models(config, taxonomy, seed);
  }
  PerceptionModels pm;
  const auto& mc = config.models;
  const auto& mod = config.modules;
  const std::filesystem::path root = io::resolve_models_root(mc.models_root);
  std::vector<std::string> names;
  if (mod.lidar_segmentation && !mc.lidar_segmenter.empty()) {
    auto m = load(mc.lidar_segmenter, io::ModelTask::kLidarSegmentation, "lidar_segmenter", root,
                  taxonomy);
    pm.lidar = std::make_unique<NetLidar>(m.lidar_segmenter, m.name);
    names.push_back("lidar: " + m.name);
  }
  if (mod.image_segmentation && !mc.image_segmenter.empty()) {
    auto m = load(mc.image_segmenter, io::ModelTask::kImageSegmentation, "image_segmenter", root,
                  taxonomy);
    pm.image = std::make_unique<NetImage>(m.image_segmenter, m.name);
    names.push_back("image: " + m.name);
  }
  if (mod.rgb_detection && !mc.rgb_detector.empty()) {
    auto m = load(mc.rgb_detector, io::ModelTask::kDetection, "rgb_detector", root, taxonomy);
    pm.rgb_detector = std::make_unique<NetDetector>(m.detector, m.name);
    names.push_back("rgb boxes: " + m.name);
  }
  const std::string& thermal = mc.thermal_detector.empty() ? mc.rgb_detector : mc.thermal_detector;
  if (mod.thermal_detection && !thermal.empty()) {
    auto m = load(thermal, io::ModelTask::kDetection, "thermal_detector", root, taxonomy);
    pm.thermal_detector = std::make_unique<NetDetector>(m.detector, m.name);
    names.push_back("thermal boxes: " + m.name);
  }
  std::string joined;
  for (const auto& n : names) joined += (joined.empty() ? "" : ", ") + n;
  pm.description = "real networks (" + (joined.empty() ? std::string("none") : joined) + ")";
  return pm;
}

}  // namespace semfuse::pipeline
