#include "semfuse/io/sequence.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <array>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

#include "semfuse/core/checked.hpp"
#include "semfuse/core/error.hpp"
#include "semfuse/core/yaml_util.hpp"
#include "semfuse/io/atomic_file.hpp"
#include "semfuse/io/image_io.hpp"

namespace semfuse::io {

using namespace semfuse::yaml;  // strict YAML helpers (core/yaml_util.hpp)

namespace fs = std::filesystem;

namespace {

constexpr char kScanMagic[8] = {'S', 'F', 'S', 'C', 'A', 'N', '0', '1'};
constexpr char kVoxelMagic[8] = {'S', 'F', 'V', 'O', 'X', 'E', 'L', '1'};
constexpr std::uint32_t kScanHasLabels = 1;

/// 64-bit checksum of a byte block (multiply-rotate over 8-byte words; detects truncation and
/// bit rot, not an adversary).
std::uint64_t checksum(const char* data, std::size_t n) {
  std::uint64_t h = 0x243f6a8885a308d3ULL ^ n;
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    std::uint64_t w;
    std::memcpy(&w, data + i, 8);
    h = ((h << 29) | (h >> 35)) ^ w;
    h *= 0x9e3779b97f4a7c15ULL;
  }
  std::uint64_t tail = 0;
  std::memcpy(&tail, data + i, n - i);
  h = (((h << 29) | (h >> 35)) ^ tail) * 0x9e3779b97f4a7c15ULL;
  return h ^ (h >> 32);
}

template <typename T>
void put(std::string& buf, const T& v) {
  buf.append(reinterpret_cast<const char*>(&v), sizeof(T));
}
template <typename T>
void put_array(std::string& buf, const std::vector<T>& v) {
  buf.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
}

std::string read_binary(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  ensure<InputError>(in.good(), "{}: file not found or unreadable", path.string());
  std::ostringstream ss;
  ss << in.rdbuf();
  return std::move(ss).str();
}

/// Reads consecutive fields from a byte block; InputError naming the file when it is too short.
class Cursor {
 public:
  Cursor(const std::string& data, const fs::path& path) : data_(data), path_(path) {}
  template <typename T>
  T get() {
    T v;
    need(sizeof(T));
    std::memcpy(&v, data_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  template <typename T>
  void get_array(std::vector<T>& v, std::size_t n) {
    const auto bytes = checked_mul(n, sizeof(T));
    ensure<InputError>(bytes.has_value(), "{}: element count {} is impossibly large",
                       path_.string(), n);
    need(*bytes);
    v.resize(n);
    if (n > 0) std::memcpy(v.data(), data_.data() + pos_, *bytes);
    pos_ += *bytes;
  }
  [[nodiscard]] std::size_t pos() const { return pos_; }

 private:
  void need(std::size_t n) const {
    ensure<InputError>(n <= data_.size() - pos_, "{}: file is truncated ({} bytes, expected more)",
                       path_.string(), data_.size());
  }
  const std::string& data_;
  const fs::path& path_;
  std::size_t pos_ = 0;
};

void check_checksum(const std::string& data, const fs::path& path) {
  ensure<InputError>(data.size() >= 16, "{}: file is truncated ({} bytes)", path.string(),
                     data.size());
  std::uint64_t stored;
  std::memcpy(&stored, data.data() + data.size() - 8, 8);
  ensure<InputError>(stored == checksum(data.data(), data.size() - 8),
                     "{}: field 'checksum': mismatch (file is damaged or truncated)",
                     path.string());
}

std::string frame_name(std::size_t i, const char* ext) { return fmt::format("{:06d}.{}", i, ext); }

const char* kind_name(SensorKind k) {
  switch (k) {
    case SensorKind::kLidar:
      return "lidar";
    case SensorKind::kRgb:
      return "rgb";
    case SensorKind::kDepth:
      return "depth";
    case SensorKind::kThermal:
      return "thermal";
  }
  return "rgb";
}

std::string pose_yaml(const Pose& T) {
  const auto& t = T.translation();
  const auto& q = T.rotation();
  return fmt::format("{{translation: [{}, {}, {}], quaternion_xyzw: [{}, {}, {}, {}]}}", t.x(),
                     t.y(), t.z(), q.x(), q.y(), q.z(), q.w());
}

Pose pose_from_yaml(const YAML::Node& n, const std::string& src, const std::string& what) {
  ensure<InputError>(is_map(n), "{}: '{}' must be a map {{translation, quaternion_xyzw}}",
                     where(src, n), what);
  check_keys(n, {"translation", "quaternion_xyzw"}, src, what);
  const auto t = required<std::vector<double>>(n, "translation", src, "a list of 3 numbers");
  const auto q = required<std::vector<double>>(n, "quaternion_xyzw", src, "a list of 4 numbers");
  ensure<InputError>(t.size() == 3 && q.size() == 4,
                     "{}: '{}' needs translation [x, y, z] and quaternion_xyzw [x, y, z, w]",
                     where(src, n), what);
  for (const double v : t) {
    ensure<InputError>(std::isfinite(v), "{}: field '{}.translation': {} is not a finite number",
                       where(src, n["translation"]), what, v);
  }
  const Eigen::Quaterniond quat(q[3], q[0], q[1], q[2]);
  ensure<InputError>(std::abs(quat.norm() - 1.0) < 1e-3,
                     "{}: '{}' quaternion is not unit (|q| = {})", where(src, n), what,
                     quat.norm());
  return Pose(quat, Eigen::Vector3d(t[0], t[1], t[2]));
}

std::string stamps_csv(const std::vector<Stamp>& stamps) {
  std::string s = "index,stamp_ns\n";
  for (std::size_t i = 0; i < stamps.size(); ++i) s += fmt::format("{},{}\n", i, stamps[i]);
  return s;
}

/// Splits CSV text into rows of fields (no quoting: the format never needs it); skips the header.
std::vector<std::vector<std::string>> read_csv(const fs::path& path, std::size_t columns) {
  const std::string text = read_text_file(path);
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(text);
  std::string line;
  std::size_t line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line_no == 1 || line.empty()) continue;
    std::vector<std::string> f;
    std::size_t start = 0;
    while (true) {
      const std::size_t comma = line.find(',', start);
      f.push_back(
          line.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
      if (comma == std::string::npos) break;
      start = comma + 1;
    }
    ensure<InputError>(f.size() == columns, "{}:{}: expected {} comma-separated fields, got {}",
                       path.string(), line_no, columns, f.size());
    rows.push_back(std::move(f));
  }
  return rows;
}

/// s as a T (integers within T's range, floating-point values finite), or nullopt.
template <typename T>
std::optional<T> to_number(const std::string& s) {
  T v{};
  const char* end = s.data() + s.size();
  const auto r = std::from_chars(s.data(), end, v);
  if (r.ec != std::errc() || r.ptr != end) return std::nullopt;
  if constexpr (std::is_floating_point_v<T>) {
    if (!std::isfinite(v)) return std::nullopt;
  }
  return v;
}

template <typename T>
const char* number_kind() {
  return std::is_floating_point_v<T> ? "a finite number" : "an integer in range";
}

template <typename T>
T parse_number(const std::string& s, const fs::path& path, std::size_t row) {
  if (const auto v = to_number<T>(s)) return *v;
  fail<InputError>("{}: data row {}: '{}' is not {}", path.string(), row + 1, s, number_kind<T>());
}

std::vector<Stamp> read_stamps(const fs::path& path) {
  const auto rows = read_csv(path, 2);
  std::vector<Stamp> stamps;
  stamps.reserve(rows.size());
  for (std::size_t r = 0; r < rows.size(); ++r) {
    ensure<InputError>(parse_number<std::size_t>(rows[r][0], path, r) == r,
                       "{}: data row {}: index {} out of order", path.string(), r + 1, rows[r][0]);
    stamps.push_back(parse_number<Stamp>(rows[r][1], path, r));
    ensure<InputError>(r == 0 || stamps[r] > stamps[r - 1], "{}: data row {}: stamps must increase",
                       path.string(), r + 1);
  }
  return stamps;
}

// ---------------------------------------------------------------------------------------------
// Fast PNG writer for the large, noisy images (colour, depth, thermal). Sensor noise makes these
// nearly incompressible, and deflate cost 60–70 % of the time of `semfuse sim`; these PNGs use
// stored (uncompressed) deflate blocks instead: standard PNGs that every decoder reads, written
// at memory speed, ~1.7× larger than OpenCV's default output. Label images (highly compressible)
// still go through OpenCV.

constexpr std::array<std::array<std::uint32_t, 256>, 8> make_crc_tables() {
  std::array<std::array<std::uint32_t, 256>, 8> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xedb88320u ^ (c >> 1) : c >> 1;
    t[0][i] = c;
  }
  for (std::uint32_t i = 0; i < 256; ++i) {
    for (int s = 1; s < 8; ++s) t[s][i] = (t[s - 1][i] >> 8) ^ t[0][t[s - 1][i] & 0xff];
  }
  return t;
}
constexpr auto kCrcTables = make_crc_tables();

/// CRC-32 (PNG / zlib polynomial), slicing-by-8.
std::uint32_t crc32(std::uint32_t crc, const unsigned char* p, std::size_t n) {
  crc = ~crc;
  while (n >= 8) {
    std::uint32_t a, b;
    std::memcpy(&a, p, 4);
    std::memcpy(&b, p + 4, 4);
    a ^= crc;
    crc = kCrcTables[7][a & 0xff] ^ kCrcTables[6][(a >> 8) & 0xff] ^
          kCrcTables[5][(a >> 16) & 0xff] ^ kCrcTables[4][a >> 24] ^ kCrcTables[3][b & 0xff] ^
          kCrcTables[2][(b >> 8) & 0xff] ^ kCrcTables[1][(b >> 16) & 0xff] ^ kCrcTables[0][b >> 24];
    p += 8;
    n -= 8;
  }
  while (n--) crc = kCrcTables[0][(crc ^ *p++) & 0xff] ^ (crc >> 8);
  return ~crc;
}

/// Adler-32 of zlib streams (modulo deferred over blocks of 5552 bytes).
std::uint32_t adler32(const unsigned char* p, std::size_t n) {
  std::uint32_t a = 1, b = 0;
  while (n > 0) {
    const std::size_t k = std::min<std::size_t>(n, 5552);
    for (std::size_t i = 0; i < k; ++i) {
      a += p[i];
      b += a;
    }
    a %= 65521;
    b %= 65521;
    p += k;
    n -= k;
  }
  return (b << 16) | a;
}

void put_be32(std::string& s, std::uint32_t v) {
  const char b[4] = {static_cast<char>(v >> 24), static_cast<char>(v >> 16),
                     static_cast<char>(v >> 8), static_cast<char>(v)};
  s.append(b, 4);
}

void png_chunk(std::string& out, const char* type, const std::string& data) {
  put_be32(out, static_cast<std::uint32_t>(data.size()));
  const std::size_t start = out.size();
  out.append(type, 4);
  out.append(data);
  put_be32(out,
           crc32(0, reinterpret_cast<const unsigned char*>(out.data() + start), data.size() + 4));
}

/// PNG with stored deflate blocks for CV_8UC1 / CV_8UC3 (BGR) / CV_16UC1 images.
std::string encode_png_stored(const cv::Mat& m) {
  const int type = m.type();
  ensure(type == CV_8UC1 || type == CV_8UC3 || type == CV_16UC1,
         "encode_png_stored: unsupported image type {}", type);
  const int W = m.cols, H = m.rows;
  const std::size_t row_bytes = static_cast<std::size_t>(W) * m.elemSize();
  // Raw scanlines: filter byte 0 (none), RGB order, 16-bit big-endian.
  std::string raw(static_cast<std::size_t>(H) * (row_bytes + 1), '\0');
  for (int v = 0; v < H; ++v) {
    auto* dst = reinterpret_cast<unsigned char*>(raw.data()) +
                static_cast<std::size_t>(v) * (row_bytes + 1);
    dst[0] = 0;
    ++dst;
    const unsigned char* src = m.ptr<unsigned char>(v);
    if (type == CV_8UC1) {
      std::memcpy(dst, src, row_bytes);
    } else if (type == CV_8UC3) {
      for (int u = 0; u < W; ++u) {
        dst[3 * u] = src[3 * u + 2];
        dst[3 * u + 1] = src[3 * u + 1];
        dst[3 * u + 2] = src[3 * u];
      }
    } else {
      for (int u = 0; u < W; ++u) {
        dst[2 * u] = src[2 * u + 1];
        dst[2 * u + 1] = src[2 * u];
      }
    }
  }
  std::string idat;
  idat.reserve(raw.size() + raw.size() / 65535 * 5 + 16);
  idat += static_cast<char>(0x78);  // zlib header: deflate, 32 K window, no dictionary
  idat += static_cast<char>(0x01);
  for (std::size_t pos = 0; pos < raw.size() || pos == 0;) {
    const std::size_t n = std::min<std::size_t>(65535, raw.size() - pos);
    const bool last = pos + n >= raw.size();
    idat += static_cast<char>(last ? 1 : 0);  // BFINAL, BTYPE = 00 (stored)
    idat += static_cast<char>(n & 0xff);
    idat += static_cast<char>(n >> 8);
    idat += static_cast<char>(~n & 0xff);
    idat += static_cast<char>((~n >> 8) & 0xff);
    idat.append(raw, pos, n);
    pos += n;
    if (last) break;
  }
  put_be32(idat, adler32(reinterpret_cast<const unsigned char*>(raw.data()), raw.size()));
  std::string out("\x89PNG\r\n\x1a\n", 8);
  std::string ihdr;
  put_be32(ihdr, static_cast<std::uint32_t>(W));
  put_be32(ihdr, static_cast<std::uint32_t>(H));
  ihdr += static_cast<char>(type == CV_16UC1 ? 16 : 8);  // bit depth
  ihdr += static_cast<char>(type == CV_8UC3 ? 2 : 0);    // colour type: RGB / grey
  ihdr += '\0';                                          // compression, filter, interlace
  ihdr += '\0';
  ihdr += '\0';
  png_chunk(out, "IHDR", ihdr);
  png_chunk(out, "IDAT", idat);
  png_chunk(out, "IEND", std::string());
  return out;
}

void write_png_fast(const fs::path& path, const cv::Mat& m) {
  write_file_atomic(path, encode_png_stored(m));
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Scan and voxel-map files

std::uint64_t sequence_file_checksum(const char* data, std::size_t n) { return checksum(data, n); }

void write_scan_file(const fs::path& path, const data::LidarScan& scan) {
  const PointCloud& c = scan.cloud;
  c.validate(path.string());
  const std::size_t n = c.size();
  ensure(c.has_intensity() || n == 0, "write_scan_file({}): intensity missing", path.string());
  ensure(c.has_time() || n == 0, "write_scan_file({}): time offsets missing", path.string());
  ensure(c.has_ring() || n == 0, "write_scan_file({}): rings missing", path.string());
  ensure(c.has_column() || n == 0, "write_scan_file({}): columns missing", path.string());
  const bool labels = !scan.gt_labels.empty();
  ensure(!labels || scan.gt_labels.size() == n, "write_scan_file({}): {} labels for {} points",
         path.string(), scan.gt_labels.size(), n);
  std::string buf;
  buf.reserve(48 + n * 25);
  buf.append(kScanMagic, 8);
  put<std::uint32_t>(buf, 1);
  put<std::uint32_t>(buf, labels ? kScanHasLabels : 0);
  put<std::uint64_t>(buf, n);
  put<std::int64_t>(buf, c.stamp);
  put_array(buf, c.x);
  put_array(buf, c.y);
  put_array(buf, c.z);
  put_array(buf, c.intensity);
  put_array(buf, c.time_offset_ns);
  put_array(buf, c.ring);
  put_array(buf, c.column);
  if (labels) put_array(buf, scan.gt_labels);
  put<std::uint64_t>(buf, checksum(buf.data(), buf.size()));
  write_file_atomic(path, buf);
}

data::LidarScan read_scan_file(const fs::path& path) {
  const std::string data = read_binary(path);
  ensure<InputError>(data.size() >= 8 && std::memcmp(data.data(), kScanMagic, 8) == 0,
                     "{}: not a semfuse scan file (bad magic)", path.string());
  check_checksum(data, path);
  Cursor cur(data, path);
  cur.get<std::uint64_t>();  // magic
  const auto version = cur.get<std::uint32_t>();
  ensure<InputError>(version == 1, "{}: scan format version {} not supported (expected 1)",
                     path.string(), version);
  const auto flags = cur.get<std::uint32_t>();
  ensure<InputError>((flags & ~kScanHasLabels) == 0, "{}: field 'flags': unknown bits {:#x}",
                     path.string(), flags);
  const auto n = cur.get<std::uint64_t>();
  const std::size_t point_bytes = 24 + ((flags & kScanHasLabels) ? 1 : 0);
  // Checked before multiplying: a count near 2^62 wraps the product into a plausible size.
  const auto expected = checked_file_size(32, n, point_bytes, 8);
  ensure<InputError>(
      expected.has_value() && data.size() == *expected,
      "{}: field 'point count': {} points need {} bytes, the file has {}", path.string(), n,
      expected ? fmt::format("{}", *expected) : std::string("more than 2^64"), data.size());
  data::LidarScan scan;
  PointCloud& c = scan.cloud;
  c.stamp = cur.get<std::int64_t>();
  c.frame_id = "lidar";
  cur.get_array(c.x, n);
  cur.get_array(c.y, n);
  cur.get_array(c.z, n);
  cur.get_array(c.intensity, n);
  cur.get_array(c.time_offset_ns, n);
  cur.get_array(c.ring, n);
  cur.get_array(c.column, n);
  if (flags & kScanHasLabels) cur.get_array(scan.gt_labels, n);
  return scan;
}

void write_gt_voxel_map(const fs::path& path, const data::GtVoxelMap& map) {
  std::string buf;
  buf.reserve(40 + map.voxels.size() * 17);
  buf.append(kVoxelMagic, 8);
  put<std::uint32_t>(buf, 1);
  put<std::uint32_t>(buf, 0);
  put<double>(buf, map.voxel_size_m);
  put<std::uint64_t>(buf, map.voxels.size());
  for (const data::GtVoxel& v : map.voxels) {
    put(buf, v.ix);
    put(buf, v.iy);
    put(buf, v.iz);
    put(buf, v.label);
    put(buf, v.points);
  }
  put<std::uint64_t>(buf, checksum(buf.data(), buf.size()));
  write_file_atomic(path, buf);
}

data::GtVoxelMap read_gt_voxel_map(const fs::path& path) {
  const std::string data = read_binary(path);
  ensure<InputError>(data.size() >= 8 && std::memcmp(data.data(), kVoxelMagic, 8) == 0,
                     "{}: not a semfuse voxel map (bad magic)", path.string());
  check_checksum(data, path);
  Cursor cur(data, path);
  cur.get<std::uint64_t>();
  const auto version = cur.get<std::uint32_t>();
  ensure<InputError>(version == 1, "{}: voxel map version {} not supported", path.string(),
                     version);
  cur.get<std::uint32_t>();
  data::GtVoxelMap map;
  map.voxel_size_m = cur.get<double>();
  ensure<InputError>(std::isfinite(map.voxel_size_m) && map.voxel_size_m > 0,
                     "{}: field 'voxel size' = {} (expected a positive number)", path.string(),
                     map.voxel_size_m);
  const auto n = cur.get<std::uint64_t>();
  const auto expected = checked_file_size(32, n, 17, 8);
  ensure<InputError>(expected.has_value() && data.size() == *expected,
                     "{}: field 'voxel count': {} voxels do not match the file size ({} bytes)",
                     path.string(), n, data.size());
  map.voxels.resize(n);
  for (data::GtVoxel& v : map.voxels) {
    v.ix = cur.get<std::int32_t>();
    v.iy = cur.get<std::int32_t>();
    v.iz = cur.get<std::int32_t>();
    v.label = cur.get<Label>();
    v.points = cur.get<std::uint32_t>();
  }
  return map;
}

// ---------------------------------------------------------------------------------------------
// Writer

SequenceWriter::SequenceWriter(const fs::path& dir, SequenceInfo info,
                               const data::RigCalibration& calibration, const Trajectory& gt,
                               std::vector<Stamp> scan_stamps,
                               std::vector<std::vector<Stamp>> image_stamps)
    : dir_(dir),
      info_(std::move(info)),
      calibration_(calibration),
      scan_stamps_(std::move(scan_stamps)),
      image_stamps_(std::move(image_stamps)) {
  ensure(image_stamps_.size() == calibration_.cameras.size(),
         "SequenceWriter: {} stamp lists for {} cameras", image_stamps_.size(),
         calibration_.cameras.size());
  std::error_code ec;
  fs::create_directories(dir_, ec);
  ensure(!ec && fs::is_directory(dir_), "cannot create output folder '{}': {}", dir_.string(),
         ec ? ec.message() : std::string("not a folder"));
  // An old sequence.yaml would make a half-written folder look complete.
  fs::remove(dir_ / "sequence.yaml", ec);
  ensure(!ec, "cannot replace '{}': {}", (dir_ / "sequence.yaml").string(), ec.message());

  // calibration.yaml
  const LidarModel& lm = calibration_.lidar;
  std::string cal =
      "# semfuse sequence calibration (docs/sequence-format.md). T_B_S: sensor S in base B.\n";
  cal += "lidar:\n";
  cal += fmt::format(
      "  model: {}\n  columns: {}\n  rate_hz: {}\n  min_range_m: {}\n  max_range_m: {}\n", lm.name,
      lm.columns, lm.rate_hz, lm.min_range_m, lm.max_range_m);
  cal += "  beam_elevation_rad: [";
  for (std::size_t r = 0; r < lm.beam_elevation_rad.size(); ++r) {
    cal += fmt::format("{}{}", r ? ", " : "", lm.beam_elevation_rad[r]);
  }
  cal += "]\n";
  cal += "  T_B_S: " + pose_yaml(calibration_.T_B_L) + "\n";
  cal += "cameras:\n";
  for (const data::CameraCalibration& c : calibration_.cameras) {
    const PinholeCamera& k = c.camera;
    const Distortion& d = k.distortion();
    cal += fmt::format("  - name: {}\n    kind: {}\n    has_depth: {}\n", c.name, kind_name(c.kind),
                       c.has_depth);
    cal += fmt::format(
        "    width: {}\n    height: {}\n    fx: {}\n    fy: {}\n    cx: {}\n    cy: {}\n",
        k.width(), k.height(), k.fx(), k.fy(), k.cx(), k.cy());
    cal += fmt::format("    distortion_k1_k2_p1_p2_k3: [{}, {}, {}, {}, {}]\n", d.k1, d.k2, d.p1,
                       d.p2, d.k3);
    cal += fmt::format("    rate_hz: {}\n    depth_max_m: {}\n", c.rate_hz, c.depth_max_m);
    cal += "    T_B_S: " + pose_yaml(c.T_B_C) + "\n";
  }
  write_file_atomic(dir_ / "calibration.yaml", cal);

  // Stamp lists and GT poses.
  write_file_atomic(dir_ / "lidar" / "stamps.csv", stamps_csv(scan_stamps_));
  for (std::size_t c = 0; c < calibration_.cameras.size(); ++c) {
    write_file_atomic(dir_ / calibration_.cameras[c].name / "stamps.csv",
                      stamps_csv(image_stamps_[c]));
  }
  has_gt_ = !gt.empty();
  if (has_gt_) {
    std::string csv = "stamp_ns,tx,ty,tz,qx,qy,qz,qw\n";
    csv.reserve(gt.size() * 120);
    for (const StampedPose& p : gt.poses()) {
      const auto& t = p.T_W_B.translation();
      const auto& q = p.T_W_B.rotation();
      csv += fmt::format("{},{},{},{},{},{},{},{}\n", p.stamp, t.x(), t.y(), t.z(), q.x(), q.y(),
                         q.z(), q.w());
    }
    write_file_atomic(dir_ / "poses_gt.csv", csv);
  }
  boxes_.resize(calibration_.cameras.size());
  for (std::size_t c = 0; c < boxes_.size(); ++c) boxes_[c].resize(image_stamps_[c].size());
}

void SequenceWriter::write_scan(const data::LidarScan& scan) const {
  ensure(scan.index < scan_stamps_.size(), "SequenceWriter: scan index {} of {}", scan.index,
         scan_stamps_.size());
  write_scan_file(dir_ / "lidar" / frame_name(scan.index, "scan"), scan);
}

void SequenceWriter::write_image(std::size_t camera, const data::CameraFrame& image) {
  ensure(camera < calibration_.cameras.size(), "SequenceWriter: camera {} of {}", camera,
         calibration_.cameras.size());
  ensure(image.index < image_stamps_[camera].size(), "SequenceWriter: frame {} of {} ({})",
         image.index, image_stamps_[camera].size(), calibration_.cameras[camera].name);
  const fs::path base = dir_ / calibration_.cameras[camera].name;
  const std::string name = frame_name(image.index, "png");
  if (!image.image.empty()) write_png_fast(base / "image" / name, image.image);
  if (!image.depth_mm.empty()) write_png_fast(base / "depth" / name, image.depth_mm);
  if (!image.thermal_raw.empty()) write_png_fast(base / "raw" / name, image.thermal_raw);
  if (!image.gt_labels.empty()) write_png(base / "labels" / name, image.gt_labels);
  std::lock_guard<std::mutex> lock(boxes_mutex_);
  boxes_[camera][image.index] = image.gt_boxes;
}

void SequenceWriter::finish(const data::GtVoxelMap* gt_voxel_map) {
  for (std::size_t c = 0; c < calibration_.cameras.size(); ++c) {
    std::string csv = "frame,stamp_ns,instance_id,label,x0,y0,x1,y1,visible_pixels\n";
    for (std::size_t i = 0; i < boxes_[c].size(); ++i) {
      for (const data::GtBox& b : boxes_[c][i]) {
        csv += fmt::format("{},{},{},{},{},{},{},{},{}\n", i, image_stamps_[c][i], b.instance_id,
                           static_cast<int>(b.label), b.box.x0, b.box.y0, b.box.x1, b.box.y1,
                           b.visible_pixels);
      }
    }
    write_file_atomic(dir_ / calibration_.cameras[c].name / "boxes_gt.csv", csv);
  }
  if (gt_voxel_map) write_gt_voxel_map(dir_ / "gt" / "voxel_map.bin", *gt_voxel_map);
  std::string y =
      "# semfuse sequence (docs/sequence-format.md). Written last: its presence marks a complete "
      "folder.\n";
  y += fmt::format("format: {}\nversion: {}\n", kSequenceFormat, kSequenceVersion);
  y += fmt::format("name: \"{}\"\nsource: \"{}\"\nseed: {}\nduration_s: {}\n", info_.name,
                   info_.source, info_.seed, info_.duration_s);
  y += fmt::format("taxonomy: \"{}\"\nclasses: [", info_.taxonomy);
  for (std::size_t k = 0; k < info_.class_names.size(); ++k) {
    y += fmt::format("{}\"{}\"", k ? ", " : "", info_.class_names[k]);
  }
  y += "]\n";
  y += fmt::format("lidar: {{scans: {}}}\n", scan_stamps_.size());
  y += "cameras:\n";
  for (std::size_t c = 0; c < calibration_.cameras.size(); ++c) {
    y += fmt::format("  - {{name: {}, frames: {}}}\n", calibration_.cameras[c].name,
                     image_stamps_[c].size());
  }
  y += fmt::format("gt: {{poses: {}, voxel_map: {}}}\n", has_gt_, gt_voxel_map != nullptr);
  write_file_atomic(dir_ / "sequence.yaml", y);
}

// ---------------------------------------------------------------------------------------------
// Reader

namespace {

/// What sequence.yaml says besides the info: the scan count and whether GT poses exist.
struct SequenceHeader {
  SequenceInfo info;
  std::size_t n_scans = 0;
  bool gt_poses = false;
};

/// sequence.yaml: format and version checks, the sequence info, the counts.
SequenceHeader read_sequence_header(const YAML::Node& s, const std::string& src) {
  SequenceHeader h;
  ensure<InputError>(is_map(s), "{}: expected a map at the top level", src);
  check_keys(s,
             {"format", "version", "name", "source", "seed", "duration_s", "taxonomy", "classes",
              "lidar", "cameras", "gt"},
             src, "sequence");
  const auto format = required<std::string>(s, "format", src, "a string");
  ensure<InputError>(format == kSequenceFormat, "{}: format is '{}', expected '{}'",
                     where(src, s["format"]), format, kSequenceFormat);
  const int version = required<int>(s, "version", src, "an integer");
  ensure<InputError>(version == kSequenceVersion, "{}: version {} not supported (expected {})",
                     where(src, s["version"]), version, kSequenceVersion);
  h.info.name = optional<std::string>(s, "name", src, "a string", "");
  h.info.source = optional<std::string>(s, "source", src, "a string", "");
  h.info.seed = optional<std::uint64_t>(s, "seed", src, "an integer", 0);
  h.info.duration_s = optional<double>(s, "duration_s", src, "a number", 0.0);
  h.info.taxonomy = optional<std::string>(s, "taxonomy", src, "a string", "");
  h.info.class_names = optional<std::vector<std::string>>(s, "classes", src, "a list of names", {});
  const YAML::Node lidar_n = s["lidar"];
  ensure<InputError>(is_map(lidar_n), "{}: missing map 'lidar'", where(src, s));
  h.n_scans = required<std::size_t>(lidar_n, "scans", src, "an integer");
  const YAML::Node gt_n = s["gt"];
  h.gt_poses = is_map(gt_n) && optional<bool>(gt_n, "poses", src, "true/false", false);
  return h;
}

/// calibration.yaml, lidar section: the LiDAR model and T_B_L.
void read_lidar_calibration(const YAML::Node& c, const std::string& csrc,
                            data::RigCalibration& cal) {
  const YAML::Node l = c["lidar"];
  ensure<InputError>(is_map(l), "{}: missing map 'lidar'", where(csrc, c));
  check_keys(
      l,
      {"model", "columns", "rate_hz", "min_range_m", "max_range_m", "beam_elevation_rad", "T_B_S"},
      csrc, "lidar");
  LidarModel& lm = cal.lidar;
  lm.name = optional<std::string>(l, "model", csrc, "a string", "custom");
  lm.columns = required<int>(l, "columns", csrc, "an integer");
  lm.rate_hz = required<double>(l, "rate_hz", csrc, "a number");
  lm.min_range_m = required<double>(l, "min_range_m", csrc, "a number");
  lm.max_range_m = required<double>(l, "max_range_m", csrc, "a number");
  lm.beam_elevation_rad =
      required<std::vector<double>>(l, "beam_elevation_rad", csrc, "a list of numbers (rad)");
  try {
    lm.validate();
  } catch (const InputError& e) {
    fail<InputError>("{}: {}", where(csrc, l), e.what());
  }
  cal.T_B_L = pose_from_yaml(l["T_B_S"], csrc, "lidar.T_B_S");
}

/// calibration.yaml, one camera.
data::CameraCalibration read_camera_calibration(const YAML::Node& n, const std::string& csrc) {
  check_keys(n,
             {"name", "kind", "has_depth", "width", "height", "fx", "fy", "cx", "cy",
              "distortion_k1_k2_p1_p2_k3", "rate_hz", "depth_max_m", "T_B_S"},
             csrc, "camera");
  data::CameraCalibration cc;
  cc.name = required<std::string>(n, "name", csrc, "a string");
  const auto kind = required<std::string>(n, "kind", csrc, "rgb or thermal");
  ensure<InputError>(kind == "rgb" || kind == "thermal",
                     "{}: camera '{}': kind '{}' must be rgb or thermal", where(csrc, n["kind"]),
                     cc.name, kind);
  cc.kind = kind == "rgb" ? SensorKind::kRgb : SensorKind::kThermal;
  cc.has_depth = optional<bool>(n, "has_depth", csrc, "true/false", false);
  const auto dist = optional<std::vector<double>>(n, "distortion_k1_k2_p1_p2_k3", csrc,
                                                  "a list of 5 numbers", {0, 0, 0, 0, 0});
  ensure<InputError>(dist.size() == 5, "{}: camera '{}': distortion needs 5 numbers",
                     where(csrc, n), cc.name);
  try {
    cc.camera = PinholeCamera(
        required<int>(n, "width", csrc, "an integer"),
        required<int>(n, "height", csrc, "an integer"), required<double>(n, "fx", csrc, "a number"),
        required<double>(n, "fy", csrc, "a number"), required<double>(n, "cx", csrc, "a number"),
        required<double>(n, "cy", csrc, "a number"),
        Distortion{dist[0], dist[1], dist[2], dist[3], dist[4]});
  } catch (const InputError& e) {
    fail<InputError>("{}: camera '{}': {}", where(csrc, n), cc.name, e.what());
  }
  cc.rate_hz = optional<double>(n, "rate_hz", csrc, "a number", 0.0);
  cc.depth_max_m = optional<double>(n, "depth_max_m", csrc, "a number", 0.0);
  cc.T_B_C = pose_from_yaml(n["T_B_S"], csrc, cc.name + ".T_B_S");
  return cc;
}

/// poses_gt.csv: stamp, x, y, z, qx, qy, qz, qw per row.
Trajectory read_gt_poses(const fs::path& p) {
  const auto rows = read_csv(p, 8);
  std::vector<StampedPose> poses;
  poses.reserve(rows.size());
  for (std::size_t r = 0; r < rows.size(); ++r) {
    double v[7];
    for (int k = 0; k < 7; ++k) v[k] = parse_number<double>(rows[r][k + 1], p, r);
    const Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);
    ensure<InputError>(std::abs(q.norm() - 1.0) < 1e-3, "{}: data row {}: quaternion not unit",
                       p.string(), r + 1);
    poses.push_back({parse_number<Stamp>(rows[r][0], p, r), Pose(q, {v[0], v[1], v[2]})});
  }
  try {
    return Trajectory(std::move(poses));
  } catch (const InputError& e) {
    fail<InputError>("{}: {}", p.string(), e.what());
  }
}

/// calibration.yaml: the LiDAR and the cameras (names unique).
void read_calibration(const YAML::Node& c, const std::string& csrc, data::RigCalibration& cal) {
  check_keys(c, {"lidar", "cameras"}, csrc, "calibration");
  read_lidar_calibration(c, csrc, cal);
  const YAML::Node cams = c["cameras"];
  ensure<InputError>(!cams.IsDefined() || cams.IsSequence(), "{}: 'cameras' must be a list",
                     where(csrc, c));
  for (std::size_t k = 0; cams.IsDefined() && k < cams.size(); ++k) {
    const YAML::Node n = cams[k];
    const data::CameraCalibration cc = read_camera_calibration(n, csrc);
    ensure<InputError>(!cal.find_camera(cc.name), "{}: camera name '{}' used twice", where(csrc, n),
                       cc.name);
    cal.cameras.push_back(cc);
  }
}

/// Index of the first value >= limit, or nullopt.
template <typename T>
std::optional<std::size_t> first_at_or_above(const std::vector<T>& v, std::size_t limit) {
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (static_cast<std::size_t>(v[i]) >= limit) return i;
  }
  return std::nullopt;
}

/// Rings, columns and labels of a scan must index the calibration's beams and columns and the
/// sequence's classes (a ring beyond the beam table reads outside it downstream).
void check_scan_ranges(const data::LidarScan& scan, const LidarModel& lidar,
                       std::size_t num_classes, const fs::path& p) {
  const PointCloud& c = scan.cloud;
  const auto rings = static_cast<std::size_t>(lidar.rings());
  if (const auto i = first_at_or_above(c.ring, rings)) {
    fail<InputError>("{}: field 'ring': point {} has ring {}, the calibration has {} beams",
                     p.string(), *i, c.ring[*i], rings);
  }
  const auto columns = static_cast<std::size_t>(lidar.columns);
  if (const auto i = first_at_or_above(c.column, columns)) {
    fail<InputError>("{}: field 'column': point {} has column {}, the calibration has {} columns",
                     p.string(), *i, c.column[*i], columns);
  }
  if (num_classes == 0) return;
  if (const auto i = first_at_or_above(scan.gt_labels, num_classes)) {
    fail<InputError>("{}: field 'label': point {} has label {}, sequence.yaml lists {} classes",
                     p.string(), *i, static_cast<int>(scan.gt_labels[*i]), num_classes);
  }
}

}  // namespace

SequenceReader::SequenceReader(const fs::path& dir) : dir_(dir) {
  std::error_code ec;
  ensure<InputError>(fs::is_directory(dir_, ec), "{}: not a folder", dir_.string());
  const fs::path seq_path = dir_ / "sequence.yaml";
  ensure<InputError>(fs::is_regular_file(seq_path, ec),
                     "{}: missing (not a semfuse sequence, or an incomplete one)",
                     seq_path.string());
  const YamlDocument seq = load_yaml_file(seq_path);
  const std::string& src = seq.source;
  const YAML::Node& s = seq.root;
  const SequenceHeader header = with_yaml_errors(src, [&] { return read_sequence_header(s, src); });
  info_ = header.info;
  const std::size_t n_scans = header.n_scans;

  // calibration.yaml
  const YamlDocument cal_doc = load_yaml_file(dir_ / "calibration.yaml");
  const std::string& csrc = cal_doc.source;
  const YAML::Node& c = cal_doc.root;
  with_yaml_errors(csrc, [&] { read_calibration(c, csrc, calibration_); });

  // Stamp lists must agree with sequence.yaml.
  scan_stamps_ = read_stamps(dir_ / "lidar" / "stamps.csv");
  ensure<InputError>(scan_stamps_.size() == n_scans,
                     "{}: {} stamps, but sequence.yaml says {} scans",
                     (dir_ / "lidar" / "stamps.csv").string(), scan_stamps_.size(), n_scans);
  with_yaml_errors(src, [&] { read_image_stamps(s, src); });
  boxes_.resize(calibration_.cameras.size());

  // GT poses.
  if (header.gt_poses) {
    gt_trajectory_ = read_gt_poses(dir_ / "poses_gt.csv");
  }
}

void SequenceReader::read_image_stamps(const YAML::Node& s, const std::string& src) {
  const YAML::Node seq_cams = s["cameras"];
  for (const data::CameraCalibration& cc : calibration_.cameras) {
    const fs::path p = dir_ / cc.name / "stamps.csv";
    image_stamps_.push_back(read_stamps(p));
    for (std::size_t k = 0; is_list(seq_cams) && k < seq_cams.size(); ++k) {
      const YAML::Node entry = seq_cams[k];
      ensure<InputError>(entry.IsMap(), "{}: 'cameras' entries must be maps {{name, frames}}",
                         where(src, entry));
      const YAML::Node name = entry["name"];
      if (name.IsDefined() && as<std::string>(name, src, "cameras[].name", "a string") == cc.name) {
        const auto frames = required<std::size_t>(entry, "frames", src, "an integer");
        ensure<InputError>(frames == image_stamps_.back().size(),
                           "{}: {} stamps, but sequence.yaml says {} frames", p.string(),
                           image_stamps_.back().size(), frames);
      }
    }
  }
}

fs::path SequenceReader::scan_path(std::size_t i) const {
  return dir_ / "lidar" / frame_name(i, "scan");
}

data::LidarScan SequenceReader::load_scan(std::size_t i) const {
  ensure<RangeError>(i < scan_stamps_.size(), "load_scan: scan {} of {} in {}", i,
                     scan_stamps_.size(), dir_.string());
  const fs::path p = scan_path(i);
  data::LidarScan scan = read_scan_file(p);
  scan.index = i;
  ensure<InputError>(scan.cloud.stamp == scan_stamps_[i],
                     "{}: stamp {} differs from lidar/stamps.csv ({})", p.string(),
                     scan.cloud.stamp, scan_stamps_[i]);
  check_scan_ranges(scan, calibration_.lidar, info_.class_names.size(), p);
  warn_non_finite(scan.cloud, p);
  return scan;
}

void SequenceReader::warn_non_finite(const PointCloud& c, const fs::path& p) const {
  std::size_t bad = 0;
  for (std::size_t i = 0; i < c.size(); ++i) {
    bad += std::isfinite(c.x[i]) && std::isfinite(c.y[i]) && std::isfinite(c.z[i]) ? 0 : 1;
  }
  // Sensors mark missing returns with NaN: the scan is kept (the map skips and counts those
  // points); one line says so, for the first such scan of the sequence.
  if (bad > 0 && !warned_non_finite_.exchange(true)) {
    spdlog::warn(
        "{}: field 'x, y, z': {} of {} points are NaN / Inf (kept; the map skips them; "
        "later scans are not reported)",
        p.string(), bad, c.size());
  }
}

fs::path SequenceReader::image_path(std::size_t camera, std::size_t i,
                                    const std::string& part) const {
  return dir_ / calibration_.cameras.at(camera).name / part / frame_name(i, "png");
}

data::CameraFrame SequenceReader::load_image(std::size_t camera, std::size_t i,
                                             const ImageParts& parts) const {
  ensure<RangeError>(camera < calibration_.cameras.size(), "load_image: camera {} of {}", camera,
                     calibration_.cameras.size());
  ensure<RangeError>(i < image_stamps_[camera].size(), "load_image: frame {} of {} ({})", i,
                     image_stamps_[camera].size(), calibration_.cameras[camera].name);
  const data::CameraCalibration& cc = calibration_.cameras[camera];
  const int W = cc.camera.width(), H = cc.camera.height();
  data::CameraFrame out;
  out.index = i;
  out.camera = cc.name;
  out.stamp = image_stamps_[camera][i];
  auto load = [&](const std::string& part, int type) {
    const fs::path p = image_path(camera, i, part);
    cv::Mat m = read_image(p);
    ensure<InputError>(m.cols == W && m.rows == H, "{}: image is {}x{}, calibration says {}x{}",
                       p.string(), m.cols, m.rows, W, H);
    ensure<InputError>(m.type() == type, "{}: unexpected pixel type {} (expected {})", p.string(),
                       m.type(), type);
    return m;
  };
  const bool thermal = cc.kind == SensorKind::kThermal;
  if (parts.image) out.image = load("image", thermal ? CV_8UC1 : CV_8UC3);
  if (parts.depth && cc.has_depth) out.depth_mm = load("depth", CV_16UC1);
  if (parts.thermal_raw && thermal) out.thermal_raw = load("raw", CV_16UC1);
  if (parts.gt_labels && fs::exists(image_path(camera, i, "labels"))) {
    out.gt_labels = load("labels", CV_8UC1);
  }
  out.gt_boxes = gt_boxes(camera, i);
  return out;
}

namespace {

/// Splits one CSV line at commas (no quoting: the formats never need it).
std::vector<std::string> split_fields(const std::string& line) {
  std::vector<std::string> f;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    f.push_back(line.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    if (comma == std::string::npos) return f;
    start = comma + 1;
  }
}

template <typename T>
T box_field(const std::vector<std::string>& f, std::size_t k, const char* name) {
  if (const auto v = to_number<T>(f[k])) return *v;
  fail<InputError>("field '{}': '{}' is not {}", name, f[k], number_kind<T>());
}

/// One data row of boxes_gt.csv: frame and box; InputError (without file and line) when bad.
std::pair<std::size_t, data::GtBox> parse_box_row(const std::string& line, std::size_t n_frames) {
  const std::vector<std::string> f = split_fields(line);
  ensure<InputError>(f.size() == 9, "expected 9 comma-separated fields, got {}", f.size());
  const auto frame = box_field<std::size_t>(f, 0, "frame");
  ensure<InputError>(frame < n_frames, "field 'frame': {} is not below the camera's {} frames",
                     frame, n_frames);
  data::GtBox b;
  b.instance_id = box_field<std::uint32_t>(f, 2, "instance_id");
  const auto label = box_field<std::uint8_t>(f, 3, "label");
  b.label = static_cast<Label>(label);
  b.box = {box_field<float>(f, 4, "x0"), box_field<float>(f, 5, "y0"), box_field<float>(f, 6, "x1"),
           box_field<float>(f, 7, "y1")};
  b.visible_pixels = box_field<std::uint32_t>(f, 8, "visible_pixels");
  return {frame, b};
}

}  // namespace

GtBoxTable read_boxes_csv(const fs::path& path, std::size_t num_frames) {
  GtBoxTable t;
  t.frames.resize(num_frames);
  std::istringstream in(read_text_file(path));
  std::string line;
  std::size_t line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line_no == 1 || line.empty()) continue;  // header
    try {
      auto [frame, box] = parse_box_row(line, num_frames);
      t.frames[frame].push_back(box);
    } catch (const InputError& e) {
      // One bad row costs that row: the other boxes of the camera stay usable.
      t.warnings.push_back(
          fmt::format("{}:{}: {} (row skipped)", path.string(), line_no, e.what()));
    }
  }
  return t;
}

void SequenceReader::load_boxes(std::size_t camera) const {
  auto table =
      std::make_unique<std::vector<std::vector<data::GtBox>>>(image_stamps_[camera].size());
  const fs::path p = dir_ / calibration_.cameras[camera].name / "boxes_gt.csv";
  std::error_code ec;
  if (fs::exists(p, ec)) {
    GtBoxTable t = read_boxes_csv(p, table->size());
    for (const std::string& w : t.warnings) spdlog::warn("{}", w);
    skipped_box_rows_ += t.warnings.size();
    *table = std::move(t.frames);
  }
  boxes_[camera] = std::move(table);
}

const std::vector<data::GtBox>& SequenceReader::gt_boxes(std::size_t camera, std::size_t i) const {
  std::lock_guard<std::mutex> lock(boxes_mutex_);
  if (!boxes_.at(camera)) load_boxes(camera);
  return boxes_[camera]->at(i);
}

bool SequenceReader::has_gt_voxel_map() const { return fs::exists(dir_ / "gt" / "voxel_map.bin"); }

std::vector<Stamp> read_stamps_csv(const fs::path& path) { return read_stamps(path); }

Trajectory read_gt_poses_csv(const fs::path& path) { return read_gt_poses(path); }

data::GtVoxelMap SequenceReader::load_gt_voxel_map() const {
  return read_gt_voxel_map(dir_ / "gt" / "voxel_map.bin");
}

}  // namespace semfuse::io
