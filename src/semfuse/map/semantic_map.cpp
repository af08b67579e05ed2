#include "semfuse/map/semantic_map.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "semfuse/core/error.hpp"
#include "semfuse/core/fork_join_edges.hpp"
#include "semfuse/map/detail/map_store.hpp"
#include "semfuse/map/simd/kernels.hpp"

namespace semfuse::map {

namespace detail {

/// An observation weight the map accepts: in [0, 1] (false for NaN).
inline bool valid_weight(float w) { return w >= 0.f && w <= 1.f; }

namespace {

void validate_config(const MapConfig& c, std::size_t num_classes) {
  ensure<InputError>(num_classes >= 1 && num_classes <= 255,
                     "map: num_classes {} out of range (expected 1..255)", num_classes);
  ensure<InputError>(
      std::isfinite(c.voxel_size_m) && c.voxel_size_m >= 1e-3f && c.voxel_size_m <= 1e3f,
      "map config: voxel_size_m = {} (expected a finite value in [0.001, 1000])", c.voxel_size_m);
  if (c.mode != HorizonMode::infinite) {
    ensure<InputError>(c.window_scans >= 1 && c.window_scans <= 255,
                       "map config: window_scans = {} (expected 1..255)", c.window_scans);
  }
  // Bounded so that latest_stamp − window stays far from int64 overflow (1e300 s wrapped).
  ensure<InputError>(std::isfinite(c.window_seconds) && c.window_seconds >= 0.0 &&
                         c.window_seconds <= kMaxWindowSeconds,
                     "map config: window_seconds = {} (expected 0..{}, 0 = off)", c.window_seconds,
                     kMaxWindowSeconds);
  if (c.clamp) {
    ensure<InputError>(c.clamp_min_probability > 0.f &&
                           c.clamp_min_probability < 1.f / static_cast<float>(num_classes),
                       "map config: clamp_min_probability = {} (expected in (0, 1/{}))",
                       c.clamp_min_probability, num_classes);
  }
  ensure<InputError>(c.probability_sum_tolerance >= 0.f && c.probability_sum_tolerance < 1.f,
                     "map config: probability_sum_tolerance = {} (expected in [0, 1))",
                     c.probability_sum_tolerance);
  ensure<InputError>(c.num_threads >= 1, "map config: num_threads = {} (expected >= 1)",
                     c.num_threads);
}

inline std::uint16_t encode_mean(float rel, float inv_voxel) {
  const float q = rel * inv_voxel * 65536.f;
  return static_cast<std::uint16_t>(std::clamp(q, 0.f, 65535.f));
}
inline float decode_mean(std::uint16_t q, float voxel) {
  return (static_cast<float>(q) + 0.5f) * (voxel / 65536.f);
}

/// Normalised probabilities from non-negative neg-log values s (units per nat): eq. 10–13 in
/// float, for queries (the stored values stay fixed point).
inline void normalise_neglog(const std::int32_t* s, std::uint32_t classes, float units_per_nat,
                             float* out) {
  const std::int32_t m = *std::min_element(s, s + classes);  // eq. 10 (min of neg-log values)
  // Vector loops: detail::fast_exp_neg (~1e-6 relative, far below the 1/128 nat step of the
  // stored values) and a product; a voxel's read was dominated by 15 calls of expf.
  const float k = -1.f / units_per_nat;
  for (std::uint32_t i = 0; i < classes; ++i) {
    out[i] = detail::fast_exp_neg(static_cast<float>(s[i] - m) * k);  // eq. 13, before eq. 12
  }
  float sum = 0.f;  // eq. 11: Σ_j exp(C_j − M), every term in (0, 1], the largest 1
  for (std::uint32_t i = 0; i < classes; ++i) sum += out[i];
  const float inv = 1.f / sum;
  for (std::uint32_t i = 0; i < classes; ++i) out[i] *= inv;  // eq. 12: − N, as a division
}

}  // namespace

MapStore::MapStore(MapConfig c, std::size_t num_classes) : config(c) {
  validate_config(config, num_classes);
  classes = static_cast<std::uint32_t>(num_classes);
  layout = Layout::make(config.mode, classes, config.window_scans);
  inv_voxel = 1.f / config.voxel_size_m;
  for (std::size_t k = 0; k < pools.size(); ++k) {
    pools[k].init(static_cast<std::size_t>(kClassCapacity[k]) * layout.stride);
  }
  if (config.num_threads > 1) arena = std::make_unique<tbb::task_arena>(config.num_threads);
  padded_classes = (classes + 7u) & ~7u;
  // Uniform prior P(l_i | X_0) = 1/C: eq. 7's L_{i,1:k−1} before the first scan (negated).
  prior_units = static_cast<std::uint16_t>(
      std::lround(std::log(static_cast<double>(classes)) * kBaseUnitsPerNat));
  base_cap = config.clamp ? static_cast<std::int32_t>(std::lround(
                                -std::log(config.clamp_min_probability) * kBaseUnitsPerNat))
                          : kBaseMax;
}

std::size_t MapStore::voxel_count() const {
  std::size_t n = 0;
  for (const Shard& s : shards) n += s.voxels;
  return n;
}

const std::byte* MapStore::find(const VoxelIndex& v) const {
  for (int a = 0; a < 3; ++a) {
    if (v[a] < -kVoxelKeyOffset || v[a] >= kVoxelKeyOffset) return nullptr;
  }
  const std::uint64_t bk =
      pack_key(v.x() >> kBlockShift, v.y() >> kBlockShift, v.z() >> kBlockShift);
  const Shard& sh = shards[shard_of(bk)];
  const auto it = sh.blocks.find(bk);
  if (it == sh.blocks.end()) return nullptr;
  const int l = (v.x() & 3) | ((v.y() & 3) << 2) | ((v.z() & 3) << 4);
  const Block& b = it->second;
  if (((b.mask >> l) & 1u) == 0) return nullptr;
  const int rank = std::popcount(b.mask & ((std::uint64_t{1} << l) - 1));
  return b.data + static_cast<std::size_t>(rank) * layout.stride;
}

void MapStore::init_record(Record r) const {
  std::memset(r.p, 0, layout.stride);
  if (layout.has_base) std::fill_n(r.base(), classes, prior_units);
}

void MapStore::reshape_block(Block& b, std::uint64_t new_mask) {
  const std::uint64_t old_mask = b.mask;
  if (new_mask == old_mask) return;
  const int old_n = std::popcount(old_mask);
  const int new_n = std::popcount(new_mask);
  const std::size_t stride = layout.stride;
  if (new_n == 0) {
    pools[class_for(old_n)].release(b.data);
    b = Block{};
    return;
  }
  const int new_class = class_for(new_n);
  const bool same_class = old_n > 0 && class_for(old_n) == new_class;
  const bool grow_only = (old_mask & ~new_mask) == 0;
  const bool shrink_only = (new_mask & ~old_mask) == 0;
  std::byte* const src = b.data;
  std::byte* const dst =
      same_class && (grow_only || shrink_only) ? src : pools[new_class].allocate();
  if (dst == src && grow_only) {
    // In place, from the top rank down (destination rank >= source rank).
    int r_new = new_n - 1;
    int r_old = old_n - 1;
    for (std::uint64_t bits = new_mask; bits != 0; --r_new) {
      const int l = 63 - std::countl_zero(bits);
      bits &= ~(std::uint64_t{1} << l);
      std::byte* d = dst + static_cast<std::size_t>(r_new) * stride;
      if ((old_mask >> l) & 1u) {
        if (r_new == r_old) break;  // everything below is already in place
        std::memmove(d, src + static_cast<std::size_t>(r_old) * stride, stride);
        --r_old;
      } else {
        init_record({d, &layout});
      }
    }
  } else {
    // Ascending: in place for a pure shrink (destination rank <= source rank), or a copy.
    int r_new = 0;
    int r_old = 0;
    for (std::uint64_t bits = old_mask | new_mask; bits != 0; bits &= bits - 1) {
      const int l = std::countr_zero(bits);
      const bool in_old = (old_mask >> l) & 1u;
      const bool in_new = (new_mask >> l) & 1u;
      if (in_new) {
        std::byte* d = dst + static_cast<std::size_t>(r_new) * stride;
        if (in_old) {
          if (d != src + static_cast<std::size_t>(r_old) * stride) {
            std::memmove(d, src + static_cast<std::size_t>(r_old) * stride, stride);
          }
        } else {
          init_record({d, &layout});
        }
        ++r_new;
      }
      if (in_old) ++r_old;
    }
    if (dst != src && old_n > 0) pools[class_for(old_n)].release(src);
  }
  b.data = dst;
  b.mask = new_mask;
}

void MapStore::fold_entry(Record r, std::uint32_t slot) const {
  alignas(32) std::int32_t w[256] = {};
  const std::uint8_t* e = r.entry(slot);
  for (std::uint32_t i = 0; i < classes; ++i) w[i] = kEntryToBase * e[i];
  const std::int32_t cap =
      config.clamp ? static_cast<std::int32_t>(
                         std::lround(-std::log(config.clamp_min_probability) * kBaseUnitsPerNat))
                   : kBaseMax;
  bayes_update(r.base(), w, classes, padded_classes, cap);  // eq. 6, as eq. 9–12
}

bool MapStore::entry_in_time(std::uint32_t seq) const {
  if (config.window_seconds <= 0.0) return true;
  return scans[seq].stamp >= latest_stamp - from_seconds(config.window_seconds);
}

bool MapStore::inside_horizon(std::uint32_t newest_seq) const {
  if (config.window_seconds > 0.0) return entry_in_time(newest_seq);
  return static_cast<std::uint64_t>(newest_seq) + config.window_scans >= scans.size();
}

bool MapStore::probabilities(Record r, Horizon h, float* out) const {
  std::int32_t s[256];
  if (h == Horizon::infinite) {
    for (std::uint32_t i = 0; i < classes; ++i) s[i] = r.base()[i];
    if (layout.has_window) {
      for (std::uint32_t k = 0; k < r.size(); ++k) {
        const std::uint8_t* e = r.entry(r.slot(k));
        for (std::uint32_t i = 0; i < classes; ++i) s[i] += kEntryToBase * e[i];  // eq. 9
      }
    }
    normalise_neglog(s, classes, kBaseUnitsPerNat, out);
    return true;
  }
  if (r.size() == 0) return false;
  if (!inside_horizon(r.newest_seq())) return false;
  std::fill(s, s + classes, 0);
  std::uint32_t used = 0;
  for (std::uint32_t k = 0; k < r.size(); ++k) {
    const std::uint32_t slot = r.slot(k);
    if (!entry_in_time(r.seq(slot))) continue;
    const std::uint8_t* e = r.entry(slot);
    for (std::uint32_t i = 0; i < classes; ++i) s[i] += e[i];  // eq. 9 over the window's scans
    ++used;
  }
  if (used == 0) return false;
  normalise_neglog(s, classes, kEntryUnitsPerNat, out);
  return true;
}

namespace {

/// Scan block o of the update range (in shard order when `order` is given).
inline const MapStore::ScanBlock& scan_block_at(const MapStore& s, const std::uint32_t* order,
                                                std::uint32_t o) {
  return s.scan_blocks[order != nullptr ? order[o] : o];
}

/// Pass 1 of a block update: find or create the blocks (no rehash in between: pointers stay
/// valid), with the hash probes prefetched a few blocks ahead. The caller reserved room in every
/// shard.
void find_blocks(MapStore& s, const std::uint32_t* order, std::uint32_t begin, std::uint32_t end,
                 ShardStats& stats) {
  Block** const ptrs = s.block_ptrs.data();
  const auto at = [&](std::uint32_t o) -> const MapStore::ScanBlock& {
    return scan_block_at(s, order, o);
  };
  for (std::uint32_t o = begin; o < end; ++o) {
    if (o + 8 < end) {
      const std::uint64_t k4 = at(o + 8).key;
      s.shards[shard_of(k4)].blocks.prefetch(k4);
    }
    const MapStore::ScanBlock& sb = at(o);
    Shard& sh = s.shards[shard_of(sb.key)];
    Block& b = sh.blocks[sb.key];
    const std::uint64_t created = sb.touched & ~b.mask;
    if (created != 0) {
      s.reshape_block(b, b.mask | sb.touched);
      const int nc = std::popcount(created);
      stats.created += static_cast<std::size_t>(nc);
      sh.voxels += static_cast<std::size_t>(nc);
    }
    ptrs[o] = &b;
  }
}

/// Pass 2 of a block update: the voxels' running mean and count, then eq. 6 (as eq. 7–12) into
/// the voxel (infinite horizon) or the observation into its window, old entries dropped or folded.
template <int kCP>
void update_voxels(MapStore& s, const std::uint32_t* order, std::uint32_t begin, std::uint32_t end,
                   std::uint32_t seq, ShardStats& stats) {
  const Layout& layout = s.layout;
  const std::uint32_t C = s.classes;
  const std::uint32_t Cp = kCP > 0 ? static_cast<std::uint32_t>(kCP) : s.padded_classes;
  const float vs = s.config.voxel_size_m;
  const std::int32_t cap = s.base_cap;
  const bool time_window = s.config.window_seconds > 0.0;
  const std::uint32_t* const acc_count = s.acc_count.data();
  const float* const acc_pos = s.acc_pos.data();
  const std::int32_t* const obs = s.obs.data();
  const std::int32_t* const local_slots = s.local_slots.data();
  Block** const ptrs = s.block_ptrs.data();
  const auto at = [&](std::uint32_t o) -> const MapStore::ScanBlock& {
    return scan_block_at(s, order, o);
  };
  // Prefetching the records of the block after next.
  for (std::uint32_t o = begin; o < end; ++o) {
    if (o + 4 < end) {
      const Block* nb = ptrs[o + 4];
      const std::size_t bytes = static_cast<std::size_t>(std::popcount(nb->mask)) * layout.stride;
      for (std::size_t off = 0; off < bytes && off < 256; off += 64) {
        __builtin_prefetch(nb->data + off, 1);
      }
    }
    const MapStore::ScanBlock& sb = at(o);
    Block& b = *ptrs[o];
    const std::uint64_t new_mask = b.mask;
    for (std::uint64_t bits = sb.touched; bits != 0; bits &= bits - 1) {
      const int l = std::countr_zero(bits);
      const int rank = std::popcount(new_mask & ((std::uint64_t{1} << l) - 1));
      const Record r = s.record(b, rank);
      const auto a = static_cast<std::size_t>(local_slots[sb.slot_base + static_cast<unsigned>(l)]);
      const std::uint32_t k = acc_count[a];
      ++stats.touched;

      // Running mean position and count.
      const std::uint32_t n0 = r.count();
      const float inv_w = 1.f / (static_cast<float>(n0) + static_cast<float>(k));
      for (int axis = 0; axis < 3; ++axis) {
        const float old = n0 > 0 ? decode_mean(r.mean(axis), vs) : 0.f;
        const float m =
            (old * static_cast<float>(n0) + acc_pos[4 * a + static_cast<unsigned>(axis)]) * inv_w;
        r.set_mean(axis, encode_mean(m, s.inv_voxel));
      }
      r.set_count(n0 > std::numeric_limits<std::uint32_t>::max() - k
                      ? std::numeric_limits<std::uint32_t>::max()
                      : n0 + k);

      const std::int32_t* w = obs + a * Cp;
      if (!layout.has_window) {
        bayes_update(r.base(), w, C, Cp, cap);  // eq. 6, as eq. 9–12 (simd/kernels.hpp)
        continue;
      }
      // Window: drop or fold entries that left the time window, and the oldest when full.
      std::uint32_t head = r.head();
      std::uint32_t size = r.size();
      const auto pop_front = [&] {
        if (layout.has_base) s.fold_entry(r, head);
        head = head + 1 == layout.window ? 0 : head + 1;
        --size;
        ++stats.evicted;
        r.set_head(head);
        r.set_size(size);
      };
      if (time_window) {
        while (size > 0 && !s.entry_in_time(r.seq(head))) pop_front();
      }
      if (size == layout.window) pop_front();
      std::uint32_t slot = head + size;
      if (slot >= layout.window) slot -= layout.window;
      r.push_seq(slot, seq);
      std::uint8_t* e = r.entry(slot);
      for (std::uint32_t i = 0; i < C; ++i) {
        e[i] = static_cast<std::uint8_t>(std::min(w[i], kEntryMax));  // eq. 8's L_{i,k}, kept
      }
      r.set_size(size + 1);
    }
  }
}

template <int kCP>
void update_blocks_lanes(MapStore& s, const std::uint32_t* order, std::uint32_t begin,
                         std::uint32_t end, std::uint32_t seq, ShardStats& stats) {
  find_blocks(s, order, begin, end, stats);
  update_voxels<kCP>(s, order, begin, end, seq, stats);
}

/// Eq. 8 for every voxel of the scan at once: L_k = log of the merged observation (mean of its
/// points' rows), floored, in storage units (1/16 nat for window entries, else 1/128).
/// With weights, the log is scaled by the mean weight of the voxel's points (kept in the 4th lane
/// of its position accumulator).
void merged_observations(MapStore& s, std::uint32_t Cp, bool weighted) {
  const std::size_t na = s.n_acc;
  const std::uint32_t* const acc_count = s.acc_count.data();
  const float* const acc_prob = s.acc_prob.data();
  const float* const acc_pos = s.acc_pos.data();
  const float floor_p = std::exp(kObservationFloorLog);
  const float units = s.layout.has_window ? kEntryUnitsPerNat : kBaseUnitsPerNat;
  for (std::size_t a = 0; a < na; ++a) {
    const float inv_k = 1.f / static_cast<float>(acc_count[a]);
    // w̄ = sum / count exactly (all-1 weights give exactly the unweighted observation).
    const float scale =
        weighted ? units * (acc_pos[4 * a + 3] / static_cast<float>(acc_count[a])) : units;
    // Eq. 8: L_{i,k} = log P(l_i | X_k) (stored negated, in storage units).
    observation_row(acc_prob + a * Cp, inv_k, floor_p, scale, s.obs.data() + a * Cp, Cp);
  }
}

/// Per-scan scratch: grows to the largest scan and is reused (no allocation or clearing per scan).
void reserve_scan_scratch(MapStore& s, std::size_t n, std::uint32_t Cp) {
  s.scan_block_index.begin();
  s.scan_blocks.clear();
  if (s.acc_count.size() < n) {
    s.acc_count.resize(n);
    s.acc_prob.resize(n * Cp);
    s.acc_pos.resize(n * 4);
    s.obs.resize(n * Cp);
  }
  if (s.local_slots.empty()) s.local_slots.resize(std::size_t{kBlockVoxels} << 10);
}

/// Voxel → accumulator of the scan: the scan's blocks (found through the scan table, the last one
/// cached) with 64 accumulator slots each; a voxel's accumulator is zeroed when first seen.
struct VoxelAccumulators {
  MapStore& s;
  std::uint32_t Cp;
  std::int32_t* local_slots;
  std::uint32_t n_acc = 0;
  std::uint32_t n_slots = 0;
  std::uint64_t last_bk = ~std::uint64_t{0};
  std::uint32_t last_sb = 0;

  std::size_t of(std::int64_t ix, std::int64_t iy, std::int64_t iz) {
    const std::uint64_t bk = pack_key(ix >> kBlockShift, iy >> kBlockShift, iz >> kBlockShift);
    if (bk != last_bk) {
      bool inserted = false;
      last_sb = s.scan_block_index.find_or_insert(
          bk, static_cast<std::uint32_t>(s.scan_blocks.size()), inserted);
      if (inserted) {
        if (n_slots + kBlockVoxels > s.local_slots.size()) {
          s.local_slots.resize(2 * s.local_slots.size());
          local_slots = s.local_slots.data();
        }
        s.scan_blocks.push_back({bk, 0, n_slots});
        std::fill_n(local_slots + n_slots, kBlockVoxels, -1);
        n_slots += kBlockVoxels;
      }
      last_bk = bk;
    }
    MapStore::ScanBlock& sb = s.scan_blocks[last_sb];
    const int l = static_cast<int>((ix & 3) | ((iy & 3) << 2) | ((iz & 3) << 4));
    std::int32_t& slot = local_slots[sb.slot_base + static_cast<unsigned>(l)];
    if (slot < 0) {
      slot = static_cast<std::int32_t>(n_acc);
      s.acc_count[n_acc] = 0;
      std::fill_n(s.acc_prob.data() + std::size_t{n_acc} * Cp, Cp, 0.f);
      std::fill_n(s.acc_pos.data() + std::size_t{n_acc} * 4, 4, 0.f);
      ++n_acc;
      sb.touched |= std::uint64_t{1} << l;
    }
    return static_cast<std::size_t>(slot);
  }
};

/// Groups the scan's points by block and voxel, summing probability rows and positions.
/// kCP = padded class count (0 = runtime): rows are read kCP wide, lanes >= C masked out.
template <int kCP>
void group_points(MapStore& s, const PointCloud& pts, const ClassProbabilities& probs,
                  std::span<const float> weights, IntegrateResult& res) {
  const std::size_t n = pts.size();
  const std::uint32_t C = s.classes;
  const std::uint32_t Cp = kCP > 0 ? static_cast<std::uint32_t>(kCP) : s.padded_classes;
  const float inv = s.inv_voxel;
  const float vs = s.config.voxel_size_m;
  const float tol = s.config.probability_sum_tolerance;
  const float* const P = probs.data();
  const float* const X = pts.x.data();
  const float* const Y = pts.y.data();
  const float* const Z = pts.z.data();
  alignas(32) float tail_row[256];
  const std::size_t total = n * C;

  reserve_scan_scratch(s, n, Cp);
  VoxelAccumulators voxels{s, Cp, s.local_slots.data()};
  std::uint32_t* const acc_count = s.acc_count.data();
  float* const acc_prob = s.acc_prob.data();
  float* const acc_pos = s.acc_pos.data();
  // Rows are C wide; reading Cp values is safe for rows below safe_rows (later rows: a copy).
  const std::size_t safe_rows = total >= Cp ? (total - Cp) / C + 1 : 0;
  const float* const Wt = weights.empty() ? nullptr : weights.data();
  std::size_t non_finite = 0, bad_rows = 0, out_of_range = 0, bad_weights = 0, integrated = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const float x = X[i], y = Y[i], z = Z[i];
    const float fx = x * inv, fy = y * inv, fz = z * inv;
    // One test for the common case (false for NaN and Inf too); classify only when it fails.
    if (!(std::fabs(fx) < kMaxIndex && std::fabs(fy) < kMaxIndex && std::fabs(fz) < kMaxIndex))
        [[unlikely]] {
      if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) {
        ++non_finite;
      } else {
        ++out_of_range;
      }
      continue;
    }
    const float* row = P + i * C;
    if (i >= safe_rows) [[unlikely]] {
      std::fill(tail_row, tail_row + Cp, 0.f);
      std::copy_n(row, C, tail_row);
      row = tail_row;
    }
    if (!row_ok(row, C, Cp, tol)) [[unlikely]] {
      ++bad_rows;
      continue;
    }
    const float w = Wt != nullptr ? Wt[i] : 1.f;
    if (!valid_weight(w)) [[unlikely]] {
      ++bad_weights;
      continue;
    }
    const auto ix = static_cast<std::int64_t>(std::floor(fx));
    const auto iy = static_cast<std::int64_t>(std::floor(fy));
    const auto iz = static_cast<std::int64_t>(std::floor(fz));
    const std::size_t a = voxels.of(ix, iy, iz);
    ++acc_count[a];
    accumulate_row(acc_prob + a * Cp, row, C, Cp);
    acc_pos[4 * a + 0] += x - static_cast<float>(ix) * vs;
    acc_pos[4 * a + 1] += y - static_cast<float>(iy) * vs;
    acc_pos[4 * a + 2] += z - static_cast<float>(iz) * vs;
    acc_pos[4 * a + 3] += w;
    ++integrated;
  }
  res.skipped_non_finite_point += non_finite;
  res.skipped_bad_probabilities += bad_rows;
  res.skipped_out_of_range += out_of_range;
  res.skipped_bad_weight += bad_weights;
  res.points_integrated += integrated;
  s.n_acc = voxels.n_acc;
  merged_observations(s, Cp, Wt != nullptr);
}

}  // namespace

void MapStore::update_blocks(const std::uint32_t* order, std::uint32_t begin, std::uint32_t end,
                             std::uint32_t seq, ShardStats& stats) {
  if (padded_classes == 8) return update_blocks_lanes<8>(*this, order, begin, end, seq, stats);
  if (padded_classes == 16) return update_blocks_lanes<16>(*this, order, begin, end, seq, stats);
  return update_blocks_lanes<0>(*this, order, begin, end, seq, stats);
}

void MapStore::expire_scans(ShardStats& stats) {
  const std::uint32_t current = static_cast<std::uint32_t>(scans.size() - 1);
  while (!expiry.empty()) {
    ExpiryList& front = expiry.front();
    const bool outside =
        config.window_seconds > 0.0
            ? front.stamp < latest_stamp - from_seconds(config.window_seconds)
            : static_cast<std::uint64_t>(front.seq) + config.window_scans <= current;
    if (!outside) break;
    for (const std::uint64_t bk : front.blocks) {
      Shard& sh = shards[shard_of(bk)];
      const auto it = sh.blocks.find(bk);
      if (it == sh.blocks.end()) continue;
      Block& b = it->second;
      std::uint64_t remove = 0;
      int rank = 0;
      for (std::uint64_t bits = b.mask; bits != 0; bits &= bits - 1, ++rank) {
        const Record r = record(b, rank);
        if (r.size() == 0 || inside_horizon(r.newest_seq())) continue;
        ++stats.expired;
        if (layout.has_base) {
          for (std::uint32_t k = 0; k < r.size(); ++k) fold_entry(r, r.slot(k));
          stats.evicted += r.size();
          r.set_size(0);
          r.set_head(0);
        } else {
          remove |= bits & (~bits + 1);
        }
      }
      if (remove != 0) {
        reshape_block(b, b.mask & ~remove);
        sh.voxels -= static_cast<std::size_t>(std::popcount(remove));
        if (b.mask == 0) sh.blocks.erase(it);
      }
    }
    front.blocks.clear();
    spare_lists.push_back(std::move(front.blocks));
    expiry.pop_front();
  }
}

void MapStore::pregrow() {
  // Grow the fullest shard early (at most one per scan) so that absl's own growth at 7/8 load
  // never hits many shards in the same scan: a rehash costs 1/64 of the index at a time.
  int best = -1;
  double best_load = 0.75;
  for (int s = 0; s < kShards; ++s) {
    const auto& t = shards[s].blocks;
    if (t.capacity() < 64) continue;
    const double load = static_cast<double>(t.size()) / static_cast<double>(t.capacity());
    if (load > best_load) {
      best_load = load;
      best = s;
    }
  }
  if (best >= 0) shards[best].blocks.reserve(shards[best].blocks.capacity());
}

std::size_t MapStore::scratch_bytes() const {
  return scan_block_index.bytes() + obs.capacity() * 4 +
         scan_blocks.capacity() * sizeof(ScanBlock) + local_slots.capacity() * 4 +
         acc_prob.capacity() * 4 + acc_pos.capacity() * 4 + acc_count.capacity() * 4 +
         shard_order.capacity() * 4;
}

}  // namespace detail

using detail::MapStore;

SemanticMap::SemanticMap(MapConfig config, std::size_t num_classes)
    : store_(std::make_unique<MapStore>(config, num_classes)) {}
SemanticMap::~SemanticMap() = default;
SemanticMap::SemanticMap(SemanticMap&&) noexcept = default;
SemanticMap& SemanticMap::operator=(SemanticMap&&) noexcept = default;

const MapConfig& SemanticMap::config() const { return store_->config; }
std::size_t SemanticMap::num_classes() const { return store_->classes; }
std::size_t SemanticMap::size() const { return store_->voxel_count(); }
std::size_t SemanticMap::scans_integrated() const { return store_->scans.size(); }

bool SemanticMap::has_horizon(Horizon h) const {
  return h == Horizon::infinite ? store_->layout.has_base : store_->layout.has_window;
}

MapMemory SemanticMap::memory() const {
  const MapStore& s = *store_;
  MapMemory m;
  for (const auto& p : s.pools) {
    m.voxel_bytes += p.bytes();
    m.voxel_free_bytes += p.free_bytes();
  }
  for (const auto& sh : s.shards) {
    m.index_bytes +=
        sh.blocks.capacity() * (sizeof(std::pair<const std::uint64_t, detail::Block>) + 1);
  }
  m.horizon_bytes = s.scans.capacity() * sizeof(detail::ScanInfo);
  for (const auto& e : s.expiry) m.horizon_bytes += e.blocks.capacity() * 8 + sizeof(e);
  for (const auto& e : s.spare_lists) m.horizon_bytes += e.capacity() * 8;
  m.scratch_bytes = s.scratch_bytes();
  return m;
}

namespace {
/// Whether p lies within the key range (false for NaN / Inf).
bool in_key_range(const Eigen::Vector3f& p, float inv) {
  return std::fabs(p.x() * inv) < detail::kMaxIndex && std::fabs(p.y() * inv) < detail::kMaxIndex &&
         std::fabs(p.z() * inv) < detail::kMaxIndex;
}
}  // namespace

VoxelIndex SemanticMap::voxel_index(const Eigen::Vector3f& p_W) const {
  const float inv = store_->inv_voxel;
  ensure<RangeError>(in_key_range(p_W, inv), "map: point ({}, {}, {}) is outside the map's range",
                     p_W.x(), p_W.y(), p_W.z());
  return {static_cast<int>(std::floor(p_W.x() * inv)), static_cast<int>(std::floor(p_W.y() * inv)),
          static_cast<int>(std::floor(p_W.z() * inv))};
}

Eigen::Vector3f SemanticMap::voxel_center(const VoxelIndex& index) const {
  return (index.cast<float>() + Eigen::Vector3f::Constant(0.5f)) * store_->config.voxel_size_m;
}

namespace {

/// Throws InputError for inconsistent arrays, and (bad_input = error) naming the first bad point.
void check_scan(const MapStore& s, const PointCloud& points_W,
                const ClassProbabilities& probabilities, std::span<const float> weights,
                std::uint64_t scan_id) {
  const std::size_t n = points_W.size();
  const std::uint32_t C = s.classes;
  ensure<InputError>(points_W.y.size() == n && points_W.z.size() == n,
                     "map integrate (scan {}): point arrays differ in length (x {}, y {}, z {})",
                     scan_id, n, points_W.y.size(), points_W.z.size());
  ensure<InputError>(probabilities.rows() == n,
                     "map integrate (scan {}): {} probability rows for {} points", scan_id,
                     probabilities.rows(), n);
  ensure<InputError>(n == 0 || probabilities.classes() == C,
                     "map integrate (scan {}): probabilities have {} classes, the map has {}",
                     scan_id, probabilities.classes(), C);
  ensure<InputError>(weights.empty() || weights.size() == n,
                     "map integrate (scan {}): {} observation weights for {} points", scan_id,
                     weights.size(), n);
  ensure<InputError>(s.scans.size() < std::numeric_limits<std::uint32_t>::max() - 1,
                     "map integrate: too many scans");

  const float inv = s.inv_voxel;
  const float tol = s.config.probability_sum_tolerance;
  const float* const P = probabilities.data();
  const float* const X = points_W.x.data();
  const float* const Y = points_W.y.data();
  const float* const Z = points_W.z.data();

  // Point status: 0 ok, 1 non-finite coordinate, 2 bad probabilities, 3 out of range, 4 bad
  // weight.
  const auto status = [&](std::size_t i) -> int {
    const float x = X[i], y = Y[i], z = Z[i];
    if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) return 1;
    const float* row = P + i * C;
    bool ok = true;
    float sum = 0.f;
    for (std::uint32_t c = 0; c < C; ++c) {
      ok &= (row[c] >= 0.f) & (row[c] <= 1.f + tol);
      sum += row[c];
    }
    if (!ok || !(std::fabs(sum - 1.f) <= tol)) return 2;
    if (!(std::fabs(x * inv) < detail::kMaxIndex && std::fabs(y * inv) < detail::kMaxIndex &&
          std::fabs(z * inv) < detail::kMaxIndex)) {
      return 3;
    }
    if (!weights.empty() && !detail::valid_weight(weights[i])) return 4;
    return 0;
  };
  if (s.config.bad_input == BadInput::error) {
    for (std::size_t i = 0; i < n; ++i) {
      const int st = status(i);
      if (st == 0) continue;
      const char* what = st == 1   ? "has a non-finite coordinate"
                         : st == 2 ? "has a probability row that is negative, non-finite or "
                                     "does not sum to 1"
                         : st == 3 ? "lies beyond ±2^20 voxels from the origin"
                                   : "has an observation weight that is non-finite or outside "
                                     "[0, 1]";
      fail<InputError>("map integrate (scan {}): point {} {}", scan_id, i, what);
    }
  }
}

/// The scan's blocks in shard order (shard_begin, shard_order), with room for every new block in
/// each shard so that block pointers stay valid during the update.
void order_blocks_by_shard(MapStore& s) {
  s.shard_begin.fill(0);
  for (const auto& sb : s.scan_blocks) ++s.shard_begin[detail::shard_of(sb.key) + 1];
  for (int k = 0; k < detail::kShards; ++k) s.shard_begin[k + 1] += s.shard_begin[k];
  s.shard_order.resize(s.scan_blocks.size());
  s.block_ptrs.resize(s.scan_blocks.size());
  {
    std::array<std::uint32_t, detail::kShards> fill{};
    for (std::uint32_t b = 0; b < s.scan_blocks.size(); ++b) {
      const int sh = detail::shard_of(s.scan_blocks[b].key);
      s.shard_order[s.shard_begin[sh] + fill[sh]++] = b;
    }
  }
  for (int sh = 0; sh < detail::kShards; ++sh) {
    auto& t = s.shards[sh].blocks;
    t.reserve(t.size() + (s.shard_begin[sh + 1] - s.shard_begin[sh]));
  }
}

/// Every shard's blocks updated with scan seq (eq. 7–13 per voxel), in parallel when the map has
/// threads.
void update_shards(MapStore& s, std::uint32_t seq,
                   std::array<detail::ShardStats, detail::kShards>& stats) {
  if (s.arena) {
    ForkJoinEdges edges;
    edges.fork();
    s.arena->execute([&] {
      tbb::parallel_for(tbb::blocked_range<int>(0, detail::kShards, 1),
                        [&](const tbb::blocked_range<int>& r) {
                          edges.enter();
                          for (int sh = r.begin(); sh < r.end(); ++sh) {
                            s.update_blocks(s.shard_order.data(), s.shard_begin[sh],
                                            s.shard_begin[sh + 1], seq, stats[sh]);
                          }
                          edges.leave();
                        });
    });
    edges.join();
  } else {
    // One thread: in the order the blocks were first seen (scratch memory stays sequential).
    s.update_blocks(nullptr, 0, static_cast<std::uint32_t>(s.scan_blocks.size()), seq, stats[0]);
  }
}

/// Voxels that left the horizon: freed (window) or their window folded (both).
detail::ShardStats expire_voxels(MapStore& s, std::uint32_t seq, Stamp stamp) {
  detail::ShardStats expiry_stats;
  if (s.layout.has_window && s.config.outside_horizon == OutsideHorizon::free) {
    detail::ExpiryList list;
    list.seq = seq;
    list.stamp = stamp;
    if (!s.spare_lists.empty()) {
      list.blocks = std::move(s.spare_lists.back());
      s.spare_lists.pop_back();
    }
    list.blocks.reserve(s.scan_blocks.size());
    for (const auto& sb : s.scan_blocks) list.blocks.push_back(sb.key);
    s.expiry.push_back(std::move(list));
    s.expire_scans(expiry_stats);
  }
  return expiry_stats;
}

}  // namespace

IntegrateResult SemanticMap::integrate(const PointCloud& points_W,
                                       const ClassProbabilities& probabilities,
                                       std::uint64_t scan_id, Stamp stamp) {
  return integrate(points_W, probabilities, {}, scan_id, stamp);
}

IntegrateResult SemanticMap::integrate(const PointCloud& points_W,
                                       const ClassProbabilities& probabilities,
                                       std::span<const float> weights, std::uint64_t scan_id,
                                       Stamp stamp) {
  MapStore& s = *store_;
  check_scan(s, points_W, probabilities, weights, scan_id);
  IntegrateResult res;
  res.points_in = points_W.size();

  // 1. Group the scan's points by voxel (points of one scan in one voxel become one
  //    observation: the mean of their rows), and take the log of each merged row (eq. 8).
  if (s.padded_classes == 8) {
    detail::group_points<8>(s, points_W, probabilities, weights, res);
  } else if (s.padded_classes == 16) {
    detail::group_points<16>(s, points_W, probabilities, weights, res);
  } else {
    detail::group_points<0>(s, points_W, probabilities, weights, res);
  }

  // 2. Register the scan (its sequence number is what window entries store).
  const auto seq = static_cast<std::uint32_t>(s.scans.size());
  s.scans.push_back({scan_id, stamp});
  s.latest_stamp = seq == 0 ? stamp : std::max(s.latest_stamp, stamp);

  // 3. Sort the scan's blocks by shard, then update each shard (eq. 6 as eq. 7–13 per voxel).
  order_blocks_by_shard(s);
  std::array<detail::ShardStats, detail::kShards> stats{};
  update_shards(s, seq, stats);

  // 4. Voxels that left the horizon: free them (window) or fold their window (both).
  const detail::ShardStats expiry_stats = expire_voxels(s, seq, stamp);

  // 5. Keep hash-table growth incremental.
  s.pregrow();

  for (const auto& st : stats) {
    res.voxels_touched += st.touched;
    res.voxels_created += st.created;
    res.window_scans_evicted += st.evicted;
  }
  res.voxels_expired = expiry_stats.expired;
  res.window_scans_evicted += expiry_stats.evicted;
  return res;
}

namespace {

/// Fills `info` from the record of voxel v; false when the voxel is empty for h.
bool fill_voxel_info(const MapStore& store, const std::byte* p, const VoxelIndex& v, Horizon h,
                     VoxelInfo& info) {
  const detail::Record r{const_cast<std::byte*>(p), &store.layout};
  info.probabilities.resize(store.classes);
  if (!store.probabilities(r, h, info.probabilities.data())) return false;
  info.index = v;
  const float vs = store.config.voxel_size_m;
  for (int a = 0; a < 3; ++a) {
    info.mean_W[a] = static_cast<float>(v[a]) * vs + detail::decode_mean(r.mean(a), vs);
  }
  info.count = r.count();
  info.window_size = store.layout.has_window ? r.size() : 0;
  info.label = argmax(info.probabilities.data(), store.classes);
  info.entropy = entropy(info.probabilities.data(), store.classes);
  return true;
}

/// Throws Error naming `what` (map query, iteration, extract) when the map keeps no horizon h.
void require_horizon(const SemanticMap& map, Horizon h, const char* what) {
  ensure(map.has_horizon(h), "{}: this map (mode {}) keeps no {} horizon", what,
         static_cast<int>(map.config().mode), h == Horizon::infinite ? "infinite" : "window");
}

}  // namespace

std::optional<VoxelInfo> SemanticMap::voxel_at(const Eigen::Vector3f& p_W, Horizon h) const {
  require_horizon(*this, h, "map query");
  if (!in_key_range(p_W, store_->inv_voxel)) return std::nullopt;
  const VoxelIndex v = voxel_index(p_W);
  const std::byte* p = store_->find(v);
  if (p == nullptr) return std::nullopt;
  VoxelInfo info;
  if (!fill_voxel_info(*store_, p, v, h, info)) return std::nullopt;
  return info;
}

void SemanticMap::add_voxel_keys(const PointCloud& points_W,
                                 std::vector<std::uint64_t>& keys) const {
  const double inv = 1.0 / store_->config.voxel_size_m;
  keys.reserve(keys.size() + points_W.size());
  std::uint64_t last = ~std::uint64_t{0};  // not a key (63 bits)
  for (std::size_t i = 0; i < points_W.size(); ++i) {
    const auto k = voxel_key_of(points_W.point(i), inv);
    // Neighbouring points often share a voxel: repeats in a row are left out before the sort.
    if (k && *k != last) keys.push_back(last = *k);
  }
  std::sort(keys.begin(), keys.end());
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
}

void SemanticMap::voxels_at(std::span<const std::uint64_t> keys, Horizon h,
                            std::vector<VoxelInfo>& out) const {
  require_horizon(*this, h, "map query");
  out.reserve(out.size() + keys.size());
  for (const std::uint64_t key : keys) {
    const VoxelIndex v = unpack_voxel_key(key);
    const std::byte* p = store_->find(v);
    if (p == nullptr) continue;
    if (!fill_voxel_info(*store_, p, v, h, out.emplace_back())) out.pop_back();
  }
}

bool SemanticMap::probabilities_at(const Eigen::Vector3f& p_W, Horizon h,
                                   std::span<float> out) const {
  require_horizon(*this, h, "map query");
  ensure(out.size() >= store_->classes, "map query: output span has {} values, need {}", out.size(),
         store_->classes);
  if (!in_key_range(p_W, store_->inv_voxel)) return false;
  const std::byte* p = store_->find(voxel_index(p_W));
  if (p == nullptr) return false;
  std::vector<float> tmp(store_->classes);
  if (!store_->probabilities({const_cast<std::byte*>(p), &store_->layout}, h, tmp.data())) {
    return false;
  }
  std::copy(tmp.begin(), tmp.end(), out.begin());
  return true;
}

std::optional<Label> SemanticMap::label_at(const Eigen::Vector3f& p_W, Horizon h) const {
  const auto v = voxel_at(p_W, h);
  if (!v) return std::nullopt;
  return v->label;
}

std::optional<float> SemanticMap::entropy_at(const Eigen::Vector3f& p_W, Horizon h) const {
  const auto v = voxel_at(p_W, h);
  if (!v) return std::nullopt;
  return v->entropy;
}

std::uint32_t SemanticMap::count_at(const Eigen::Vector3f& p_W) const {
  if (!in_key_range(p_W, store_->inv_voxel)) return 0;
  const std::byte* p = store_->find(voxel_index(p_W));
  if (p == nullptr) return 0;
  return detail::Record{const_cast<std::byte*>(p), &store_->layout}.count();
}

namespace {

/// Visits blocks (optionally sorted by key) and their voxels with probabilities for h.
template <typename F>
void visit(const MapStore& s, Horizon h, bool sorted, F&& f) {
  std::vector<std::pair<std::uint64_t, const detail::Block*>> blocks;
  for (const auto& sh : s.shards) {
    for (const auto& [k, b] : sh.blocks) blocks.emplace_back(k, &b);
  }
  if (sorted) std::sort(blocks.begin(), blocks.end());
  std::vector<float> probs(s.classes);
  const float vs = s.config.voxel_size_m;
  VoxelView view;
  for (const auto& [key, b] : blocks) {
    const VoxelIndex bi = detail::unpack_key(key);
    int rank = 0;
    for (std::uint64_t bits = b->mask; bits != 0; bits &= bits - 1, ++rank) {
      const detail::Record r = s.record(*b, rank);
      if (!s.probabilities(r, h, probs.data())) continue;
      view.index = detail::voxel_of(bi, std::countr_zero(bits));
      for (int a = 0; a < 3; ++a) {
        view.mean_W[a] =
            static_cast<float>(view.index[a]) * vs + detail::decode_mean(r.mean(a), vs);
      }
      view.count = r.count();
      view.window_size = s.layout.has_window ? r.size() : 0;
      view.probabilities = probs;
      view.label = argmax(probs.data(), s.classes);
      f(view);
    }
  }
}

}  // namespace

void SemanticMap::for_each(Horizon h, const std::function<void(const VoxelView&)>& f) const {
  require_horizon(*this, h, "map iteration");
  visit(*store_, h, false, f);
}

SemanticCloud SemanticMap::extract(Horizon h) const {
  require_horizon(*this, h, "map extract");
  SemanticCloud cloud;
  cloud.points.frame_id = "world";
  const std::size_t cap = size();
  cloud.points.x.reserve(cap);
  cloud.points.y.reserve(cap);
  cloud.points.z.reserve(cap);
  std::vector<float> probs;
  probs.reserve(cap * store_->classes);
  visit(*store_, h, true, [&](const VoxelView& v) {
    cloud.points.x.push_back(v.mean_W.x());
    cloud.points.y.push_back(v.mean_W.y());
    cloud.points.z.push_back(v.mean_W.z());
    probs.insert(probs.end(), v.probabilities.begin(), v.probabilities.end());
    cloud.labels.push_back(v.label);
  });
  cloud.probabilities.resize(cloud.points.x.size(), store_->classes);
  std::copy(probs.begin(), probs.end(), cloud.probabilities.data());
  return cloud;
}

}  // namespace semfuse::map
