#pragma once
/// Naive reference implementations of the semantic map (test support, also the benchmark
/// baseline): a std::unordered_map of plain voxels with float/double log-probabilities and a
/// std::deque window, written for clarity; and the product form of eq. 6 (SemanticFusion).

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <deque>
#include <map>
#include <unordered_map>
#include <vector>

#include "semfuse/core/point_cloud.hpp"
#include "semfuse/core/probabilities.hpp"
#include "semfuse/map/semantic_map.hpp"

namespace semfuse::map::naive {

/// Eq. 6 as SemanticFusion computes it: multiply, then divide by the sum (in float).
inline void product_update(std::vector<float>& p, const std::vector<float>& obs) {
  float sum = 0.f;
  for (std::size_t i = 0; i < p.size(); ++i) {
    p[i] *= obs[i];
    sum += p[i];
  }
  for (auto& v : p) v = sum > 0.f ? v / sum : 0.f;
}

/// Eq. 9–12 in double: L += l, L −= max + log Σ exp(L − max).
inline void log_update(std::vector<double>& L, const std::vector<double>& l) {
  double m = -1e300;
  for (std::size_t i = 0; i < L.size(); ++i) {
    L[i] += l[i];
    m = std::max(m, L[i]);
  }
  double s = 0.0;
  for (double v : L) s += std::exp(v - m);
  const double n = std::log(s);
  for (double& v : L) v -= m + n;
}

/// Normalised probabilities from log values.
inline std::vector<float> to_probabilities(const std::vector<double>& L) {
  const double m = *std::max_element(L.begin(), L.end());
  std::vector<double> e(L.size());
  double s = 0.0;
  for (std::size_t i = 0; i < L.size(); ++i) s += e[i] = std::exp(L[i] - m);
  std::vector<float> p(L.size());
  for (std::size_t i = 0; i < L.size(); ++i) p[i] = static_cast<float>(e[i] / s);
  return p;
}

/// A plain voxel.
struct Voxel {
  std::vector<double> L;  ///< infinite-horizon log-probabilities
  double mean[3] = {0, 0, 0};
  std::uint64_t count = 0;
  struct Entry {
    std::uint64_t seq;
    Stamp stamp;
    std::vector<double> l;
  };
  std::deque<Entry> window;
  std::uint64_t last_seq = 0;
};

/// The map semantics of SemanticMap, computed the obvious way.
class NaiveMap {
 public:
  /// quantize_entries: round window log-probabilities to the map's 1/16-nat steps.
  NaiveMap(MapConfig config, std::size_t classes, bool quantize_entries = false)
      : config_(config), classes_(classes), quantize_(quantize_entries) {}

  static std::uint64_t key(std::int64_t x, std::int64_t y, std::int64_t z) {
    const std::int64_t o = std::int64_t{1} << 20;
    return (static_cast<std::uint64_t>(x + o) << 42) | (static_cast<std::uint64_t>(y + o) << 21) |
           static_cast<std::uint64_t>(z + o);
  }
  static VoxelIndex index(std::uint64_t k) {
    const std::int64_t o = std::int64_t{1} << 20;
    const std::uint64_t m = (1u << 21) - 1;
    return {static_cast<int>(static_cast<std::int64_t>((k >> 42) & m) - o),
            static_cast<int>(static_cast<std::int64_t>((k >> 21) & m) - o),
            static_cast<int>(static_cast<std::int64_t>(k & m) - o)};
  }

  void integrate(const PointCloud& pts, const ClassProbabilities& probs, Stamp stamp) {
    const bool has_base = config_.mode != HorizonMode::window;
    const bool has_window = config_.mode != HorizonMode::infinite;
    struct Acc {
      std::vector<double> p;
      double pos[3] = {0, 0, 0};
      std::uint64_t n = 0;
    };
    std::map<std::uint64_t, Acc> scan;
    for (std::size_t i = 0; i < pts.size(); ++i) {
      const float inv = 1.f / config_.voxel_size_m;
      const auto ix = static_cast<std::int64_t>(std::floor(pts.x[i] * inv));
      const auto iy = static_cast<std::int64_t>(std::floor(pts.y[i] * inv));
      const auto iz = static_cast<std::int64_t>(std::floor(pts.z[i] * inv));
      Acc& a = scan[key(ix, iy, iz)];
      if (a.p.empty()) a.p.assign(classes_, 0.0);
      for (std::size_t c = 0; c < classes_; ++c) a.p[c] += probs(i, c);
      a.pos[0] += pts.x[i];
      a.pos[1] += pts.y[i];
      a.pos[2] += pts.z[i];
      ++a.n;
    }
    const std::uint64_t seq = stamps_.size();
    stamps_.push_back(stamp);
    latest_ = seq == 0 ? stamp : std::max(latest_, stamp);
    const double floor_log = -255.0 / 16.0;
    for (auto& [k, a] : scan) {
      auto [it, inserted] = voxels_.try_emplace(k);
      Voxel& v = it->second;
      if (inserted) v.L.assign(classes_, -std::log(static_cast<double>(classes_)));
      for (int d = 0; d < 3; ++d) {
        v.mean[d] = (v.mean[d] * static_cast<double>(v.count) + a.pos[d]) /
                    static_cast<double>(v.count + a.n);
      }
      v.count += a.n;
      v.last_seq = seq;
      std::vector<double> l(classes_);
      for (std::size_t c = 0; c < classes_; ++c) {
        l[c] = std::max(std::log(a.p[c] / static_cast<double>(a.n)), floor_log);
        if (quantize_) l[c] = -std::min(std::round(-l[c] * 16.0), 255.0) / 16.0;
      }
      if (!has_window) {
        log_update(v.L, l);
        continue;
      }
      while (!v.window.empty() && !in_time(v.window.front().stamp)) pop(v, has_base);
      if (v.window.size() == config_.window_scans) pop(v, has_base);
      v.window.push_back({seq, stamp, l});
    }
    // Voxels outside the horizon.
    if (has_window && config_.outside_horizon == OutsideHorizon::free) {
      for (auto it = voxels_.begin(); it != voxels_.end();) {
        Voxel& v = it->second;
        if (!v.window.empty() && !inside(v)) {
          if (has_base) {
            while (!v.window.empty()) pop(v, true);
          } else {
            it = voxels_.erase(it);
            continue;
          }
        }
        ++it;
      }
    }
  }

  /// Probabilities for h, or empty when the voxel is absent or empty for h.
  [[nodiscard]] std::vector<float> probabilities(std::uint64_t k, Horizon h) const {
    const auto it = voxels_.find(k);
    if (it == voxels_.end()) return {};
    const Voxel& v = it->second;
    if (h == Horizon::infinite) {
      std::vector<double> L = v.L;
      for (const auto& e : v.window) {
        for (std::size_t c = 0; c < classes_; ++c) L[c] += e.l[c];
      }
      return to_probabilities(L);
    }
    if (v.window.empty() || !inside(v)) return {};
    std::vector<double> L(classes_, 0.0);
    std::size_t used = 0;
    for (const auto& e : v.window) {
      if (!in_time(e.stamp)) continue;
      for (std::size_t c = 0; c < classes_; ++c) L[c] += e.l[c];
      ++used;
    }
    if (used == 0) return {};
    return to_probabilities(L);
  }

  [[nodiscard]] const std::unordered_map<std::uint64_t, Voxel>& voxels() const { return voxels_; }

 private:
  bool in_time(Stamp s) const {
    return config_.window_seconds <= 0.0 || s >= latest_ - from_seconds(config_.window_seconds);
  }
  bool inside(const Voxel& v) const {
    if (config_.window_seconds > 0.0) return in_time(stamps_[v.window.back().seq]);
    return v.window.back().seq + config_.window_scans >= stamps_.size();
  }
  void pop(Voxel& v, bool fold) {
    if (fold) log_update(v.L, v.window.front().l);
    v.window.pop_front();
  }

  MapConfig config_;
  std::size_t classes_;
  bool quantize_;
  std::vector<Stamp> stamps_;
  Stamp latest_ = 0;
  std::unordered_map<std::uint64_t, Voxel> voxels_;
};

}  // namespace semfuse::map::naive
