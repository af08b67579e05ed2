#include "semfuse/eval/gt_voxel_map.hpp"

#include <algorithm>
#include <vector>

#include "semfuse/core/error.hpp"
#include "semfuse/core/hash.hpp"
#include "semfuse/core/scan_poses.hpp"
#include "semfuse/core/voxel_key.hpp"

namespace semfuse::eval {

namespace {
// Exact per-column poses for sensors with up to this many evenly spaced columns.
constexpr int kTimeBins = 4096;
}  // namespace

struct GtVoxelAccumulator::Table {
  static constexpr std::uint64_t kEmpty = ~0ULL;
  std::vector<std::uint64_t> keys;
  std::vector<std::uint32_t> slots;
  std::vector<std::uint32_t> counts;  // slot × classes
  std::size_t size = 0;
  std::size_t classes = 0;

  explicit Table(std::size_t c) : keys(1 << 16, kEmpty), slots(1 << 16, 0), classes(c) {}

  std::uint32_t slot_of(std::uint64_t key) {
    if (2 * (size + 1) > keys.size()) grow();
    const std::size_t mask = keys.size() - 1;
    std::size_t i = mix64(key) & mask;
    while (true) {
      if (keys[i] == key) return slots[i];
      if (keys[i] == kEmpty) {
        keys[i] = key;
        slots[i] = static_cast<std::uint32_t>(size++);
        counts.resize(size * classes, 0);
        return slots[i];
      }
      i = (i + 1) & mask;
    }
  }
  void grow() {
    std::vector<std::uint64_t> old_keys(keys.size() * 2, kEmpty);
    std::vector<std::uint32_t> old_slots(keys.size() * 2, 0);
    old_keys.swap(keys);
    old_slots.swap(slots);
    const std::size_t mask = keys.size() - 1;
    for (std::size_t j = 0; j < old_keys.size(); ++j) {
      if (old_keys[j] == kEmpty) continue;
      std::size_t i = mix64(old_keys[j]) & mask;
      while (keys[i] != kEmpty) i = (i + 1) & mask;
      keys[i] = old_keys[j];
      slots[i] = old_slots[j];
    }
  }
};

GtVoxelAccumulator::GtVoxelAccumulator(double voxel_size_m, std::size_t classes)
    : voxel_size_m_(voxel_size_m), classes_(classes), table_(std::make_unique<Table>(classes)) {
  ensure<InputError>(voxel_size_m > 0, "GT voxel map: voxel size must be > 0, got {}",
                     voxel_size_m);
  ensure<InputError>(classes > 0 && classes <= 256, "GT voxel map: class count {} out of range",
                     classes);
}

GtVoxelAccumulator::~GtVoxelAccumulator() = default;

void GtVoxelAccumulator::add(const data::LidarScan& scan, const Trajectory& trajectory,
                             const Pose& T_B_L) {
  const PointCloud& c = scan.cloud;
  if (scan.gt_labels.size() != c.size()) return;
  struct Item {
    std::uint64_t key;
    Label label;
  };
  std::vector<Item> items;
  items.reserve(c.size());
  const double inv = 1.0 / voxel_size_m_;
  // One pose per capture time: a column of a rotating LiDAR falls into a bin of its own.
  ScanPoses poses;
  poses.compute(c, TimeBins::over_points(c, kTimeBins), ScanPoses::BinTime::kMean, trajectory);
  std::vector<Eigen::Matrix3d> R(static_cast<std::size_t>(poses.bins()));
  std::vector<Eigen::Vector3d> t(R.size());
  for (int b = 0; b < poses.bins(); ++b) {
    if (!poses.T_W_B(b)) continue;
    const Pose T_W_L = *poses.T_W_B(b) * T_B_L;
    R[static_cast<std::size_t>(b)] = T_W_L.rotation_matrix();
    t[static_cast<std::size_t>(b)] = T_W_L.translation();
  }
  for (std::size_t i = 0; i < c.size(); ++i) {
    if (scan.gt_labels[i] >= classes_) continue;
    const int b = poses.bin_of(i);
    if (!poses.T_W_B(b)) continue;
    const auto k = static_cast<std::size_t>(b);
    const Eigen::Vector3d p = R[k] * c.point(i).cast<double>() + t[k];
    if (const auto key = voxel_key_of(p, inv)) items.push_back({*key, scan.gt_labels[i]});
  }
  std::lock_guard<std::mutex> lock(mutex_);
  for (const Item& it : items) {
    const std::uint32_t s = table_->slot_of(it.key);
    std::uint32_t& n = table_->counts[static_cast<std::size_t>(s) * classes_ + it.label];
    if (n < 0xffffffffu) ++n;
  }
}

std::size_t GtVoxelAccumulator::voxel_count() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return table_->size;
}

data::GtVoxelMap GtVoxelAccumulator::result() const {
  std::lock_guard<std::mutex> lock(mutex_);
  data::GtVoxelMap map;
  map.voxel_size_m = voxel_size_m_;
  map.voxels.reserve(table_->size);
  for (std::size_t j = 0; j < table_->keys.size(); ++j) {
    const std::uint64_t key = table_->keys[j];
    if (key == Table::kEmpty) continue;
    const std::uint32_t* n = &table_->counts[static_cast<std::size_t>(table_->slots[j]) * classes_];
    data::GtVoxel v;
    const VoxelIndex ix = unpack_voxel_key(key);
    v.ix = ix.x();
    v.iy = ix.y();
    v.iz = ix.z();
    std::uint32_t best = 0;
    for (std::size_t c = 0; c < classes_; ++c) {
      v.points += n[c];
      if (n[c] > best) {
        best = n[c];
        v.label = static_cast<Label>(c);
      }
    }
    map.voxels.push_back(v);
  }
  std::sort(map.voxels.begin(), map.voxels.end(),
            [](const data::GtVoxel& a, const data::GtVoxel& b) {
              if (a.ix != b.ix) return a.ix < b.ix;
              if (a.iy != b.iy) return a.iy < b.iy;
              return a.iz < b.iz;
            });
  return map;
}

data::GtVoxelMap accumulate_gt_voxel_map(data::Source& scans, double voxel_size_m,
                                         std::size_t classes) {
  GtVoxelAccumulator acc(voxel_size_m, classes);
  const auto calibration = scans.calibration();
  while (auto m = scans.next()) {
    if (!m->scan) continue;
    const auto& calib = m->calibration ? m->calibration : calibration;
    acc.add(*m->scan, scans.trajectory(), calib->T_B_L);
  }
  return acc.result();
}

}  // namespace semfuse::eval
