#include <spdlog/spdlog.h>

#include "semfuse/core/error.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/io/nuscenes.hpp"
#include "semfuse/io/sources.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"

namespace semfuse::io {
namespace fs = std::filesystem;

fs::path shipped_config_for(bool simulator_data) {
  return config_dir() / (simulator_data ? "default.yaml" : "real-networks.yaml");
}

std::unique_ptr<data::Source> open_source(const fs::path& dir, const std::string& format,
                                          const Taxonomy& taxonomy, const fs::path& sk_yaml) {
  if (format.empty() && is_nuscenes_root(dir)) {
    fail<InputError>(
        "'{}' is a nuScenes root (v1.0-*/ tables): convert a scene first with `semfuse import "
        "nuscenes --root {} --out SEQ`, then run on SEQ",
        dir.string(), dir.string());
  }
  if (format == "plain" || (format.empty() && fs::exists(dir / "rig.yaml"))) {
    spdlog::info("data layout: plain folder ({})",
                 format.empty() ? "detected from the folder: rig.yaml" : "as named");
    return make_plain_folder_source(dir);
  }
  const io::DatasetFormat f = format.empty() ? io::detect_format(dir) : io::parse_format(format);
  spdlog::info("data layout: {} ({})", io::format_name(f),
               format.empty() ? "detected from the folder" : "as named");
  switch (f) {
    case io::DatasetFormat::kKittiObject:
      return make_kitti_object_source(dir);
    case io::DatasetFormat::kKittiOdometry:
      return make_kitti_sequence_source(dir, taxonomy);
    case io::DatasetFormat::kSemanticKitti: {
      fs::path yaml = sk_yaml;
      if (yaml.empty()) {
        const fs::path guess =
            io::resolve_models_root() / "semantickitti_config" / "semantic-kitti.yaml";
        if (fs::exists(guess)) yaml = guess;
      }
      ensure<InputError>(!yaml.empty(),
                         "SemanticKITTI folder '{}': no semantic-kitti.yaml found (give "
                         "--semantic-kitti-yaml)",
                         dir.string());
      return make_kitti_sequence_source(dir, taxonomy, yaml);
    }
    case io::DatasetFormat::kSemfuseSequence:
      return make_sequence_folder_source(dir);
  }
  fail<InputError>("unsupported data format");
}

}  // namespace semfuse::io
