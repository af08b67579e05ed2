// Versioned binary map files (save / load). Layout (little endian), see docs/map.md:
//   magic "SEMFMAP\n", u32 version, u32 0, u64 file size, u64 taxonomy fingerprint,
//   config and layout, scan table, expiry lists, blocks sorted by key (key, mask, records),
//   u64 checksum of all preceding bytes.
#include <algorithm>
#include <bit>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>

#include "semfuse/core/error.hpp"
#include "semfuse/map/detail/map_file_format.hpp"
#include "semfuse/map/detail/map_store.hpp"
#include "semfuse/map/semantic_map.hpp"

namespace semfuse::map {

namespace {

static_assert(std::endian::native == std::endian::little, "map files are little endian");

constexpr const char* kMagic = detail::kMapMagic;
constexpr std::uint32_t kVersion = detail::kMapVersion;
constexpr std::size_t kSizeOffset = detail::kMapSizeOffset;
constexpr std::size_t kHeaderBytes = detail::kMapHeaderBytes;

std::uint64_t checksum(const char* data, std::size_t n) {
  return detail::map_file_checksum(data, n);
}

class Writer {
 public:
  template <typename T>
  void put(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    buf.append(reinterpret_cast<const char*>(&v), sizeof(T));
  }
  void put_bytes(const void* p, std::size_t n) { buf.append(static_cast<const char*>(p), n); }
  std::string buf;
};

class Reader {
 public:
  Reader(const std::string& data, std::size_t end, const std::string& path)
      : data_(data), end_(end), path_(path) {}
  template <typename T>
  T get(const char* what) {
    T v;
    need(sizeof(T), what);
    std::memcpy(&v, data_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  const char* bytes(std::size_t n, const char* what) {
    need(n, what);
    const char* p = data_.data() + pos_;
    pos_ += n;
    return p;
  }
  void skip(std::size_t n) { pos_ += n; }
  [[nodiscard]] std::size_t pos() const { return pos_; }

 private:
  void need(std::size_t n, const char* what) {
    ensure<InputError>(n <= end_ - pos_, "map file '{}': malformed ({} runs past the data)", path_,
                       what);
  }
  const std::string& data_;
  std::size_t end_;
  const std::string& path_;
  std::size_t pos_ = 0;
};

}  // namespace

void SemanticMap::save(std::ostream& out, std::uint64_t taxonomy_fingerprint) const {
  const detail::MapStore& s = *store_;
  Writer w;
  w.put_bytes(kMagic, 8);
  w.put(kVersion);
  w.put(std::uint32_t{0});
  w.put(std::uint64_t{0});  // file size, patched below
  w.put(taxonomy_fingerprint);
  // Config and layout.
  w.put(s.classes);
  w.put(s.config.voxel_size_m);
  w.put(static_cast<std::uint8_t>(s.config.mode));
  w.put(static_cast<std::uint8_t>(s.config.outside_horizon));
  w.put(static_cast<std::uint8_t>(s.config.clamp ? 1 : 0));
  w.put(std::uint8_t{0});
  w.put(s.config.window_scans);
  w.put(s.config.window_seconds);
  w.put(s.config.clamp_min_probability);
  w.put(s.layout.stride);
  w.put(s.latest_stamp);
  // Scans.
  w.put(static_cast<std::uint64_t>(s.scans.size()));
  for (const auto& sc : s.scans) {
    w.put(sc.scan_id);
    w.put(sc.stamp);
  }
  // Expiry lists.
  w.put(static_cast<std::uint64_t>(s.expiry.size()));
  for (const auto& e : s.expiry) {
    w.put(e.seq);
    w.put(e.stamp);
    w.put(static_cast<std::uint64_t>(e.blocks.size()));
    if (!e.blocks.empty()) w.put_bytes(e.blocks.data(), e.blocks.size() * sizeof(std::uint64_t));
  }
  // Blocks, sorted by key so that equal maps give equal files.
  std::vector<std::pair<std::uint64_t, const detail::Block*>> blocks;
  for (const auto& sh : s.shards) {
    for (const auto& [k, b] : sh.blocks) blocks.emplace_back(k, &b);
  }
  std::sort(blocks.begin(), blocks.end());
  w.put(static_cast<std::uint64_t>(blocks.size()));
  w.buf.reserve(w.buf.size() + blocks.size() * 16 + size() * s.layout.stride + 8);
  for (const auto& [k, b] : blocks) {
    w.put(k);
    w.put(b->mask);
    w.put_bytes(b->data, static_cast<std::size_t>(std::popcount(b->mask)) * s.layout.stride);
  }
  const std::uint64_t total = w.buf.size() + sizeof(std::uint64_t);
  std::memcpy(w.buf.data() + kSizeOffset, &total, sizeof(total));
  w.put(checksum(w.buf.data(), w.buf.size()));
  out.write(w.buf.data(), static_cast<std::streamsize>(w.buf.size()));
  ensure<Error>(out.good(), "map: writing {} bytes to the stream failed", w.buf.size());
}

namespace {

/// The whole file, its header checked: magic, version, size, checksum, taxonomy.
std::string read_checked(std::istream& in, std::uint64_t taxonomy_fingerprint,
                         const std::string& name) {
  std::string data;
  ensure<InputError>(in.good(), "map file '{}': cannot open", name);
  data.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  ensure<InputError>(!in.bad(), "map file '{}': read error", name);
  ensure<InputError>(data.size() >= 12 && std::memcmp(data.data(), kMagic, 8) == 0,
                     "map file '{}': not a semfuse map file (bad magic)", name);
  std::uint32_t version = 0;
  std::memcpy(&version, data.data() + 8, 4);
  ensure<InputError>(version == kVersion,
                     "map file '{}': format version {} (this build reads version {})", name,
                     version, kVersion);
  ensure<InputError>(data.size() >= kHeaderBytes + 8,
                     "map file '{}': truncated ({} bytes, shorter than the header)", name,
                     data.size());
  std::uint64_t total = 0;
  std::memcpy(&total, data.data() + kSizeOffset, 8);
  ensure<InputError>(total == data.size(),
                     "map file '{}': truncated or padded ({} bytes, the header says {})", name,
                     data.size(), total);
  std::uint64_t stored_sum = 0;
  std::memcpy(&stored_sum, data.data() + data.size() - 8, 8);
  ensure<InputError>(checksum(data.data(), data.size() - 8) == stored_sum,
                     "map file '{}': corrupt (checksum mismatch)", name);
  std::uint64_t fingerprint = 0;
  std::memcpy(&fingerprint, data.data() + 24, 8);
  ensure<InputError>(fingerprint == taxonomy_fingerprint,
                     "map file '{}': made with another taxonomy (fingerprint {:016x}, expected "
                     "{:016x})",
                     name, fingerprint, taxonomy_fingerprint);
  return data;
}

/// Config and layout: a fresh store for them (the runtime fields of `runtime` stay).
std::unique_ptr<detail::MapStore> read_config(Reader& r, const MapConfig& runtime,
                                              const std::string& name) {
  MapConfig cfg = runtime;  // runtime fields (threads, input policy) stay
  const auto classes = r.get<std::uint32_t>("class count");
  cfg.voxel_size_m = r.get<float>("voxel size");
  const auto mode = r.get<std::uint8_t>("mode");
  const auto outside = r.get<std::uint8_t>("horizon policy");
  const auto clamp = r.get<std::uint8_t>("clamp flag");
  r.get<std::uint8_t>("padding");
  ensure<InputError>(mode <= 2 && outside <= 1 && clamp <= 1,
                     "map file '{}': malformed (mode {}, policy {}, clamp {})", name, mode, outside,
                     clamp);
  cfg.mode = static_cast<HorizonMode>(mode);
  cfg.outside_horizon = static_cast<OutsideHorizon>(outside);
  cfg.clamp = clamp != 0;
  cfg.window_scans = r.get<std::uint32_t>("window scans");
  cfg.window_seconds = r.get<double>("window seconds");
  cfg.clamp_min_probability = r.get<float>("clamp probability");
  const auto stride = r.get<std::uint32_t>("record size");
  std::unique_ptr<detail::MapStore> fresh;
  try {
    fresh = std::make_unique<detail::MapStore>(cfg, classes);
  } catch (const InputError& e) {
    fail<InputError>("map file '{}': {}", name, e.what());
  }
  const detail::MapStore& s = *fresh;
  ensure<InputError>(stride == s.layout.stride,
                     "map file '{}': malformed (record size {}, expected {})", name, stride,
                     s.layout.stride);
  return fresh;
}

/// Latest stamp, scan table, expiry lists.
void read_scans(Reader& r, detail::MapStore& s, std::size_t file_size, const std::string& name) {
  s.latest_stamp = r.get<Stamp>("latest stamp");
  // Stamps stay within ±2^62 ns (146 years) so that stamp − window never overflows.
  constexpr Stamp kStampLimit = Stamp{1} << 62;
  ensure<InputError>(s.latest_stamp > -kStampLimit && s.latest_stamp < kStampLimit,
                     "map file '{}': malformed (latest stamp {})", name, s.latest_stamp);
  const auto n_scans = r.get<std::uint64_t>("scan count");
  ensure<InputError>(n_scans <= (file_size / 16), "map file '{}': malformed (scan count)", name);
  s.scans.resize(n_scans);
  for (auto& sc : s.scans) {
    sc.scan_id = r.get<std::uint64_t>("scan id");
    sc.stamp = r.get<Stamp>("scan stamp");
    ensure<InputError>(sc.stamp > -kStampLimit && sc.stamp <= s.latest_stamp,
                       "map file '{}': malformed (scan stamp {} after the latest stamp {})", name,
                       sc.stamp, s.latest_stamp);
  }
  const auto n_expiry = r.get<std::uint64_t>("expiry count");
  ensure<InputError>(n_expiry <= 256 + (file_size / 20), "map file '{}': malformed (expiry)", name);
  for (std::uint64_t i = 0; i < n_expiry; ++i) {
    detail::ExpiryList e;
    e.seq = r.get<std::uint32_t>("expiry seq");
    e.stamp = r.get<Stamp>("expiry stamp");
    const auto nk = r.get<std::uint64_t>("expiry size");
    ensure<InputError>(nk <= file_size / 8, "map file '{}': malformed (expiry size)", name);
    ensure<InputError>(e.seq < s.scans.size() && e.stamp <= s.latest_stamp,
                       "map file '{}': malformed (expiry list {} names scan {} of {})", name, i,
                       e.seq, s.scans.size());
    const char* p = r.bytes(nk * 8, "expiry blocks");
    e.blocks.resize(nk);
    if (nk > 0) std::memcpy(e.blocks.data(), p, nk * 8);  // data() of an empty vector is null
    for (const std::uint64_t k : e.blocks) {
      ensure<InputError>((k >> 63) == 0, "map file '{}': malformed (expiry list {} has a bad key)",
                         name, i);
    }
    s.expiry.push_back(std::move(e));
  }
}

/// Window rings index the scan table: check them so that queries stay in bounds.
void check_window_rings(const detail::MapStore& s, const detail::Block& b, int count,
                        std::uint64_t i, const std::string& name) {
  if (!s.layout.has_window) return;
  for (int v = 0; v < count; ++v) {
    const detail::Record rec = s.record(b, v);
    ensure<InputError>(rec.head() < s.layout.window && rec.size() <= s.layout.window,
                       "map file '{}': malformed (window of a voxel in block {})", name, i);
    for (std::uint32_t e = 0; e < rec.size(); ++e) {
      ensure<InputError>(
          rec.newest_seq() < s.scans.size() && rec.seq(rec.slot(e)) <= rec.newest_seq(),
          "map file '{}': malformed (window entry of block {} names an "
          "unknown scan)",
          name, i);
    }
  }
}

/// The blocks with their voxel records.
void read_blocks(Reader& r, detail::MapStore& s, std::size_t file_size, const std::string& name) {
  const auto stride = s.layout.stride;
  const auto n_blocks = r.get<std::uint64_t>("block count");
  ensure<InputError>(n_blocks <= file_size / 16, "map file '{}': malformed (block count)", name);
  for (std::uint64_t i = 0; i < n_blocks; ++i) {
    const auto key = r.get<std::uint64_t>("block key");
    const auto mask = r.get<std::uint64_t>("block mask");
    ensure<InputError>(mask != 0 && (key >> 63) == 0,
                       "map file '{}': malformed (block {} is empty or has a bad key)", name, i);
    const int count = std::popcount(mask);
    const char* p = r.bytes(static_cast<std::size_t>(count) * stride, "voxel records");
    detail::Shard& sh = s.shards[detail::shard_of(key)];
    const auto [it, inserted] = sh.blocks.try_emplace(key);
    ensure<InputError>(inserted, "map file '{}': malformed (block {} repeated)", name, i);
    it->second.mask = mask;
    it->second.data = s.pools[detail::class_for(count)].allocate();
    std::memcpy(it->second.data, p, static_cast<std::size_t>(count) * stride);
    sh.voxels += static_cast<std::size_t>(count);
    check_window_rings(s, it->second, count, i, name);
  }
}

}  // namespace

void SemanticMap::load(std::istream& in, std::uint64_t taxonomy_fingerprint,
                       const std::string& name) {
  const std::string data = read_checked(in, taxonomy_fingerprint, name);
  Reader r(data, data.size() - 8, name);
  r.skip(kHeaderBytes);
  std::unique_ptr<detail::MapStore> fresh = read_config(r, store_->config, name);
  read_scans(r, *fresh, data.size(), name);
  read_blocks(r, *fresh, data.size(), name);
  ensure<InputError>(r.pos() == data.size() - 8, "map file '{}': malformed (trailing bytes)", name);
  store_ = std::move(fresh);
}

}  // namespace semfuse::map
