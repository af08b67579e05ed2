#include "semfuse/pipeline/models_sim.hpp"

#include "semfuse/core/error.hpp"
#include "semfuse/io/sim_config.hpp"
#include "semfuse/sim/perception.hpp"

namespace semfuse::pipeline {

namespace {

class SimLidar final : public LidarSegmentationModel {
 public:
  SimLidar(sim::SimulatedLidarSegmenterConfig c, const Taxonomy& t)
      : name_(c.adapted_normalisation ? "simulated LiDAR net (adapted normalisation)"
                                      : "simulated LiDAR net (unadapted normalisation)"),
        m_(std::move(c), t) {}
  ClassProbabilities segment(const SequenceScan& scan, const SequenceCalibration&) override {
    ensure<InputError>(scan.gt_labels.size() == scan.cloud.size(),
                       "simulated LiDAR segmentation needs ground-truth point labels (scan {} has "
                       "none): use --perception models on real data",
                       scan.index);
    return m_.segment(scan.cloud, scan.gt_labels);
  }
  std::string name() const override { return name_; }

 private:
  std::string name_;
  sim::SimulatedLidarSegmenter m_;
};

class SimImage final : public ImageSegmentationModel {
 public:
  SimImage(sim::SimulatedImageSegmenterConfig c, const Taxonomy& t) : m_(std::move(c), t) {}
  ProbabilityImage segment(const SequenceImage& image, const CameraCalibration&) override {
    ensure<InputError>(!image.gt_labels.empty(),
                       "simulated image segmentation needs ground-truth label images ({} frame {} "
                       "has none): use --perception models on real data",
                       image.camera, image.index);
    return m_.segment(image.gt_labels, image.stamp);
  }
  std::string name() const override { return "simulated image net"; }

 private:
  sim::SimulatedImageSegmenter m_;
};

class SimDetector final : public DetectionModel {
 public:
  SimDetector(sim::SimulatedDetectorConfig c, const Taxonomy& t, std::string name)
      : m_(std::move(c), t), name_(std::move(name)) {}
  std::vector<Detection> detect(const SequenceImage& image, const CameraCalibration& cc) override {
    return m_
        .detect(image.gt_boxes, cc.camera.width(), cc.camera.height(), image.stamp, image.camera)
        .detections;
  }
  std::string name() const override { return name_; }

 private:
  sim::SimulatedDetector m_;
  std::string name_;
};

}  // namespace

PerceptionModels make_simulated_models(const io::PipelineConfig& config, const Taxonomy& taxonomy,
                                       std::uint64_t seed) {
  sim::SimPerceptionConfig pc;
  if (!config.sim_perception_config.empty()) {
    pc = io::load_sim_perception_config(config.sim_perception_config);
  }
  if (seed != 0) {
    // Different runs of the demo (other seeds) get other perception noise too.
    pc.lidar_segmenter.seed += seed * 1000;
    pc.image_segmenter.seed += seed * 1000;
    pc.rgb_detector.seed += seed * 1000;
    pc.thermal_detector.seed += seed * 1000;
  }
  PerceptionModels m;
  const auto& mod = config.modules;
  if (mod.lidar_segmentation) {
    m.lidar = std::make_unique<SimLidar>(pc.lidar_segmenter, taxonomy);
    // The paper's observation: without normalisation adapted to the OS0's 90° field of view the
    // net mislabels the upper part of the scan. Evaluated alongside, never fused.
    sim::SimulatedLidarSegmenterConfig other = pc.lidar_segmenter;
    other.adapted_normalisation = !other.adapted_normalisation;
    m.lidar_reference = std::make_unique<SimLidar>(other, taxonomy);
  }
  if (mod.image_segmentation) m.image = std::make_unique<SimImage>(pc.image_segmenter, taxonomy);
  if (mod.rgb_detection) {
    m.rgb_detector = std::make_unique<SimDetector>(pc.rgb_detector, taxonomy, "simulated detector");
  }
  if (mod.thermal_detection) {
    m.thermal_detector =
        std::make_unique<SimDetector>(pc.thermal_detector, taxonomy, "simulated thermal detector");
  }
  m.description =
      "SIMULATED perception (the simulator's error models applied to ground truth, "
      "sim::Simulated*; not neural networks)";
  return m;
}

}  // namespace semfuse::pipeline
