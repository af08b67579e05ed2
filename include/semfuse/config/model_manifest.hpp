#pragma once
/// Model manifests (models/*.yaml): one YAML file per network that says where its files are,
/// how to feed it, how to decode its outputs and how its classes map into the taxonomy. The format
/// is documented in docs/perception.md and in the comments of the shipped manifests.

#include <filesystem>
#include <string>

#include "semfuse/core/taxonomy.hpp"
#include "semfuse/perception/model_config.hpp"

namespace semfuse::config {

/// What a manifest's network does.
enum class ModelTask { kDetection, kImageSegmentation, kLidarSegmentation };

/// A parsed manifest; exactly the config of `task` is filled in.
struct ModelManifest {
  std::string path;  ///< the manifest file
  std::string name;
  std::string description;
  ModelTask task = ModelTask::kDetection;
  perception::DetectorConfig detector;
  perception::ImageSegmenterConfig image_segmenter;
  perception::LidarSegmenterConfig lidar_segmenter;
  /// kLidarSegmentation: projection rows and columns the network was exported for.
  int lidar_input_height = 64, lidar_input_width = 2048;
  bool lidar_projection_given = false;  ///< the manifest fixes the projection (else per sensor)
};

/// Where exports generated from the shared weights are written (scripts/export_mininet3d.py, run
/// by the build): $SEMFUSE_GENERATED_MODELS_ROOT, else build/models in the repository. A model
/// file that is not under the models root is looked for here.
[[nodiscard]] std::filesystem::path generated_models_root();

/// Reads a manifest; model files are resolved under `models_root`, label-mapping files relative to
/// the manifest's folder. Missing files name the manifest, the field and the path tried.
[[nodiscard]] ModelManifest load_model_manifest(const std::filesystem::path& path,
                                                const std::filesystem::path& models_root,
                                                const Taxonomy& taxonomy);

/// Name of a task as written in manifests ("detection", "image_segmentation", ...).
[[nodiscard]] const char* task_name(ModelTask task);

}  // namespace semfuse::config
