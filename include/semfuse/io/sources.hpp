#pragma once
/// Dataset readers as data::Source producers: semfuse sequence folders, KITTI object / odometry,
/// SemanticKITTI, and a replay of messages held in memory.

#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "semfuse/core/taxonomy.hpp"
#include "semfuse/core/trajectory.hpp"
#include "semfuse/data/source.hpp"

namespace semfuse::io {

/// KITTI object layout: frame i = one scan + camera image_2 at stamp i × 1 s, identity trajectory,
/// base frame = velodyne frame; each frame carries its own calibration.
[[nodiscard]] std::unique_ptr<data::Source> make_kitti_object_source(
    const std::filesystem::path& dir);
/// KITTI odometry / SemanticKITTI sequence (labels → GT point labels with the learning map in
/// `semantic_kitti_yaml`, if given).
[[nodiscard]] std::unique_ptr<data::Source> make_kitti_sequence_source(
    const std::filesystem::path& dir, const Taxonomy& taxonomy,
    const std::filesystem::path& semantic_kitti_yaml = {});
/// A semfuse sequence folder (docs/sequence-format.md).
[[nodiscard]] std::unique_ptr<data::Source> make_sequence_folder_source(
    const std::filesystem::path& dir);

/// A plain folder written by hand: rig.yaml, lidar/, one folder per camera, optional poses
/// (plain_folder.hpp, docs/own-data.md).
[[nodiscard]] std::unique_ptr<data::Source> make_plain_folder_source(
    const std::filesystem::path& dir);

/// Opens a data folder in the named format ("" = detected from the layout): semfuse sequence
/// folders, plain folders ("plain", rig.yaml), KITTI object, KITTI odometry, SemanticKITTI (labels
/// remapped with
/// `semantic_kitti_yaml`; empty = the copy under the models root, if any).
[[nodiscard]] std::unique_ptr<data::Source> open_source(
    const std::filesystem::path& dir, const std::string& format, const Taxonomy& taxonomy,
    const std::filesystem::path& semantic_kitti_yaml = {});

/// The shipped pipeline config for data run without a config of its own (`semfuse run` without
/// --config, semfuse_node without ~config): configs/default.yaml for what the simulator recorded
/// (`Source::simulated()`: its networks are trained on the simulator),
/// configs/real-networks.yaml for other sensors.
[[nodiscard]] std::filesystem::path shipped_config_for(bool simulator_data);

/// Replays messages held in memory (benchmarks: no rendering or decoding in the timed run).
[[nodiscard]] std::unique_ptr<data::Source> make_memory_source(
    std::shared_ptr<const std::vector<data::SourceMessage>> messages,
    std::shared_ptr<const data::RigCalibration> calibration, Trajectory trajectory,
    std::string description, bool has_ground_truth,
    std::shared_ptr<const data::GtVoxelMap> gt_map = nullptr);

/// How often a looping source replays its data.
struct LoopOptions {
  int passes = 1;           ///< passes over the data; 0 = as many as duration_s needs
  double duration_s = 0.0;  ///< > 0: stop after this much data time (from the first message)
};

/// Replays the sources that `open` makes, one pass after the other, with stamps continuing
/// forward: pass k is shifted by k × P, where P is the span of the data's trajectory plus 0.1 s
/// (so the poses of consecutive passes never share a stamp), and the trajectory is the passes'
/// trajectories back to back. Frame ids of pass k > 0 get the prefix "<k>-". Where the recorded
/// path is not closed the platform jumps from the last pose to the first between two passes, in a
/// gap without messages (for the simulator: 1.1 s, the 0.5 s pose margins at both ends + 0.1 s).
/// Throws InputError when the data has no trajectory or its messages reach past it.
[[nodiscard]] std::unique_ptr<data::Source> make_looping_source(
    std::function<std::unique_ptr<data::Source>()> open, LoopOptions options);

/// Reads every message of `source` into memory.
[[nodiscard]] std::shared_ptr<const std::vector<data::SourceMessage>> read_all(
    data::Source& source);

}  // namespace semfuse::io
