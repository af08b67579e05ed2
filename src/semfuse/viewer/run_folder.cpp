#include "semfuse/viewer/run_folder.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <fstream>
#include <sstream>

#include "semfuse/core/error.hpp"
#include "semfuse/map/semantic_map.hpp"
#include "semfuse/viewer/viewer_sink.hpp"

namespace semfuse::viewer {
namespace fs = std::filesystem;

namespace {

std::string read_bytes(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  ensure<InputError>(in.good(), "cannot read '{}'", file.string());
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::optional<map::SemanticMap> load_map(const fs::path& file, const Taxonomy& tax) {
  if (!fs::exists(file)) return std::nullopt;
  map::SemanticMap m(map::MapConfig{}, tax.size());
  std::ifstream in(file, std::ios::binary);
  m.load(in, tax.fingerprint(), file.string());
  ensure<InputError>(m.num_classes() == tax.size(),
                     "map file '{}': {} classes, taxonomy '{}' has {}", file.string(),
                     m.num_classes(), tax.name(), tax.size());
  return m;
}

/// The newest overlay of each camera folder (frame ids sort by name), cameras by name.
std::size_t load_overlays(const fs::path& images, ViewerState& state) {
  if (!fs::is_directory(images)) return 0;
  std::vector<fs::path> cameras;
  for (const auto& e : fs::directory_iterator(images)) {
    if (e.is_directory()) cameras.push_back(e.path());
  }
  std::sort(cameras.begin(), cameras.end());
  std::size_t shown = 0;
  for (const fs::path& cam : cameras) {
    std::optional<fs::path> newest;
    for (const auto& e : fs::directory_iterator(cam)) {
      const std::string name = e.path().filename().string();
      if (!e.is_regular_file() || !name.ends_with("_overlay.png")) continue;
      if (!newest || e.path().filename() > newest->filename()) newest = e.path();
    }
    if (!newest) continue;
    EncodedImage image;
    image.camera = cam.filename().string();
    const std::string name = newest->filename().string();
    image.id = name.substr(0, name.size() - std::string_view("_overlay.png").size());
    image.mime = "image/png";
    image.bytes = std::make_shared<const std::string>(read_bytes(*newest));
    state.set_image(shown++, std::move(image));
  }
  return shown;
}

double number(const YAML::Node& n, const char* key, const fs::path& file) {
  try {
    return n[key] ? n[key].as<double>() : 0.0;
  } catch (const YAML::Exception&) {
    fail<InputError>("'{}': field {} is not a number", file.string(), key);
  }
}

/// The stage table of metrics.json (timing.stages, timing.wall_s).
bool load_metrics(const fs::path& file, ViewerState& state) {
  if (!fs::exists(file)) return false;
  YAML::Node root;
  try {
    root = YAML::LoadFile(file.string());
  } catch (const YAML::Exception& e) {
    fail<InputError>("'{}': not valid JSON ({})", file.string(), e.what());
  }
  const YAML::Node timing = root["timing"];
  std::vector<eval::StageTiming> stages;
  if (timing && timing["stages"] && timing["stages"].IsMap()) {
    for (const auto& kv : timing["stages"]) {
      eval::StageTiming s;
      s.name = kv.first.as<std::string>();
      const YAML::Node& v = kv.second;
      s.processed = static_cast<std::uint64_t>(number(v, "processed", file));
      s.drops = static_cast<std::uint64_t>(number(v, "drops", file));
      s.failures = static_cast<std::uint64_t>(number(v, "failures", file));
      s.rate_hz = number(v, "rate_hz", file);
      s.latency_ms_median = number(v, "latency_ms_median", file);
      s.latency_ms_p95 = number(v, "latency_ms_p95", file);
      s.cpu_percent = number(v, "cpu_percent", file);
      s.cpu_ms_per_item = number(v, "cpu_ms_per_item", file);
      stages.push_back(s);
    }
  }
  state.set_stages(std::move(stages), timing ? number(timing, "wall_s", file) : 0.0);
  return true;
}

}  // namespace

std::unique_ptr<ViewerState> open_run_folder(const fs::path& dir, const Taxonomy& taxonomy) {
  ensure<InputError>(fs::is_directory(dir), "'{}' is not a folder", dir.string());
  const std::optional<map::SemanticMap> m = load_map(dir / "map.semfuse-map", taxonomy);
  const double voxel_size_m = m ? m->config().voxel_size_m : map::MapConfig{}.voxel_size_m;
  auto state = std::make_unique<ViewerState>(taxonomy, voxel_size_m, dir.string());
  if (m) state->replace_voxels(map_samples(*m));
  const std::size_t overlays = load_overlays(dir / "images", *state);
  const bool metrics = load_metrics(dir / "metrics.json", *state);
  ensure<InputError>(m || overlays > 0 || metrics,
                     "'{}' holds no run output (map.semfuse-map, images/*/*_overlay.png, "
                     "metrics.json): is it the --out folder of semfuse run or demo?",
                     dir.string());
  state->set_finished();
  return state;
}

}  // namespace semfuse::viewer
