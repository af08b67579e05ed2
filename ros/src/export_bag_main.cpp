// semfuse-export-bag: a data folder (semfuse sequence from `semfuse sim`, plain folder, KITTI
// odometry / SemanticKITTI) as a rosbag with the topics of a real UAV (docs/ros.md). `semfuse
// export-bag` runs this program, so that the semfuse command itself links no ROS.

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>

#include "bag_export.hpp"
#include "semfuse/io/sources.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "tool_main.hpp"

namespace {

struct Options {
  std::string data, out, format, semantic_kitti_yaml, taxonomy;
  double seconds = 0.0;
  bool no_label_images = false, no_compression = false;
};

void add_options(CLI::App& app, Options& o) {
  app.add_option("data", o.data,
                 "Data folder: semfuse sequence (semfuse sim), plain folder "
                 "(rig.yaml), KITTI odometry or SemanticKITTI sequence")
      ->required()
      ->check(CLI::ExistingDirectory);
  app.add_option("out", o.out, "The rosbag to write (replaced atomically)")->required();
  app.add_option("--format", o.format, "Data format (default: detected from the folder)")
      ->check(
          CLI::IsMember({"semfuse", "plain", "kitti-object", "kitti-odometry", "semantic-kitti"}));
  app.add_option("--semantic-kitti-yaml", o.semantic_kitti_yaml,
                 "semantic-kitti.yaml learning map for SemanticKITTI labels");
  app.add_option("--taxonomy", o.taxonomy, "Taxonomy YAML of the labels (default: uav15)")
      ->check(CLI::ExistingFile);
  app.add_option("--seconds", o.seconds, "Export only this many seconds of data (0 = all)")
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--no-label-images", o.no_label_images,
               "Leave out the ground-truth label images of simulated cameras");
  app.add_flag("--no-compression", o.no_compression, "Uncompressed chunks (default LZ4)");
}

int run(const Options& o) {
  const semfuse::Taxonomy taxonomy =
      o.taxonomy.empty() ? semfuse::io::default_taxonomy() : semfuse::io::load_taxonomy(o.taxonomy);
  auto source = semfuse::io::open_source(o.data, o.format, taxonomy, o.semantic_kitti_yaml);
  spdlog::info("data: {}", source->description());
  semfuse::ros1::BagExportOptions bo;
  bo.out = o.out;
  bo.lz4 = !o.no_compression;
  bo.label_images = !o.no_label_images;
  bo.max_seconds = o.seconds;
  const semfuse::ros1::BagExportSummary s = semfuse::ros1::export_bag(*source, bo);
  fmt::print("wrote {}: {:.1f} s, {} scans ({} with labels), {} images, {} poses on /tf\n", o.out,
             s.seconds, s.scans, s.labelled_scans, s.images, s.poses);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Write a data folder as a rosbag with the topics of a real UAV",
               "semfuse export-bag"};
  Options o;
  add_options(app, o);
  return semfuse::ros1::tool_main(app, argc, argv, [&] { return run(o); });
}
