#include "semfuse/viewer/viewer_state.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>

#include "semfuse/eval/report.hpp"

namespace semfuse::viewer {

static_assert(std::endian::native == std::endian::little,
              "the viewer's binary messages are little-endian, as the page reads them");

namespace {

constexpr std::size_t kMaxTrajectory = 100000;  // positions kept
constexpr std::size_t kTrajectorySent = 2000;   // positions per summary (evenly spaced)

template <typename T>
void put(std::string& out, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  out.append(bytes, sizeof(T));
}

int floor_div(int v, int d) { return v >= 0 ? v / d : -((-v + d - 1) / d); }

std::uint64_t block_key_of(const VoxelIndex& v) {
  return pack_voxel_key(floor_div(v.x(), kViewerBlockEdge), floor_div(v.y(), kViewerBlockEdge),
                        floor_div(v.z(), kViewerBlockEdge));
}

std::uint8_t to_byte(float unit) {
  return static_cast<std::uint8_t>(std::lround(std::clamp(unit, 0.f, 1.f) * 255.f));
}

/// One voxel record of the map message: x, y, z (float32), label, confidence, entropy, 0.
void put_voxel(std::string& out, const VoxelSample& v, float inv_max_entropy) {
  put(out, v.mean_W.x());
  put(out, v.mean_W.y());
  put(out, v.mean_W.z());
  put(out, static_cast<std::uint8_t>(v.label));
  put(out, to_byte(v.confidence));
  put(out, to_byte(v.entropy * inv_max_entropy));
  put(out, std::uint8_t{0});
}

io::Json counters_json(const ViewerCounters& c, std::uint64_t unseen) {
  io::Json j = io::Json::object();
  j["scans"] = c.scans;
  j["frames"] = c.frames;
  j["map_updates"] = c.map_updates;
  j["dropped_frames"] = c.dropped_frames;
  j["dropped_scans"] = c.dropped_scans;
  j["dropped_stats"] = c.dropped_stats;
  j["unseen_images"] = c.unseen_images + unseen;
  return j;
}

}  // namespace

ViewerState::ViewerState(Taxonomy taxonomy, double voxel_size_m, std::string source)
    : taxonomy_(std::move(taxonomy)),
      voxel_size_m_(voxel_size_m),
      source_(std::move(source)),
      person_(taxonomy_.find("person")),
      class_counts_(taxonomy_.size(), 0) {}

void ViewerState::upsert_locked(const VoxelSample& v) {
  const std::uint64_t key = pack_voxel_key(v.index.x(), v.index.y(), v.index.z());
  Block& block = blocks_[block_key_of(v.index)];
  block.seq = seq_;
  auto [it, inserted] = block.voxels.try_emplace(key, v);
  if (!inserted) {
    --class_counts_[it->second.label];
    it->second = v;
  }
  ++class_counts_[v.label];
  if (person_ && v.label == *person_) {
    person_voxels_[key] = v;
  } else {
    person_voxels_.erase(key);
  }
}

void ViewerState::update_voxels(std::span<const VoxelSample> voxels) {
  std::lock_guard lock(mutex_);
  ++seq_;
  for (const VoxelSample& v : voxels) {
    if (v.label < taxonomy_.size()) upsert_locked(v);
  }
}

void ViewerState::replace_voxels(std::span<const VoxelSample> voxels) {
  std::lock_guard lock(mutex_);
  ++seq_;
  for (auto& [key, block] : blocks_) {  // emptied blocks are sent (0 voxels) so pages drop them
    block.voxels.clear();
    block.seq = seq_;
  }
  std::fill(class_counts_.begin(), class_counts_.end(), 0);
  person_voxels_.clear();
  for (const VoxelSample& v : voxels) {
    if (v.label < taxonomy_.size()) upsert_locked(v);
  }
}

void ViewerState::set_image(std::size_t index, EncodedImage image) {
  std::lock_guard lock(mutex_);
  if (index >= images_.size()) {
    images_.resize(index + 1);
    image_seen_.resize(index + 1, true);
  }
  if (!image_seen_[index]) ++unseen_images_;
  image.seq = ++seq_;
  images_[index] = std::move(image);
  image_seen_[index] = false;
}

void ViewerState::set_scan(ScanSample scan) {
  std::lock_guard lock(mutex_);
  scan_ = std::move(scan);
  scan_seq_ = ++seq_;
}

void ViewerState::add_position(const Eigen::Vector3f& p_W) {
  std::lock_guard lock(mutex_);
  if (trajectory_W_.size() >= kMaxTrajectory) {
    trajectory_W_.erase(trajectory_W_.begin(), trajectory_W_.begin() + kMaxTrajectory / 10);
  }
  trajectory_W_.push_back(p_W);
}

void ViewerState::set_stages(std::vector<eval::StageTiming> stages, double wall_s) {
  std::lock_guard lock(mutex_);
  stages_ = std::move(stages);
  wall_s_ = wall_s;
}

void ViewerState::set_counters(const ViewerCounters& counters) {
  std::lock_guard lock(mutex_);
  counters_ = counters;
}

void ViewerState::set_finished() {
  std::lock_guard lock(mutex_);
  finished_ = true;
}

std::string ViewerState::map_delta(std::uint64_t since) const {
  std::lock_guard lock(mutex_);
  const float inv_max_entropy =
      taxonomy_.size() > 1 ? 1.f / std::log(static_cast<float>(taxonomy_.size())) : 0.f;
  std::string body;
  std::uint32_t blocks = 0;
  for (const auto& [key, block] : blocks_) {
    if (block.seq <= since) continue;
    const VoxelIndex b = unpack_voxel_key(key);
    put(body, b.x());
    put(body, b.y());
    put(body, b.z());
    put(body, static_cast<std::uint32_t>(block.voxels.size()));
    for (const auto& [vkey, v] : block.voxels) put_voxel(body, v, inv_max_entropy);
    ++blocks;
  }
  std::string out = "SFVM";
  put(out, std::uint32_t{1});  // version
  put(out, static_cast<std::uint32_t>(seq_));
  put(out, blocks);
  put(out, static_cast<float>(voxel_size_m_));
  put(out, std::uint32_t{0});  // reserved
  return out + body;
}

std::optional<EncodedImage> ViewerState::image(std::size_t index) const {
  std::lock_guard lock(mutex_);
  if (index >= images_.size() || images_[index].bytes == nullptr) return std::nullopt;
  image_seen_[index] = true;
  return images_[index];
}

std::string ViewerState::scan_binary() const {
  std::lock_guard lock(mutex_);
  std::string out = "SFVS";
  put(out, std::uint32_t{1});
  put(out, static_cast<std::uint32_t>(scan_seq_));
  put(out, static_cast<std::uint32_t>(scan_.labels.size()));
  out.append(reinterpret_cast<const char*>(scan_.xyz_W.data()), scan_.xyz_W.size() * sizeof(float));
  for (const Label l : scan_.labels) put(out, static_cast<std::uint8_t>(l));
  return out;
}

std::vector<std::size_t> ViewerState::voxel_counts_by_class() const {
  std::lock_guard lock(mutex_);
  return class_counts_;
}

io::Json ViewerState::images_json_locked() const {
  io::Json cams = io::Json::array();
  for (std::size_t k = 0; k < images_.size(); ++k) {
    if (images_[k].bytes == nullptr) continue;
    io::Json c = io::Json::object();
    c["index"] = k;
    c["name"] = images_[k].camera;
    c["id"] = images_[k].id;
    c["mime"] = images_[k].mime;
    c["seq"] = images_[k].seq;
    cams.push_back(std::move(c));
  }
  return cams;
}

io::Json ViewerState::trajectory_json_locked() const {
  io::Json out = io::Json::array();
  const std::size_t n = trajectory_W_.size();
  const std::size_t step = std::max<std::size_t>(1, (n + kTrajectorySent - 1) / kTrajectorySent);
  for (std::size_t i = 0; i < n; i += step) {
    const std::size_t k = std::min(i, n - 1);
    out.push_back(
        io::Json::Array{trajectory_W_[k].x(), trajectory_W_[k].y(), trajectory_W_[k].z()});
  }
  if (n > 0 && (n - 1) % step != 0) {  // the newest position is always sent
    out.push_back(io::Json::Array{trajectory_W_.back().x(), trajectory_W_.back().y(),
                                  trajectory_W_.back().z()});
  }
  return out;
}

io::Json ViewerState::summary() const {
  std::vector<PersonVoxel> person_voxels;
  io::Json j = io::Json::object();
  {
    std::lock_guard lock(mutex_);
    j["source"] = source_;
    j["finished"] = finished_;
    io::Json m = io::Json::object();
    m["seq"] = seq_;
    std::size_t total = 0;
    io::Json counts = io::Json::array();
    for (const std::size_t c : class_counts_) {
      counts.push_back(c);
      total += c;
    }
    m["voxels"] = total;
    m["voxel_size_m"] = voxel_size_m_;
    m["counts_by_class"] = std::move(counts);
    j["map"] = std::move(m);
    j["cameras"] = images_json_locked();
    io::Json scan = io::Json::object();
    scan["seq"] = scan_seq_;
    scan["id"] = scan_.id;
    scan["points"] = scan_.labels.size();
    j["scan"] = std::move(scan);
    j["trajectory"] = trajectory_json_locked();
    j["stages"] = eval::timing_to_json(stages_);  // as metrics.json has it
    j["wall_s"] = wall_s_;
    j["viewer"] = counters_json(counters_, unseen_images_);
    person_voxels.reserve(person_voxels_.size());
    for (const auto& [key, v] : person_voxels_) {
      person_voxels.push_back({v.index, v.mean_W, v.confidence});
    }
  }
  io::Json people = io::Json::array();  // grouped outside the lock
  for (const Person& p : find_people(person_voxels)) {
    io::Json e = io::Json::object();
    e["position_W"] = io::Json::Array{p.position_W.x(), p.position_W.y(), p.position_W.z()};
    e["voxels"] = p.voxels;
    e["confidence"] = p.confidence;
    people.push_back(std::move(e));
  }
  j["people"] = std::move(people);
  io::Json classes = io::Json::array();
  for (const ClassInfo& c : taxonomy_.classes()) {
    io::Json e = io::Json::object();
    e["name"] = c.name;
    e["color"] = io::Json::Array{int{c.color.r}, int{c.color.g}, int{c.color.b}};
    classes.push_back(std::move(e));
  }
  j["classes"] = std::move(classes);
  return j;
}

}  // namespace semfuse::viewer
