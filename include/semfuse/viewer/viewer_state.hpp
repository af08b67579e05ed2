#pragma once
/// What the operator viewer shows, held for the HTTP front-end: the semantic voxel map in blocks
/// (each with the sequence number of its last change, so a page fetches only what changed since
/// its last poll), the latest encoded overlay of each camera, the current scan, the trajectory,
/// the stage table (paper Table II) and the viewer's own drop counters. Thread-safe: one writer
/// (the viewer sink's worker or the run-folder loader), any number of HTTP reader threads; every
/// reader gets a finished byte string and sends it without holding the lock.

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <unordered_map>
#include <vector>

#include "semfuse/core/taxonomy.hpp"
#include "semfuse/core/voxel_key.hpp"
#include "semfuse/eval/timing.hpp"
#include "semfuse/io/json_writer.hpp"
#include "semfuse/viewer/people.hpp"

namespace semfuse::viewer {

/// One voxel as the viewer draws it.
struct VoxelSample {
  VoxelIndex index = VoxelIndex::Zero();
  Eigen::Vector3f mean_W = Eigen::Vector3f::Zero();
  Label label = 0;
  float confidence = 0.f;  ///< probability of the arg-max class
  float entropy = 0.f;     ///< Shannon entropy of the class probabilities (nats)
};

/// An encoded image (JPEG or PNG) of one camera.
struct EncodedImage {
  std::string camera;  ///< camera name
  std::string id;      ///< frame id
  std::string mime;    ///< "image/jpeg" or "image/png"
  std::shared_ptr<const std::string> bytes;
  std::uint64_t seq = 0;  ///< changes with every new image of this camera
};

/// The current scan, subsampled, in W.
struct ScanSample {
  std::string id;
  std::vector<float> xyz_W;   ///< x, y, z per point
  std::vector<Label> labels;  ///< one per point
};

/// Counters of what the viewer itself skipped so that it never slows the pipeline.
struct ViewerCounters {
  std::uint64_t scans = 0, frames = 0, map_updates = 0;  ///< received by the sink
  std::uint64_t dropped_frames = 0;  ///< replaced in the sink's queue before being encoded
  std::uint64_t dropped_scans = 0;   ///< replaced in the sink's queue before being shown
  std::uint64_t dropped_stats = 0;   ///< stage tables replaced before being shown
  std::uint64_t unseen_images = 0;   ///< images replaced before any page fetched them
};

/// Blocks of 4³ voxels, as the map stores them (docs/map.md).
inline constexpr int kViewerBlockEdge = 4;

class ViewerState {
 public:
  /// `voxel_size_m` sizes the drawn cubes; `source` says what is shown (a run, a folder).
  ViewerState(Taxonomy taxonomy, double voxel_size_m, std::string source);

  // ---- writer side
  /// Inserts or replaces voxels; their blocks get a new sequence number.
  void update_voxels(std::span<const VoxelSample> voxels);
  /// Replaces the whole map (a finished run's final map).
  void replace_voxels(std::span<const VoxelSample> voxels);
  /// The latest image of camera `index` (its seq is set here).
  void set_image(std::size_t index, EncodedImage image);
  /// The current scan (replaces the previous one).
  void set_scan(ScanSample scan);
  /// Appends a platform position (kept: the last 100 000).
  void add_position(const Eigen::Vector3f& p_W);
  /// The stage table so far (paper Table II).
  void set_stages(std::vector<eval::StageTiming> stages, double wall_s);
  /// The sink's counters (the state adds its own unseen_images).
  void set_counters(const ViewerCounters& counters);
  /// The run ended (the page says so; the map is final).
  void set_finished();

  // ---- reader side
  /// Every voxel of the blocks changed after `since` (binary, docs/viewer.md), and the sequence
  /// number to ask from next time.
  [[nodiscard]] std::string map_delta(std::uint64_t since) const;
  /// The latest image of camera `index` (nullopt: none yet); counts it as seen.
  [[nodiscard]] std::optional<EncodedImage> image(std::size_t index) const;
  /// The current scan (binary, docs/viewer.md).
  [[nodiscard]] std::string scan_binary() const;
  /// Sequence numbers, classes, stage table, counters, trajectory, people (JSON).
  [[nodiscard]] io::Json summary() const;
  /// Voxels per class of the whole map (what a page that fetched everything draws).
  [[nodiscard]] std::vector<std::size_t> voxel_counts_by_class() const;
  [[nodiscard]] const Taxonomy& taxonomy() const { return taxonomy_; }

 private:
  struct Block {
    std::uint64_t seq = 0;
    std::unordered_map<std::uint64_t, VoxelSample> voxels;  ///< by voxel key
  };
  void upsert_locked(const VoxelSample& v);
  [[nodiscard]] io::Json images_json_locked() const;
  [[nodiscard]] io::Json trajectory_json_locked() const;

  const Taxonomy taxonomy_;
  const double voxel_size_m_;
  const std::string source_;
  const std::optional<Label> person_;

  mutable std::mutex mutex_;
  std::uint64_t seq_ = 0;  ///< last sequence number handed out
  std::unordered_map<std::uint64_t, Block> blocks_;
  std::vector<std::size_t> class_counts_;
  std::unordered_map<std::uint64_t, VoxelSample> person_voxels_;
  std::vector<EncodedImage> images_;  ///< by camera index (bytes null: none yet)
  mutable std::vector<bool> image_seen_;
  ScanSample scan_;
  std::uint64_t scan_seq_ = 0;
  std::vector<Eigen::Vector3f> trajectory_W_;
  std::vector<eval::StageTiming> stages_;
  double wall_s_ = 0.0;
  ViewerCounters counters_;
  mutable std::uint64_t unseen_images_ = 0;
  bool finished_ = false;
};

}  // namespace semfuse::viewer
