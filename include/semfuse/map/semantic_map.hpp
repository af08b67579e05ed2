#pragma once
/// Semantic voxel map (paper §III-D, eq. 6–13): sparse voxel hashing in blocks of 4³ voxels,
/// Bayesian fusion of class probabilities in log form, an infinite horizon and a per-voxel
/// window of the last n scans (the paper's deque). See docs/map.md for the storage format,
/// precision and the merging rule.

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <iosfwd>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "semfuse/core/point_cloud.hpp"
#include "semfuse/core/probabilities.hpp"
#include "semfuse/core/semantic_cloud.hpp"
#include "semfuse/core/stamp.hpp"
#include "semfuse/core/voxel_key.hpp"
#include "semfuse/map/map_config.hpp"

namespace semfuse::map {

/// Integer voxel coordinates (floor(p / voxel_size)); the map's 64-bit key packs 21 bits each.
using semfuse::VoxelIndex;

/// What one integrate() call did.
struct IntegrateResult {
  std::size_t points_in = 0;                  ///< points offered
  std::size_t points_integrated = 0;          ///< points fused into voxels
  std::size_t skipped_non_finite_point = 0;   ///< NaN / Inf coordinates
  std::size_t skipped_bad_probabilities = 0;  ///< non-finite, negative or not summing to ~1
  std::size_t skipped_out_of_range = 0;       ///< beyond ±2^20 voxels from the origin
  std::size_t skipped_bad_weight = 0;         ///< observation weight non-finite or outside [0, 1]
  std::size_t voxels_touched = 0;             ///< voxels updated by this scan
  std::size_t voxels_created = 0;             ///< of those, new voxels
  std::size_t voxels_expired = 0;        ///< voxels that left the horizon (freed or window folded)
  std::size_t window_scans_evicted = 0;  ///< per-voxel window entries dropped or folded
  [[nodiscard]] std::size_t points_skipped() const {
    return skipped_non_finite_point + skipped_bad_probabilities + skipped_out_of_range +
           skipped_bad_weight;
  }
};

/// One voxel as seen by a query or by iteration (probabilities point into a reused buffer
/// during for_each; copy them if they must outlive the callback).
struct VoxelView {
  VoxelIndex index;                      ///< integer voxel coordinates
  Eigen::Vector3f mean_W;                ///< running mean of the points that fell into it
  std::uint32_t count = 0;               ///< points integrated (saturates at 2^32 − 1)
  std::uint32_t window_size = 0;         ///< scans in the window (window modes)
  std::span<const float> probabilities;  ///< class probabilities for the asked horizon
  Label label = 0;                       ///< arg-max of probabilities
};

/// A voxel copied out of the map by voxel_at().
struct VoxelInfo {
  VoxelIndex index;
  Eigen::Vector3f mean_W;
  std::uint32_t count = 0;
  std::uint32_t window_size = 0;
  std::vector<float> probabilities;
  Label label = 0;
  float entropy = 0.f;  ///< Shannon entropy of probabilities in nats
};

/// Memory held by the map (capacity, not size).
struct MapMemory {
  std::size_t voxel_bytes = 0;       ///< voxel records in block regions (allocated chunks)
  std::size_t voxel_free_bytes = 0;  ///< of voxel_bytes, regions free for reuse
  std::size_t index_bytes = 0;       ///< block hash tables (slots + control bytes)
  std::size_t horizon_bytes = 0;     ///< per-scan tables and the expiry lists
  std::size_t scratch_bytes = 0;     ///< per-scan working buffers (independent of map size)
  [[nodiscard]] std::size_t persistent() const { return voxel_bytes + index_bytes + horizon_bytes; }
};

namespace detail {
class MapStore;
}

/// Sparse semantic voxel map. Not thread-safe: one writer, no concurrent readers during
/// integrate(); integrate() itself may use config.num_threads threads.
class SemanticMap {
 public:
  /// Throws InputError if a config field is out of range (the message names the field).
  SemanticMap(MapConfig config, std::size_t num_classes);
  ~SemanticMap();
  SemanticMap(SemanticMap&&) noexcept;
  SemanticMap& operator=(SemanticMap&&) noexcept;
  SemanticMap(const SemanticMap&) = delete;
  SemanticMap& operator=(const SemanticMap&) = delete;

  /// Fuses one scan: points in the world frame W, one probability row per point. Points of the
  /// scan that fall into the same voxel are merged first (mean of their probability vectors,
  /// one observation per voxel and scan), then fused with the voxel by eq. 7–13.
  /// Throws InputError on mismatched sizes or class count (map untouched).
  IntegrateResult integrate(const PointCloud& points_W, const ClassProbabilities& probabilities,
                            std::uint64_t scan_id, Stamp stamp);
  /// Tempered Bayes: as above, with one observation weight per point in [0, 1] (empty = all 1).
  /// A voxel's observation of this scan is w̄ · log p̄ (eq. 8 times the mean weight w̄ of its
  /// points): a less reliable measurement moves the estimate less (w = 0: not at all, though the
  /// voxel and its point count are still kept). Weights of another length throw InputError.
  IntegrateResult integrate(const PointCloud& points_W, const ClassProbabilities& probabilities,
                            std::span<const float> weights, std::uint64_t scan_id, Stamp stamp);

  [[nodiscard]] const MapConfig& config() const;
  [[nodiscard]] std::size_t num_classes() const;
  /// Voxels stored (including ones reported empty for the window).
  [[nodiscard]] std::size_t size() const;
  /// Scans integrated so far.
  [[nodiscard]] std::size_t scans_integrated() const;
  /// Memory held, by part.
  [[nodiscard]] MapMemory memory() const;
  /// Whether the map can answer queries for horizon h.
  [[nodiscard]] bool has_horizon(Horizon h) const;

  /// Integer coordinates of the voxel containing p_W; throws RangeError beyond ±2^20 voxels.
  [[nodiscard]] VoxelIndex voxel_index(const Eigen::Vector3f& p_W) const;
  /// Centre of a voxel in W.
  [[nodiscard]] Eigen::Vector3f voxel_center(const VoxelIndex& index) const;

  /// The voxel containing p_W, or nullopt when absent or empty for horizon h.
  /// Throws Error when the map does not keep horizon h.
  [[nodiscard]] std::optional<VoxelInfo> voxel_at(const Eigen::Vector3f& p_W,
                                                  Horizon h = Horizon::infinite) const;
  /// Adds the keys (pack_voxel_key) of the voxels that points_W fall into to `keys`, then sorts
  /// `keys` and leaves each key once (non-finite and out-of-range points have none).
  void add_voxel_keys(const PointCloud& points_W, std::vector<std::uint64_t>& keys) const;
  /// The voxels of `keys` (pack_voxel_key of voxel indices), in that order, appended to `out`;
  /// absent voxels and voxels empty for h are left out. What voxel_at gives for each, without
  /// the position round trip and the copy (map updates: the voxels a scan touched).
  /// Throws Error when the map does not keep horizon h.
  void voxels_at(std::span<const std::uint64_t> keys, Horizon h, std::vector<VoxelInfo>& out) const;
  /// Writes the class probabilities of the voxel containing p_W into out (num_classes values);
  /// returns false (out untouched) when absent or empty for h.
  bool probabilities_at(const Eigen::Vector3f& p_W, Horizon h, std::span<float> out) const;
  /// Arg-max label at p_W for horizon h.
  [[nodiscard]] std::optional<Label> label_at(const Eigen::Vector3f& p_W, Horizon h) const;
  /// Entropy (nats) at p_W for horizon h.
  [[nodiscard]] std::optional<float> entropy_at(const Eigen::Vector3f& p_W, Horizon h) const;
  /// Points integrated into the voxel containing p_W (0 when absent).
  [[nodiscard]] std::uint32_t count_at(const Eigen::Vector3f& p_W) const;

  /// Calls f for every voxel that is non-empty for horizon h (order unspecified).
  void for_each(Horizon h, const std::function<void(const VoxelView&)>& f) const;
  /// All non-empty voxels for h as a cloud: mean positions, probabilities, labels (frame "map"),
  /// sorted by voxel key so that the output is deterministic.
  [[nodiscard]] SemanticCloud extract(Horizon h) const;

  /// Serialises the map in the versioned binary map format with a checksum (docs/map.md).
  /// taxonomy_fingerprint (Taxonomy::fingerprint()) is stored and checked by load(). Files and
  /// atomic replacement are the caller's (io::write_file_atomic).
  void save(std::ostream& out, std::uint64_t taxonomy_fingerprint) const;
  /// Replaces this map by the stream's contents (voxel size, mode and window come from it; thread
  /// count and input policy stay). Throws InputError naming `name` on a truncated, corrupt,
  /// other-version or other-taxonomy map and then leaves this map untouched.
  void load(std::istream& in, std::uint64_t taxonomy_fingerprint,
            const std::string& name = "map stream");

 private:
  std::unique_ptr<detail::MapStore> store_;
};

}  // namespace semfuse::map
