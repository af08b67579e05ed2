#include "semfuse/pipeline/models.hpp"

#include <fmt/format.h>

#include "semfuse/config/model_manifest.hpp"
#include "semfuse/core/error.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/perception/detector.hpp"
#include "semfuse/perception/image_segmenter.hpp"
#include "semfuse/perception/lidar_geometry.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"

namespace semfuse::pipeline {

namespace {

class NetLidar final : public data::LidarSegmentationModel {
 public:
  NetLidar(perception::LidarSegmenterConfig c, std::string name)
      : net_(std::move(c)), name_(std::move(name)) {}
  ClassProbabilities segment(const data::LidarScan& scan,
                             const data::RigCalibration& calib) override {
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

class NetImage final : public data::ImageSegmentationModel {
 public:
  NetImage(perception::ImageSegmenterConfig c, std::string name)
      : net_(std::move(c)), name_(std::move(name)) {}
  ProbabilityImage segment(const data::CameraFrame& image,
                           const data::CameraCalibration&) override {
    return net_.segment(image.image);
  }
  std::string name() const override { return name_; }

 private:
  perception::ImageSegmenter net_;
  std::string name_;
};

class NetDetector final : public data::DetectionModel {
 public:
  NetDetector(perception::DetectorConfig c, std::string name)
      : net_(std::move(c)), name_(std::move(name)) {}
  std::vector<Detection> detect(const data::CameraFrame& image,
                                const data::CameraCalibration&) override {
    return net_.detect(image.image);
  }
  std::string name() const override { return name_; }

 private:
  perception::Detector net_;
  std::string name_;
};

config::ModelManifest load(const std::string& path, config::ModelTask task,
                           const std::string& field, const std::filesystem::path& root,
                           const Taxonomy& taxonomy) {
  config::ModelManifest m = config::load_model_manifest(path, root, taxonomy);
  ensure<InputError>(m.task == task, "models.{}: manifest '{}' is a {} model, expected {}", field,
                     path, config::task_name(m.task), config::task_name(task));
  return m;
}

}  // namespace

data::PerceptionModels make_network_models(const config::PipelineConfig& cfg,
                                           const Taxonomy& taxonomy) {
  data::PerceptionModels pm;
  const auto& mc = cfg.models;
  const auto& mod = cfg.modules;
  const std::filesystem::path root = io::resolve_models_root(mc.models_root);
  std::vector<std::string> names;
  if (mod.lidar_segmentation && !mc.lidar_segmenter.empty()) {
    auto m = load(mc.lidar_segmenter, config::ModelTask::kLidarSegmentation, "lidar_segmenter",
                  root, taxonomy);
    pm.lidar = std::make_unique<NetLidar>(m.lidar_segmenter, m.name);
    names.push_back("lidar: " + m.name);
  }
  if (mod.image_segmentation && !mc.image_segmenter.empty()) {
    auto m = load(mc.image_segmenter, config::ModelTask::kImageSegmentation, "image_segmenter",
                  root, taxonomy);
    pm.image = std::make_unique<NetImage>(m.image_segmenter, m.name);
    names.push_back("image: " + m.name);
  }
  if (mod.rgb_detection && !mc.rgb_detector.empty()) {
    auto m = load(mc.rgb_detector, config::ModelTask::kDetection, "rgb_detector", root, taxonomy);
    pm.rgb_detector = std::make_unique<NetDetector>(m.detector, m.name);
    names.push_back("rgb boxes: " + m.name);
  }
  const std::string& thermal = mc.thermal_detector.empty() ? mc.rgb_detector : mc.thermal_detector;
  if (mod.thermal_detection && !thermal.empty()) {
    auto m = load(thermal, config::ModelTask::kDetection, "thermal_detector", root, taxonomy);
    pm.thermal_detector = std::make_unique<NetDetector>(m.detector, m.name);
    names.push_back("thermal boxes: " + m.name);
  }
  std::string joined;
  for (const auto& n : names) joined += (joined.empty() ? "" : ", ") + n;
  pm.description = "real networks (" + (joined.empty() ? std::string("none") : joined) + ")";
  return pm;
}

}  // namespace semfuse::pipeline
