// `semfuse import nuscenes`: converts one scene of a nuScenes v1.0 root (the devkit's JSON tables,
// samples/, sweeps/) into a semfuse sequence folder that `semfuse run --data` reads.

#include <fmt/format.h>

#include "commands.hpp"
#include "semfuse/io/nuscenes.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"

namespace semfuse::app {

namespace {

struct ImportOptions {
  std::string root;
  std::string scene;
  std::string out;
  std::string mapping;
};

void run_import_nuscenes(const ImportOptions& o) {
  io::NuScenesImportOptions io_opt;
  io_opt.root = o.root;
  io_opt.scene = o.scene;
  io_opt.out = o.out;
  io_opt.mapping = o.mapping.empty() ? io::config_dir() / "mappings" / "nuscenes.yaml"
                                     : std::filesystem::path(o.mapping);
  const io::NuScenesImportSummary s = io::import_nuscenes(io_opt, io::default_taxonomy());
  const std::string which =
      o.scene.empty() && s.scenes_in_root > 1
          ? fmt::format(" (the first of {} scenes; --scene NAME picks another)", s.scenes_in_root)
          : std::string();
  fmt::print(
      "nuScenes scene {}{}: {} LiDAR key frames, {} images of {} cameras, {} annotations "
      "({} of classes the mapping drops)\nSequence in {} (semfuse run --data {} --out OUT)\n",
      s.scene, which, s.scans, s.images, s.cameras, s.boxes, s.unmapped_boxes, o.out, o.out);
}

}  // namespace

void add_import_command(CLI::App& app) {
  CLI::App* cmd =
      app.add_subcommand("import", "Convert a public dataset into a semfuse sequence folder");
  cmd->require_subcommand(1);
  auto opt = std::make_shared<ImportOptions>();
  CLI::App* nu = cmd->add_subcommand(
      "nuscenes",
      "One scene of a nuScenes v1.0 root (v1.0-*/ tables, samples/): the LIDAR_TOP key frames, "
      "the six cameras, ego poses (docs/own-data.md)");
  nu->add_option("--root", opt->root, "nuScenes root (holds v1.0-mini/ or v1.0-trainval/)")
      ->required()
      ->check(CLI::ExistingDirectory);
  nu->add_option("--scene", opt->scene, "Scene name, e.g. scene-0061 (default: the first)");
  nu->add_option("--out", opt->out, "Sequence folder to write")->required();
  nu->add_option("--mapping", opt->mapping,
                 "nuScenes category -> taxonomy mapping (default configs/mappings/nuscenes.yaml)")
      ->check(CLI::ExistingFile);
  nu->callback([opt] { run_import_nuscenes(*opt); });
}

}  // namespace semfuse::app
