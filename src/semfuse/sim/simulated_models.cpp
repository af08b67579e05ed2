#include "semfuse/sim/simulated_models.hpp"

#include "semfuse/core/error.hpp"
#include "semfuse/sim/perception.hpp"

namespace semfuse::sim {

namespace {

class SimLidar final : public data::LidarSegmentationModel {
 public:
  SimLidar(SimulatedLidarSegmenterConfig c, const Taxonomy& t)
      : name_(c.adapted_normalisation ? "simulated LiDAR net (adapted normalisation)"
                                      : "simulated LiDAR net (unadapted normalisation)"),
        m_(std::move(c), t) {}
  ClassProbabilities segment(const data::LidarScan& scan, const data::RigCalibration&) override {
    ensure<InputError>(scan.gt_labels.size() == scan.cloud.size(),
                       "simulated LiDAR segmentation needs ground-truth point labels (scan {} has "
                       "none): use --perception models on real data",
                       scan.index);
    return m_.segment(scan.cloud, scan.gt_labels);
  }
  std::string name() const override { return name_; }

 private:
  std::string name_;
  SimulatedLidarSegmenter m_;
};

class SimImage final : public data::ImageSegmentationModel {
 public:
  SimImage(SimulatedImageSegmenterConfig c, const Taxonomy& t) : m_(std::move(c), t) {}
  ProbabilityImage segment(const data::CameraFrame& image,
                           const data::CameraCalibration&) override {
    ensure<InputError>(!image.gt_labels.empty(),
                       "simulated image segmentation needs ground-truth label images ({} frame {} "
                       "has none): use --perception models on real data",
                       image.camera, image.index);
    return m_.segment(image.gt_labels, image.stamp);
  }
  std::string name() const override { return "simulated image net"; }

 private:
  SimulatedImageSegmenter m_;
};

class SimDetector final : public data::DetectionModel {
 public:
  SimDetector(SimulatedDetectorConfig c, const Taxonomy& t, std::string name)
      : m_(std::move(c), t), name_(std::move(name)) {}
  std::vector<Detection> detect(const data::CameraFrame& image,
                                const data::CameraCalibration& cc) override {
    return m_
        .detect(image.gt_boxes, cc.camera.width(), cc.camera.height(), image.stamp, image.camera)
        .detections;
  }
  std::string name() const override { return name_; }

 private:
  SimulatedDetector m_;
  std::string name_;
};

}  // namespace

data::PerceptionModels make_simulated_models(SimPerceptionConfig pc,
                                             const SimulatedModules& modules,
                                             const Taxonomy& taxonomy, std::uint64_t seed) {
  if (seed != 0) {
    // Different runs of the demo (other seeds) get other perception noise too.
    pc.lidar_segmenter.seed += seed * 1000;
    pc.image_segmenter.seed += seed * 1000;
    pc.rgb_detector.seed += seed * 1000;
    pc.thermal_detector.seed += seed * 1000;
  }
  data::PerceptionModels m;
  const SimulatedModules& mod = modules;
  if (mod.lidar) {
    m.lidar = std::make_unique<SimLidar>(pc.lidar_segmenter, taxonomy);
    // The paper's observation: without normalisation adapted to the OS0's 90° field of view the
    // net mislabels the upper part of the scan. Evaluated alongside, never fused.
    SimulatedLidarSegmenterConfig other = pc.lidar_segmenter;
    other.adapted_normalisation = !other.adapted_normalisation;
    m.lidar_reference = std::make_unique<SimLidar>(other, taxonomy);
  }
  if (mod.image) m.image = std::make_unique<SimImage>(pc.image_segmenter, taxonomy);
  if (mod.rgb_detector) {
    m.rgb_detector = std::make_unique<SimDetector>(pc.rgb_detector, taxonomy, "simulated detector");
  }
  if (mod.thermal_detector) {
    m.thermal_detector =
        std::make_unique<SimDetector>(pc.thermal_detector, taxonomy, "simulated thermal detector");
  }
  m.description =
      "SIMULATED perception (the simulator's error models applied to ground truth, "
      "sim::Simulated*; not neural networks)";
  return m;
}

}  // namespace semfuse::sim
