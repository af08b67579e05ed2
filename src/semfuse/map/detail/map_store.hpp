#pragma once
/// Internal storage of SemanticMap: voxel records laid out at runtime offsets, stored per block
/// of 4³ voxels in size-classed regions, blocks in sharded absl::flat_hash_maps.

#include <absl/container/flat_hash_map.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cstdint>
#include <cstring>
#include <deque>
#include <memory>
#include <mutex>
#include <vector>

#include "semfuse/core/voxel_key.hpp"
#include "semfuse/map/semantic_map.hpp"

namespace semfuse::map::detail {

// ---- keys --------------------------------------------------------------------------------

inline constexpr float kMaxIndex = static_cast<float>(kVoxelKeyOffset - 1);  // |p / voxel| bound
inline constexpr int kBlockShift = 2;                                        // blocks of 4³ voxels
inline constexpr int kBlockVoxels = 64;

/// Packs voxel (or block) coordinates into 63 bits; coordinates must be within range.
[[nodiscard]] inline std::uint64_t pack_key(std::int64_t x, std::int64_t y, std::int64_t z) {
  return pack_voxel_key(x, y, z);
}
[[nodiscard]] inline VoxelIndex unpack_key(std::uint64_t key) { return unpack_voxel_key(key); }
/// Voxel index of local slot l (0..63) of block b.
[[nodiscard]] inline VoxelIndex voxel_of(const VoxelIndex& block, int l) {
  return {block.x() * 4 + (l & 3), block.y() * 4 + ((l >> 2) & 3), block.z() * 4 + (l >> 4)};
}

// ---- fixed-point log-probabilities ---------------------------------------------------------

/// Infinite-horizon log-probabilities: uint16 u = −L · 128 (L ≤ 0), floor −65535/128 ≈ −512 nats.
inline constexpr float kBaseUnitsPerNat = 128.f;
inline constexpr std::int32_t kBaseMax = 65535;
/// Window entries: uint8 e = −log(p) · 16, floor −255/16 = −15.94 nats (p ≥ 1.2e-7).
inline constexpr float kEntryUnitsPerNat = 16.f;
inline constexpr std::int32_t kEntryMax = 255;
/// Entry units → base units (exact).
inline constexpr std::int32_t kEntryToBase = 8;
/// Observation floor (both horizons): per-scan probabilities below e^(−255/16) count as that.
inline constexpr float kObservationFloorLog = -255.f / 16.f;

// ---- record layout -------------------------------------------------------------------------

/// Byte offsets of the parts of a voxel record (decided at runtime from mode, C and n).
struct Layout {
  std::uint32_t classes = 0;
  std::uint32_t window = 0;  // n, 0 without window
  bool has_base = false;
  bool has_window = false;
  // offsets: count u32 @0, mean u16[3] @4, head/size u8 @10 (window modes)
  std::uint32_t off_base = 0;     // u16[C]
  std::uint32_t off_newest = 0;   // u32: sequence number of the newest window entry
  std::uint32_t off_delta = 0;    // u16[n]: newest − entry sequence number (saturating)
  std::uint32_t off_entries = 0;  // u8[n][C]
  std::uint32_t stride = 0;

  static Layout make(HorizonMode mode, std::uint32_t classes, std::uint32_t window) {
    Layout l;
    l.classes = classes;
    l.has_base = mode != HorizonMode::window;
    l.has_window = mode != HorizonMode::infinite;
    l.window = l.has_window ? window : 0;
    std::uint32_t off = l.has_window ? 12 : 10;
    if (l.has_base) {
      l.off_base = off;
      off += 2 * classes;
    }
    if (l.has_window) {
      off = (off + 3) & ~3u;
      l.off_newest = off;
      off += 4;
      l.off_delta = off;
      off += 2 * l.window;
      l.off_entries = off;
      off += l.window * classes;
    }
    l.stride = (off + 3) & ~3u;
    return l;
  }
};

/// Typed accessors on one record (memcpy keeps them free of aliasing / alignment issues).
struct Record {
  std::byte* p;
  const Layout* l;

  [[nodiscard]] std::uint32_t count() const { return load<std::uint32_t>(0); }
  void set_count(std::uint32_t c) const { store<std::uint32_t>(0, c); }
  [[nodiscard]] std::uint16_t mean(int axis) const { return load<std::uint16_t>(4 + 2 * axis); }
  void set_mean(int axis, std::uint16_t v) const { store<std::uint16_t>(4 + 2 * axis, v); }
  [[nodiscard]] std::uint8_t head() const { return static_cast<std::uint8_t>(p[10]); }
  [[nodiscard]] std::uint8_t size() const { return static_cast<std::uint8_t>(p[11]); }
  void set_head(std::uint32_t v) const { p[10] = static_cast<std::byte>(v); }
  void set_size(std::uint32_t v) const { p[11] = static_cast<std::byte>(v); }
  [[nodiscard]] std::uint16_t* base() const {
    return reinterpret_cast<std::uint16_t*>(p + l->off_base);
  }
  /// Sequence number of the newest window entry (size() > 0).
  [[nodiscard]] std::uint32_t newest_seq() const { return load<std::uint32_t>(l->off_newest); }
  /// Sequence number of the entry in a used slot (exact while it is < 65535 scans older than
  /// the voxel's newest entry; older ones read as exactly 65535 scans older).
  [[nodiscard]] std::uint32_t seq(std::uint32_t slot) const {
    return newest_seq() - load<std::uint16_t>(l->off_delta + 2 * slot);
  }
  /// Marks `slot` as the newest entry, of scan s (>= every stored one); call before set_size.
  void push_seq(std::uint32_t slot, std::uint32_t s) const {
    const std::uint32_t n = size();
    if (n > 0) {
      const std::uint32_t d = s - newest_seq();
      for (std::uint32_t i = 0; i < n; ++i) {
        const std::uint32_t off = l->off_delta + 2 * this->slot(i);
        const std::uint32_t v = std::min<std::uint32_t>(load<std::uint16_t>(off) + d, 65535u);
        store<std::uint16_t>(off, static_cast<std::uint16_t>(v));
      }
    }
    store<std::uint16_t>(l->off_delta + 2 * slot, 0);
    store<std::uint32_t>(l->off_newest, s);
  }
  [[nodiscard]] std::uint8_t* entry(std::uint32_t slot) const {
    return reinterpret_cast<std::uint8_t*>(p + l->off_entries + slot * l->classes);
  }
  /// Ring slot of the i-th oldest entry.
  [[nodiscard]] std::uint32_t slot(std::uint32_t i) const {
    const std::uint32_t s = head() + i;
    return s >= l->window ? s - l->window : s;
  }

 private:
  template <typename T>
  [[nodiscard]] T load(std::uint32_t off) const {
    T v;
    std::memcpy(&v, p + off, sizeof(T));
    return v;
  }
  template <typename T>
  void store(std::uint32_t off, T v) const {
    std::memcpy(p + off, &v, sizeof(T));
  }
};

// ---- block regions -------------------------------------------------------------------------

/// Region capacities (voxels): exact up to 16, then steps of 2 to 32 and of 4 to 64, so that a
/// block wastes at most ~6 % of its records.
inline constexpr std::array<std::uint8_t, 32> kClassCapacity = {
    1,  2,  3,  4,  5,  6,  7,  8,  9,  10, 11, 12, 13, 14, 15, 16,
    18, 20, 22, 24, 26, 28, 30, 32, 36, 40, 44, 48, 52, 56, 60, 64};

[[nodiscard]] inline int class_for(int voxels) {
  if (voxels <= 16) return voxels - 1;
  if (voxels <= 32) return 15 + (voxels - 15) / 2;
  return 23 + (voxels - 29) / 4;
}

/// Fixed-size regions of one capacity class, carved from chunks that never move.
class RegionPool {
 public:
  void init(std::size_t region_bytes) {
    region_bytes_ = region_bytes;
    max_per_chunk_ = std::max<std::size_t>(1, (std::size_t{64} << 10) / region_bytes);
    next_per_chunk_ = std::max<std::size_t>(1, (std::size_t{4} << 10) / region_bytes);
  }
  [[nodiscard]] std::byte* allocate() {
    std::lock_guard lock(mutex_);
    if (!free_.empty()) {
      std::byte* r = free_.back();
      free_.pop_back();
      return r;
    }
    if (chunks_.empty() || used_in_chunk_ == chunk_regions_) {
      // Chunks grow from 4 KiB to 64 KiB, so small maps and rare classes waste little.
      chunk_regions_ = std::min(next_per_chunk_, max_per_chunk_);
      next_per_chunk_ = 2 * chunk_regions_;
      // 64 spare bytes: kernels may read a few bytes past the last record.
      chunks_.push_back(std::make_unique<std::byte[]>(chunk_regions_ * region_bytes_ + 64));
      bytes_ += chunk_regions_ * region_bytes_ + 64;
      used_in_chunk_ = 0;
    }
    return chunks_.back().get() + region_bytes_ * used_in_chunk_++;
  }
  void release(std::byte* r) {
    std::lock_guard lock(mutex_);
    free_.push_back(r);
  }
  [[nodiscard]] std::size_t free_bytes() const {
    return free_.size() * region_bytes_ + (chunk_regions_ - used_in_chunk_) * region_bytes_;
  }
  [[nodiscard]] std::size_t bytes() const {
    return bytes_ + free_.capacity() * sizeof(std::byte*) +
           chunks_.capacity() * sizeof(std::unique_ptr<std::byte[]>);
  }

 private:
  std::mutex mutex_;
  std::size_t region_bytes_ = 0;
  std::size_t max_per_chunk_ = 1;
  std::size_t next_per_chunk_ = 1;
  std::size_t chunk_regions_ = 0;
  std::size_t used_in_chunk_ = 0;
  std::size_t bytes_ = 0;
  std::vector<std::unique_ptr<std::byte[]>> chunks_;
  std::vector<std::byte*> free_;
};

/// A block: which of its 64 voxels exist, and their records in rank order.
struct Block {
  std::uint64_t mask = 0;
  std::byte* data = nullptr;  // capacity kClassCapacity[class_for(popcount(mask))]
};

inline constexpr int kShardBits = 6;
inline constexpr int kShards = 1 << kShardBits;

[[nodiscard]] inline int shard_of(std::uint64_t block_key) {
  return static_cast<int>((block_key * 0x9E3779B97F4A7C15ull) >> (64 - kShardBits));
}

/// One shard of the block index; shards are updated in parallel without locks.
struct Shard {
  absl::flat_hash_map<std::uint64_t, Block> blocks;
  std::size_t voxels = 0;
};

/// Per-scan bookkeeping.
struct ScanInfo {
  std::uint64_t scan_id = 0;
  Stamp stamp = 0;
};

/// Blocks observed by one scan (for expiry of voxels that leave the horizon).
struct ExpiryList {
  std::uint32_t seq = 0;
  Stamp stamp = 0;
  std::vector<std::uint64_t> blocks;
};

/// Per-scan table block key → scan block index: open addressing with a generation stamp, so a
/// new scan starts in O(1) without freeing or clearing memory (absl's clear() frees large
/// tables). Scratch only; the map itself uses absl::flat_hash_map.
class ScanTable {
 public:
  /// Starts a new scan.
  void begin() {
    if (keys_.empty()) resize(4096);
    if (++gen_ == 0) {
      std::fill(gens_.begin(), gens_.end(), 0u);
      gen_ = 1;
    }
    size_ = 0;
  }
  /// Value of key, inserting `value` when absent (inserted tells which).
  std::uint32_t find_or_insert(std::uint64_t key, std::uint32_t value, bool& inserted) {
    if (2 * (size_ + 1) > keys_.size()) grow();
    std::size_t i = slot(key);
    while (gens_[i] == gen_) {
      if (keys_[i] == key) {
        inserted = false;
        return vals_[i];
      }
      i = (i + 1) & mask_;
    }
    gens_[i] = gen_;
    keys_[i] = key;
    vals_[i] = value;
    ++size_;
    inserted = true;
    return value;
  }
  [[nodiscard]] std::size_t bytes() const { return keys_.capacity() * 16; }

 private:
  [[nodiscard]] std::size_t slot(std::uint64_t key) const {
    return static_cast<std::size_t>((key * 0xD6E8FEB86659FD93ull) >> shift_);
  }
  void resize(std::size_t cap) {
    keys_.assign(cap, 0);
    vals_.assign(cap, 0);
    gens_.assign(cap, 0);
    mask_ = cap - 1;
    shift_ = 64 - std::countr_zero(cap);
  }
  void grow() {
    std::vector<std::uint64_t> k;
    std::vector<std::uint32_t> v;
    for (std::size_t i = 0; i < keys_.size(); ++i) {
      if (gens_[i] == gen_) {
        k.push_back(keys_[i]);
        v.push_back(vals_[i]);
      }
    }
    resize(keys_.size() * 2);
    gen_ = 1;
    size_ = 0;
    bool ins = false;
    for (std::size_t i = 0; i < k.size(); ++i) (void)find_or_insert(k[i], v[i], ins);
  }
  std::vector<std::uint64_t> keys_;
  std::vector<std::uint32_t> vals_;
  std::vector<std::uint32_t> gens_;
  std::uint32_t gen_ = 0;
  std::size_t size_ = 0;
  std::size_t mask_ = 0;
  int shift_ = 64;
};

/// Work counters of one shard during an update.
struct ShardStats {
  std::size_t touched = 0, created = 0, expired = 0, evicted = 0;
};

/// Everything a SemanticMap holds.
class MapStore {
 public:
  MapStore(MapConfig config, std::size_t num_classes);

  MapConfig config;
  Layout layout;
  std::uint32_t classes = 0;
  float inv_voxel = 4.f;
  std::array<Shard, kShards> shards;
  std::array<RegionPool, kClassCapacity.size()> pools;
  std::vector<ScanInfo> scans;  // index = internal sequence number
  Stamp latest_stamp = 0;
  std::deque<ExpiryList> expiry;
  std::vector<std::vector<std::uint64_t>> spare_lists;  // recycled ExpiryList::blocks
  std::unique_ptr<tbb::task_arena> arena;

  // Scan scratch (reused).
  struct ScanBlock {
    std::uint64_t key = 0;
    std::uint64_t touched = 0;
    std::uint32_t slot_base = 0;  // index into local_slots (64 entries)
  };
  ScanTable scan_block_index;
  std::vector<ScanBlock> scan_blocks;
  std::vector<std::int32_t> local_slots;  // 64 per scan block: accumulator or −1
  std::vector<float> acc_prob;            // padded_classes per accumulator
  std::vector<std::int32_t> obs;          // observation −log p̄ in storage units, padded
  std::vector<float> acc_pos;             // 4 per accumulator (x, y, z relative, weight sum)
  std::vector<std::uint32_t> acc_count;
  std::vector<std::uint32_t> shard_order;  // scan blocks sorted by shard
  std::vector<Block*> block_ptrs;          // per shard_order position, during an update
  std::array<std::uint32_t, kShards + 1> shard_begin{};
  std::uint32_t padded_classes = 0;
  std::uint32_t n_acc = 0;           // accumulators (voxels) of the current scan
  std::uint16_t prior_units = 0;     // uniform prior, −log(1/C) in base units
  std::int32_t base_cap = kBaseMax;  // saturation (or clamping) bound of base values

  // ---- operations (semantic_map.cpp) ----
  [[nodiscard]] std::size_t voxel_count() const;
  [[nodiscard]] Record record(const Block& b, int rank) const {
    return {b.data + static_cast<std::size_t>(rank) * layout.stride, &layout};
  }
  /// Finds the record of a voxel; nullptr data when absent.
  [[nodiscard]] const std::byte* find(const VoxelIndex& v) const;
  /// Replaces the block's records for new_mask (keeping existing ones, new ones initialised).
  void reshape_block(Block& b, std::uint64_t new_mask);
  void init_record(Record r) const;
  void fold_entry(Record r, std::uint32_t slot) const;
  /// Computes probabilities of a record for horizon h; false if empty for h.
  bool probabilities(Record r, Horizon h, float* out) const;
  /// Whether a window entry of scan seq is within the time window.
  [[nodiscard]] bool entry_in_time(std::uint32_t seq) const;
  /// Whether a voxel whose newest observation is scan seq is inside the horizon.
  [[nodiscard]] bool inside_horizon(std::uint32_t newest_seq) const;
  /// Updates scan blocks order[begin..end) (order == nullptr: identity) with the scan's voxels.
  void update_blocks(const std::uint32_t* order, std::uint32_t begin, std::uint32_t end,
                     std::uint32_t seq, ShardStats& stats);
  void expire_scans(ShardStats& stats);
  void pregrow();
  [[nodiscard]] std::size_t scratch_bytes() const;
};

// ---- fast math (vectorisable loops; accuracy ~1e-6 relative, far below the 1/128 nat step) --

/// Natural log of x > 0 (normal floats).
[[nodiscard]] inline float fast_log(float x) {
  std::uint32_t bits = std::bit_cast<std::uint32_t>(x);
  // Split x = m · 2^e with m in [0.75, 1.5).
  const std::uint32_t adj = bits - 0x3f400000u;
  const std::int32_t e = static_cast<std::int32_t>(adj) >> 23;
  bits = bits - (static_cast<std::uint32_t>(e) << 23);
  const float m = std::bit_cast<float>(bits);
  const float t = (m - 1.f) / (m + 1.f);
  const float t2 = t * t;
  const float poly =
      2.f * t * (1.f + t2 * (1.f / 3 + t2 * (1.f / 5 + t2 * (1.f / 7 + t2 * (1.f / 9)))));
  return static_cast<float>(e) * 0.693147180559945f + poly;
}

/// e^x for x ≤ 0 (returns 0 below −87).
[[nodiscard]] inline float fast_exp_neg(float x) {
  x = x < -87.f ? -87.f : x;
  // Round to nearest with the 1.5·2^23 trick (vectorises, unlike roundf).
  const float n = (x * 1.44269504088896f + 12582912.f) - 12582912.f;
  const float r = x - n * 0.693147180559945f;  // |r| ≤ ln2 / 2
  const float p =
      1.f +
      r * (1.f + r * (0.5f + r * (1.f / 6 + r * (1.f / 24 + r * (1.f / 120 + r * (1.f / 720))))));
  const std::int32_t ni = static_cast<std::int32_t>(n);
  return std::bit_cast<float>(std::bit_cast<std::int32_t>(p) + (ni << 23));
}

}  // namespace semfuse::map::detail
