#include "semfuse/sim/simulator.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>

#include "semfuse/core/error.hpp"
#include "semfuse/core/fork_join_edges.hpp"
#include "semfuse/sim/detail/shading.hpp"
#include "semfuse/sim/random.hpp"

namespace semfuse::sim {

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
constexpr std::uint64_t kLidarSalt = 0x11da7, kCameraSalt = 0xca3e7a;

/// Camera frame C (x right, y down, z forward) in a mount frame M (x forward, y left, z up).
Eigen::Matrix3d R_M_C() {
  Eigen::Matrix3d r;
  r << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  return r;
}

Pose camera_extrinsic(const CameraSimConfig& c) {
  const Eigen::Matrix3d R_B_M =
      (Eigen::AngleAxisd(c.mount_yaw_deg * kDeg, Eigen::Vector3d::UnitZ()) *
       Eigen::AngleAxisd(c.mount_pitch_deg * kDeg, Eigen::Vector3d::UnitY()))
          .toRotationMatrix();
  return Pose(Eigen::Quaterniond(R_B_M * R_M_C()),
              Eigen::Vector3d(c.mount_x_m, c.mount_y_m, c.mount_z_m));
}

PinholeCamera camera_model(const CameraSimConfig& c) {
  const double f = 0.5 * c.width / std::tan(0.5 * c.horizontal_fov_deg * kDeg);
  return {c.width, c.height, f, f, 0.5 * (c.width - 1), 0.5 * (c.height - 1), c.distortion};
}

/// Clamp that compiles to min/max instructions (std::clamp on floats becomes branches, which
/// mispredict on noisy pixel values).
inline float clampf(float x, float lo, float hi) { return std::min(std::max(x, lo), hi); }

/// Triangular noise with unit variance from 32 random bits (sum of two 16-bit uniforms).
inline float tri_noise(std::uint32_t bits) {
  const float a = static_cast<float>(bits & 0xffff), b = static_cast<float>(bits >> 16);
  return (a + b - 65535.f) * (1.f / 26754.f);  // σ of the sum = 65536 / sqrt(6)
}

double seconds_since(Stamp t, Stamp start) { return static_cast<double>(t - start) * 1e-9; }

}  // namespace

void validate(const SimConfig& c) {
  ensure<InputError>(std::isfinite(c.seconds) && c.seconds > 0 && c.seconds <= 3600,
                     "sim config: seconds must be in (0, 3600], got {}", c.seconds);
  c.lidar.model.validate();
  ensure<InputError>(c.lidar.dynamic_updates_per_sweep >= 1 &&
                         c.lidar.dynamic_updates_per_sweep <= c.lidar.model.columns,
                     "sim config: lidar.dynamic_updates_per_sweep must be in [1, columns], got {}",
                     c.lidar.dynamic_updates_per_sweep);
  ensure<InputError>(c.gt_voxel_size_m > 0.01, "sim config: gt_voxel_size_m must be > 0.01, got {}",
                     c.gt_voxel_size_m);
  for (std::size_t i = 0; i < c.cameras.size(); ++i) {
    const CameraSimConfig& k = c.cameras[i];
    ensure<InputError>(!k.name.empty(), "sim config: cameras[{}] has no name", i);
    for (std::size_t j = 0; j < i; ++j) {
      ensure<InputError>(c.cameras[j].name != k.name, "sim config: camera name '{}' used twice",
                         k.name);
    }
    ensure<InputError>(k.kind == SensorKind::kRgb || k.kind == SensorKind::kThermal,
                       "sim config: camera '{}': kind must be rgb or thermal", k.name);
    ensure<InputError>(k.width >= 4 && k.height >= 4 && k.width <= 8192 && k.height <= 8192,
                       "sim config: camera '{}': size {}x{} out of range [4, 8192]", k.name,
                       k.width, k.height);
    ensure<InputError>(k.horizontal_fov_deg > 1 && k.horizontal_fov_deg < 170,
                       "sim config: camera '{}': horizontal_fov_deg must be in (1, 170), got {}",
                       k.name, k.horizontal_fov_deg);
    ensure<InputError>(k.rate_hz > 0 && k.rate_hz <= 200,
                       "sim config: camera '{}': rate_hz must be in (0, 200], got {}", k.name,
                       k.rate_hz);
    ensure<InputError>(k.agc_low_percentile >= 0 && k.agc_high_percentile <= 100 &&
                           k.agc_low_percentile < k.agc_high_percentile,
                       "sim config: camera '{}': need 0 <= agc_low_percentile < "
                       "agc_high_percentile <= 100",
                       k.name);
  }
}

// ---------------------------------------------------------------------------------------------
// Workers and tables

struct Simulator::CameraTables {
  std::vector<Eigen::Vector2f> xy;  // per pixel: undistorted normalised (x/z, y/z) of its centre
};

struct Simulator::Worker {
  std::unique_ptr<RayCaster::View> view;
  std::vector<float> depth;           // camera depth (z) per pixel, 0 = none
  std::vector<std::uint16_t> object;  // object index per pixel (0 = static or sky)
  std::vector<float> temperature;     // thermal scratch
  std::vector<std::uint32_t> random;  // per-pixel random bits for the depth pass
};

std::unique_ptr<Simulator::Worker> Simulator::acquire() const {
  {
    std::lock_guard<std::mutex> lock(pool_mutex_);
    if (!free_workers_.empty()) {
      std::unique_ptr<Worker> w = std::move(free_workers_.back());
      free_workers_.pop_back();
      return w;
    }
  }
  auto w = std::make_unique<Worker>();
  w->view = caster_->make_view();
  return w;
}

void Simulator::release(std::unique_ptr<Worker> worker) const {
  std::lock_guard<std::mutex> lock(pool_mutex_);
  free_workers_.push_back(std::move(worker));
}

Simulator::Simulator(SimConfig config, Taxonomy taxonomy)
    : config_(std::move(config)), taxonomy_(std::move(taxonomy)) {
  validate(config_);
  // 1. World and flight.
  scene_ = generate_scene(config_.scene, config_.seed, taxonomy_);
  trajectory_ = generate_uav_trajectory(scene_, config_.trajectory, config_.seed,
                                        config_.start_stamp, config_.seconds);
  caster_ = std::make_unique<RayCaster>(scene_);
  noise_ = std::make_unique<detail::NoiseTable>(hash2(config_.seed, 0x7e7));
  for (std::size_t g = 0; g < gamma_lut_.size(); ++g) {
    gamma_lut_[g] = 255.f * std::sqrt(static_cast<float>(g) / 1023.f);
  }

  // 2. Calibration.
  calibration_.lidar = config_.lidar.model;
  calibration_.T_B_L = Pose::translation_only(
      {config_.lidar.mount_x_m, config_.lidar.mount_y_m, config_.lidar.mount_z_m});
  for (const CameraSimConfig& c : config_.cameras) {
    data::CameraCalibration cal;
    cal.name = c.name;
    cal.kind = c.kind;
    cal.has_depth = c.kind == SensorKind::kRgb && c.depth;
    cal.camera = camera_model(c);
    cal.T_B_C = camera_extrinsic(c);
    cal.rate_hz = c.rate_hz;
    cal.depth_max_m = cal.has_depth ? c.depth_max_m : 0.0;
    calibration_.cameras.push_back(cal);
  }

  // 3. Schedule: complete sweeps inside the duration; camera frames with a small stamp jitter.
  const Stamp start = config_.start_stamp, end = start + from_seconds(config_.seconds);
  const LidarModel& lm = config_.lidar.model;
  for (std::size_t i = 0;; ++i) {
    const Stamp t = start + from_seconds(config_.lidar.time_offset_s + i / lm.rate_hz);
    if (t + lm.sweep_duration_ns() > end) break;
    scan_stamps_.push_back(t);
  }
  for (std::size_t c = 0; c < config_.cameras.size(); ++c) {
    const CameraSimConfig& cam = config_.cameras[c];
    std::vector<Stamp> stamps;
    for (std::size_t k = 0;; ++k) {
      const double jitter =
          cam.stamp_jitter_s * (2.0 * unit_float(hash3(config_.seed, 0x57a3 + c, k)) - 1.0);
      const Stamp t = start + from_seconds(cam.time_offset_s + k / cam.rate_hz + jitter);
      if (t >= end) break;
      stamps.push_back(t);
    }
    image_stamps_.push_back(std::move(stamps));
  }

  // 4. Ray tables: LiDAR beam directions per column; camera pixel rays (undistorted once).
  const int rings = lm.rings(), cols = lm.columns;
  beam_dirs_L_.resize(static_cast<std::size_t>(rings) * cols);
  for (int c = 0; c < cols; ++c) {
    const double az = lm.column_azimuth(c);
    for (int r = 0; r < rings; ++r) {
      const double el = lm.beam_elevation_rad[r];
      beam_dirs_L_[static_cast<std::size_t>(c) * rings + r] = Eigen::Vector3f(
          static_cast<float>(std::cos(el) * std::cos(az)),
          static_cast<float>(std::cos(el) * std::sin(az)), static_cast<float>(std::sin(el)));
    }
  }
  for (const data::CameraCalibration& cal : calibration_.cameras) {
    auto tab = std::make_unique<CameraTables>();
    const int w = cal.camera.width(), h = cal.camera.height();
    tab->xy.resize(static_cast<std::size_t>(w) * h);
    ForkJoinEdges edges;
    edges.fork();
    tbb::parallel_for(0, h, [&](int v) {
      edges.enter();
      for (int u = 0; u < w; ++u) {
        const Eigen::Vector2d xn = cal.camera.undistort_normalized(Eigen::Vector2d(u, v));
        tab->xy[static_cast<std::size_t>(v) * w + u] = xn.cast<float>();
      }
      edges.leave();
    });
    edges.join();
    tables_.push_back(std::move(tab));
  }
  box_class_of_label_.assign(256, -1);
  for (std::size_t k = 0; k < config_.box_classes.size(); ++k) {
    box_class_of_label_[taxonomy_.index_of(config_.box_classes[k])] = static_cast<int>(k);
  }
}

Simulator::~Simulator() = default;

// ---------------------------------------------------------------------------------------------
// LiDAR

namespace {

/// One sweep being rendered: the constants of its returns and the scan they go into.
struct LidarPass {
  const RayCaster& caster;
  const detail::NoiseTable& noise;
  const std::vector<Eigen::Vector3f>& beam_dirs_L;  // column-major: [column * rings + ring]
  int rings = 0;
  std::uint64_t key = 0;
  float min_r = 0, max_r = 0, sigma = 0, p_drop = 0, grazing = 0, inoise = 0;
  data::LidarScan& out;

  /// All rings of column c, 16 beams per packet, from origin o with rotation R (world ← L).
  void cast_column(RayCaster::View& view, RayPacket16& packet, int c, std::int32_t offset_ns,
                   const Eigen::Matrix3f& R, const Eigen::Vector3f& o) const {
    for (int r0 = 0; r0 < rings; r0 += 16) {
      for (int l = 0; l < 16; ++l) {
        const int r = r0 + l;
        if (r < rings) {
          packet.set(l, o, R * beam_dirs_L[static_cast<std::size_t>(c) * rings + r], min_r, max_r);
        } else {
          packet.disable(l);
        }
      }
      view.intersect(packet);
      add_returns(view, packet, c, r0, offset_ns, o);
    }
  }

  /// The returns of one packet: dropouts, grazing and weak echoes removed, range and intensity
  /// noise added; points in the LiDAR frame.
  void add_returns(const RayCaster::View& view, const RayPacket16& packet, int c, int r0,
                   std::int32_t offset_ns, const Eigen::Vector3f& o) const {
    PointCloud& cloud = out.cloud;
    for (int l = 0; l < 16 && r0 + l < rings; ++l) {
      if (!packet.hit(l)) continue;
      const int r = r0 + l;
      const std::uint64_t h = hash2(key, static_cast<std::uint64_t>(c) * rings + r);
      if (unit_float(h) < p_drop) continue;
      const Eigen::Vector3f d(packet.rayhit.ray.dir_x[l], packet.rayhit.ray.dir_y[l],
                              packet.rayhit.ray.dir_z[l]);
      const Eigen::Vector3f n = view.normal_world(packet, l, d);
      const float cos_inc = -n.dot(d);
      if (cos_inc < grazing) continue;
      const std::uint32_t k = packet.object(l);
      const Material& m = caster.material(k, packet.prim(l));
      const float range = packet.t(l);
      // Texture modulates remission (dark windows, tile joints).
      const Eigen::Vector3f p_W = o + range * d;
      const Eigen::Vector3f p_O =
          k == 0 ? p_W
                 : Eigen::Vector3f(view.rotation(k).transpose() * (p_W - view.translation(k)));
      const Eigen::Vector3f n_O = k == 0 ? n : Eigen::Vector3f(view.rotation(k).transpose() * n);
      const float refl =
          clampf(m.reflectivity * detail::pattern_factor(noise, m, p_O, n_O), 0.f, 1.f);
      // Weak echoes are lost: dark surfaces far away at a grazing angle.
      const float rel = range / max_r;
      if (refl * cos_inc < 0.04f * rel * rel) continue;
      const std::uint64_t h2 = mix64(h);
      const float noisy = range + sigma * normal_float(h2);
      const float intensity =
          clampf(refl * (0.35f + 0.65f * cos_inc) + inoise * normal_float(mix64(h2)), 0.f, 1.f);
      const Eigen::Vector3f& dl = beam_dirs_L[static_cast<std::size_t>(c) * rings + r];
      cloud.push_back(dl.x() * noisy, dl.y() * noisy, dl.z() * noisy, intensity, offset_ns,
                      static_cast<std::uint16_t>(r), static_cast<std::uint16_t>(c));
      out.gt_labels.push_back(m.label);
    }
  }
};

}  // namespace

data::LidarScan Simulator::render_scan(std::size_t i) const {
  ensure<RangeError>(i < scan_stamps_.size(), "render_scan: scan {} of {}", i, scan_stamps_.size());
  std::unique_ptr<Worker> worker = acquire();
  struct Return {
    const Simulator& s;
    std::unique_ptr<Worker>& w;
    ~Return() { s.release(std::move(w)); }
  } give_back{*this, worker};
  RayCaster::View& view = *worker->view;

  const LidarSimConfig& cfg = config_.lidar;
  const LidarModel& lm = cfg.model;
  const int rings = lm.rings(), cols = lm.columns;
  const Stamp stamp = scan_stamps_[i];
  data::LidarScan out;
  out.index = i;
  PointCloud& cloud = out.cloud;
  cloud.stamp = stamp;
  cloud.frame_id = "lidar";
  cloud.reserve(static_cast<std::size_t>(rings) * cols);
  out.gt_labels.reserve(static_cast<std::size_t>(rings) * cols);
  const LidarPass pass{*caster_,
                       *noise_,
                       beam_dirs_L_,
                       rings,
                       hash3(config_.seed, kLidarSalt, i),
                       static_cast<float>(lm.min_range_m),
                       static_cast<float>(lm.max_range_m),
                       static_cast<float>(cfg.range_noise_sigma_m),
                       static_cast<float>(cfg.dropout_probability),
                       static_cast<float>(cfg.grazing_dropout_cos),
                       static_cast<float>(cfg.intensity_noise_sigma),
                       out};
  const int slices = cfg.dynamic_updates_per_sweep;
  const Pose& T_B_L = calibration_.T_B_L;
  RayPacket16 packet;

  for (int sl = 0; sl < slices; ++sl) {
    const int c0 = sl * cols / slices, c1 = (sl + 1) * cols / slices;
    // Moving objects at the middle of this slice; the platform pose is exact per column.
    view.set_time(
        seconds_since(stamp + lm.column_time_offset_ns((c0 + c1) / 2), config_.start_stamp));
    for (int c = c0; c < c1; ++c) {
      const std::int32_t offset_ns = lm.column_time_offset_ns(c);
      const Pose T_W_L = trajectory_.at(stamp + offset_ns) * T_B_L;
      const Eigen::Matrix3f R = T_W_L.rotation_matrix().cast<float>();
      const Eigen::Vector3f o = T_W_L.translation().cast<float>();
      pass.cast_column(view, packet, c, offset_ns, R, o);
    }
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Cameras

namespace {

/// Sky and sun light of the scene for the camera shading.
struct Lighting {
  explicit Lighting(const Scene& sc)
      : sun(sc.sun_direction_W),
        day(std::clamp(sc.daylight, 0.f, 1.f)),
        sun_strength(0.8f * day),
        sky_light(0.05f + 0.3f * day),
        horizon(Eigen::Vector3f(0.78f, 0.84f, 0.92f) * (0.03f + 0.97f * day)),
        zenith(Eigen::Vector3f(0.32f, 0.52f, 0.85f) * (0.02f + 0.98f * day)) {}
  Eigen::Vector3f sun;
  float day, sun_strength, sky_light;
  Eigen::Vector3f horizon, zenith;
};

/// One camera frame being rendered: its rays, the shading constants and the output buffers.
/// The steps are forced inline into render_image(): the compiler's FMA contraction of the
/// shading depends on the code around it, and the rendered images must stay bit-identical.
struct CameraPass {
  const RayCaster& caster;
  const detail::NoiseTable& noise;
  const std::array<float, 1024>& gamma_lut;
  const Scene& scene;
  const std::vector<Eigen::Vector2f>& xy;  // per pixel: undistorted (x/z, y/z)
  int W = 0, H = 0;
  bool thermal = false;
  std::uint64_t key = 0;
  Eigen::Matrix3f R;  // world ← camera
  Eigen::Vector3f o;  // camera centre in the world
  Lighting light;
  float rgb_sigma = 0, tnoise = 0;
  data::CameraFrame& out;
  std::vector<float>& depth;
  std::vector<std::uint16_t>& object;
  std::vector<float>& temp;
  std::vector<std::uint32_t>& pixel_random;

  /// One pass over 4×4 pixel tiles (one Embree packet each), row of tiles by row of tiles.
  [[gnu::always_inline]] void cast_tiles(RayCaster::View& view) const {
    RayPacket16 packet;
    for (int ty = 0; ty < H; ty += 4) {
      for (int tx = 0; tx < W; tx += 4) {
        for (int l = 0; l < 16; ++l) {
          const int u = tx + (l & 3), v = ty + (l >> 2);
          if (u >= W || v >= H) {
            packet.disable(l);
            continue;
          }
          const Eigen::Vector2f& p = xy[static_cast<std::size_t>(v) * W + u];
          // Direction with z_C = 1: the hit distance t is then the depth along the optical axis.
          packet.set(l, o, R * Eigen::Vector3f(p.x(), p.y(), 1.f), 0.05f, 1e5f);
        }
        view.intersect(packet);
        for (int l = 0; l < 16; ++l) {
          const int u = tx + (l & 3), v = ty + (l >> 2);
          if (u >= W || v >= H) continue;
          const std::size_t pix = static_cast<std::size_t>(v) * W + u;
          const Eigen::Vector3f d(packet.rayhit.ray.dir_x[l], packet.rayhit.ray.dir_y[l],
                                  packet.rayhit.ray.dir_z[l]);
          const std::uint64_t h = hash2(key, pix);
          Eigen::Vector3f colour = Eigen::Vector3f::Zero();  // RGB
          float temperature_c = 0.f;                         // thermal
          const Label label = shade(view, packet, l, pix, d, colour, temperature_c);
          write_pixel(u, v, pix, h, label, colour, temperature_c);
        }
      }
    }
  }

  /// Label and colour (RGB) or temperature (thermal) of lane l's ray; records depth and object.
  [[gnu::always_inline]] Label shade(const RayCaster::View& view, const RayPacket16& packet, int l,
                                     std::size_t pix, const Eigen::Vector3f& d,
                                     Eigen::Vector3f& colour, float& temperature_c) const {
    const Scene& sc = scene;
    Label label = sc.sky_label;
    if (packet.hit(l)) {
      const std::uint32_t k = packet.object(l);
      const float t = packet.t(l);
      const Material& m = caster.material(k, packet.prim(l));
      label = m.label;
      depth[pix] = t;
      object[pix] = static_cast<std::uint16_t>(k);
      const Eigen::Vector3f n = view.normal_world(packet, l, d);
      const Eigen::Vector3f p_W = o + t * d;
      const Eigen::Vector3f p_O =
          k == 0 ? p_W
                 : Eigen::Vector3f(view.rotation(k).transpose() * (p_W - view.translation(k)));
      const Eigen::Vector3f n_O = k == 0 ? n : Eigen::Vector3f(view.rotation(k).transpose() * n);
      const float f = detail::pattern_factor(noise, m, p_O, n_O);
      const float sun_dot = std::max(0.f, n.dot(light.sun));
      if (thermal) {
        // Sun-facing static surfaces warm up; textures show as small temperature variation.
        temperature_c =
            m.temperature_c + 1.5f * (f - 1.f) + (k == 0 ? 3.f * light.day * sun_dot : 0.f);
      } else {
        const float lit = light.sky_light * (0.75f + 0.25f * n.z()) + light.sun_strength * sun_dot;
        colour = m.albedo * (f * lit);
        const float x = t * d.norm() * (1.f / 700.f);
        const float fog = x / (1.f + x);  // aerial perspective, cheaper than 1 − exp(−x)
        colour += fog * (light.horizon - colour);
      }
    } else {
      const float e = clampf(d.z() / d.norm(), 0.f, 1.f);
      if (thermal) {
        temperature_c = sc.sky_temperature_c + 20.f * (1.f - e) * (1.f - e) * (1.f - e);
      } else {
        colour = light.horizon + std::sqrt(e) * (light.zenith - light.horizon);
      }
    }
    return label;
  }

  /// Label, and the temperature (thermal) or the 8-bit colour with sensor noise (RGB).
  [[gnu::always_inline]] void write_pixel(int u, int v, std::size_t pix, std::uint64_t h,
                                          Label label, const Eigen::Vector3f& colour,
                                          float temperature_c) const {
    out.gt_labels.ptr<std::uint8_t>(v)[u] = label;
    if (thermal) {
      temp[pix] = temperature_c + tnoise * normal_float(h);
    } else {
      // Gamma ≈ 2 (table) then sensor noise in 8-bit units (triangular, unit variance).
      auto* bgr = out.image.ptr<std::uint8_t>(v) + 3 * u;
      const std::uint64_t h1 = mix64(h);
      const float c[3] = {colour.z(), colour.y(), colour.x()};
      const std::uint32_t bits[3] = {static_cast<std::uint32_t>(h),
                                     static_cast<std::uint32_t>(h >> 32),
                                     static_cast<std::uint32_t>(h1)};
      for (int ch = 0; ch < 3; ++ch) {
        const int g = static_cast<int>(clampf(c[ch], 0.f, 1.f) * 1023.f + 0.5f);
        const float val = gamma_lut[g] + rgb_sigma * tri_noise(bits[ch]);
        bgr[ch] = static_cast<std::uint8_t>(clampf(val + 0.5f, 0.f, 255.f));
      }
      pixel_random[pix] = static_cast<std::uint32_t>(h1 >> 32);
    }
  }
};

/// Thermal image from per-pixel temperatures (°C, overwritten with centi-Kelvin): raw 16-bit in
/// centi-Kelvin (FLIR TLinear), then AGC: percentiles → 0 / 255 blended with plateau histogram
/// equalisation.
void thermal_agc(const CameraSimConfig& cfg, std::vector<float>& temp, data::CameraFrame& out) {
  const std::size_t N = temp.size();
  auto* raw_px = out.thermal_raw.ptr<std::uint16_t>();  // freshly created: continuous
  auto* agc_px = out.image.ptr<std::uint8_t>();
  float lo = 1e9f, hi = -1e9f;
  for (std::size_t p = 0; p < N; ++p) {
    const float kelvin100 = clampf((temp[p] + 273.15f) * 100.f, 0.f, 65535.f);
    temp[p] = kelvin100;
    lo = std::min(lo, kelvin100);
    hi = std::max(hi, kelvin100);
    raw_px[p] = static_cast<std::uint16_t>(kelvin100 + 0.5f);
  }
  constexpr int kBins = 4096;
  std::vector<std::uint32_t> hist(kBins, 0);
  const float scale = hi > lo ? (kBins - 1) / (hi - lo) : 0.f;
  for (std::size_t p = 0; p < N; ++p) ++hist[static_cast<int>((temp[p] - lo) * scale)];
  auto percentile = [&](double q) {
    const auto target = static_cast<std::uint64_t>(q / 100.0 * static_cast<double>(N));
    std::uint64_t acc = 0;
    for (int b = 0; b < kBins; ++b) {
      acc += hist[b];
      if (acc > target) return lo + static_cast<float>(b) / std::max(scale, 1e-9f);
    }
    return hi;
  };
  const float a = percentile(cfg.agc_low_percentile);
  const float b = std::max(percentile(cfg.agc_high_percentile), a + 10.f);  // ≥ 0.1 K span
  const float g = 255.f / (b - a);
  // FLIR-like plateau histogram equalisation, blended with the linear stretch: large uniform
  // areas (sun-warmed asphalt) get contrast without saturating warm bodies.
  std::size_t nonzero = 0;
  for (const std::uint32_t c : hist) nonzero += c > 0;
  const std::uint32_t plateau = std::max<std::uint32_t>(
      1, static_cast<std::uint32_t>(4 * N / std::max<std::size_t>(nonzero, 1)));
  std::vector<float> lut(kBins);
  double total = 0;
  for (const std::uint32_t c : hist) total += std::min(c, plateau);
  double acc = 0;
  for (int k = 0; k < kBins; ++k) {
    acc += std::min(hist[k], plateau);
    lut[k] = static_cast<float>(255.0 * acc / std::max(total, 1.0));
  }
  const float w = static_cast<float>(cfg.agc_equalization);
  for (std::size_t p = 0; p < N; ++p) {
    const float linear = clampf((temp[p] - a) * g, 0.f, 255.f);
    const float equalised = lut[static_cast<int>((temp[p] - lo) * scale)];
    agc_px[p] =
        static_cast<std::uint8_t>(clampf((1.f - w) * linear + w * equalised + 0.5f, 0.f, 255.f));
  }
}

/// Depth image (mm) from the ray depths: noise growing with z², random holes, holes at depth
/// discontinuities, max range.
void depth_image(const CameraSimConfig& cfg, const std::vector<float>& depth,
                 const std::vector<std::uint32_t>& pixel_random, std::uint64_t key, int W, int H,
                 data::CameraFrame& out) {
  const float coeff = static_cast<float>(cfg.depth_noise_coeff);
  const float zmax = static_cast<float>(cfg.depth_max_m);
  const float p_hole = static_cast<float>(cfg.depth_hole_probability);
  const float edge = static_cast<float>(cfg.depth_edge_threshold);
  for (int v = 0; v < H; ++v) {
    auto* row = out.depth_mm.ptr<std::uint16_t>(v);
    for (int u = 0; u < W; ++u) {
      const std::size_t p = static_cast<std::size_t>(v) * W + u;
      const float z = depth[p];
      const std::uint32_t h = pixel_random[p];
      row[u] = 0;
      if (z <= 0.f || z > zmax || static_cast<float>(h & 0xffff) * (1.f / 65536.f) < p_hole) {
        continue;
      }
      const float zl = u > 0 ? depth[p - 1] : z, zu = v > 0 ? depth[p - W] : z;
      const float zr = u + 1 < W ? depth[p + 1] : z, zd = v + 1 < H ? depth[p + W] : z;
      const float jump = std::max(std::max(std::abs(zl - z), std::abs(zr - z)),
                                  std::max(std::abs(zu - z), std::abs(zd - z)));
      if ((jump > edge * z || zl == 0.f || zr == 0.f) &&
          static_cast<float>(h >> 16) * (1.f / 65536.f) < 0.7f) {
        continue;
      }
      const float zn = z + coeff * z * z * normal_float(hash2(key ^ 0xde9, p));
      row[u] = static_cast<std::uint16_t>(clampf(zn * 1000.f + 0.5f, 1.f, 65535.f));
    }
  }
}

/// GT boxes: visible extent of each (object, class) with enough pixels.
void add_gt_boxes(const std::vector<std::uint16_t>& object,
                  const std::vector<int>& box_class_of_label, const SimConfig& config,
                  const Scene& scene, const Taxonomy& taxonomy, data::CameraFrame& out) {
  const int W = out.gt_labels.cols, H = out.gt_labels.rows;
  const std::size_t n_classes = config.box_classes.size();
  const std::size_t n_obj = scene.objects.size() + 1;
  struct Acc {
    int x0 = 1 << 30, y0 = 1 << 30, x1 = -1, y1 = -1;
    std::uint32_t count = 0;
  };
  std::vector<Acc> acc(n_obj * std::max<std::size_t>(n_classes, 1));
  for (int v = 0; v < H; ++v) {
    const auto* lrow = out.gt_labels.ptr<std::uint8_t>(v);
    for (int u = 0; u < W; ++u) {
      const std::size_t p = static_cast<std::size_t>(v) * W + u;
      const std::uint16_t k = object[p];
      if (k == 0) continue;
      const int bc = box_class_of_label[lrow[u]];
      if (bc < 0) continue;
      Acc& a = acc[k * n_classes + static_cast<std::size_t>(bc)];
      a.x0 = std::min(a.x0, u);
      a.y0 = std::min(a.y0, v);
      a.x1 = std::max(a.x1, u);
      a.y1 = std::max(a.y1, v);
      ++a.count;
    }
  }
  for (std::size_t k = 1; k < n_obj; ++k) {
    for (std::size_t bc = 0; bc < n_classes; ++bc) {
      const Acc& a = acc[k * n_classes + bc];
      if (a.count < static_cast<std::uint32_t>(std::max(1, config.min_box_pixels))) continue;
      data::GtBox b;
      b.box = {static_cast<float>(a.x0), static_cast<float>(a.y0), static_cast<float>(a.x1 + 1),
               static_cast<float>(a.y1 + 1)};
      b.label = taxonomy.index_of(config.box_classes[bc]);
      b.instance_id = scene.objects[k - 1].instance_id;
      b.visible_pixels = a.count;
      out.gt_boxes.push_back(b);
    }
  }
}

}  // namespace

data::CameraFrame Simulator::render_image(std::size_t camera, std::size_t i) const {
  ensure<RangeError>(camera < image_stamps_.size(), "render_image: camera {} of {}", camera,
                     image_stamps_.size());
  ensure<RangeError>(i < image_stamps_[camera].size(), "render_image: frame {} of {} ({})", i,
                     image_stamps_[camera].size(), config_.cameras[camera].name);
  std::unique_ptr<Worker> worker = acquire();
  struct Return {
    const Simulator& s;
    std::unique_ptr<Worker>& w;
    ~Return() { s.release(std::move(w)); }
  } give_back{*this, worker};
  RayCaster::View& view = *worker->view;

  const CameraSimConfig& cfg = config_.cameras[camera];
  const data::CameraCalibration& cal = calibration_.cameras[camera];
  const CameraTables& tab = *tables_[camera];
  const int W = cal.camera.width(), H = cal.camera.height();
  const std::size_t N = static_cast<std::size_t>(W) * H;
  const bool thermal = cfg.kind == SensorKind::kThermal;
  const std::uint64_t key = hash3(config_.seed, kCameraSalt + camera, i);

  data::CameraFrame out;
  out.index = i;
  out.camera = cfg.name;
  out.stamp = image_stamps_[camera][i];
  view.set_time(seconds_since(out.stamp, config_.start_stamp));
  const Pose T_W_C = trajectory_.at(out.stamp) * cal.T_B_C;

  out.gt_labels.create(H, W, CV_8UC1);
  if (thermal) {
    out.thermal_raw.create(H, W, CV_16UC1);
    out.image.create(H, W, CV_8UC1);
  } else {
    out.image.create(H, W, CV_8UC3);
    if (cal.has_depth) out.depth_mm.create(H, W, CV_16UC1);
  }
  std::vector<float>& depth = worker->depth;
  std::vector<std::uint16_t>& object = worker->object;
  std::vector<float>& temp = worker->temperature;
  std::vector<std::uint32_t>& pixel_random = worker->random;
  if (!thermal) pixel_random.resize(N);
  depth.assign(N, 0.f);
  object.assign(N, 0);
  if (thermal) temp.assign(N, 0.f);

  const CameraPass pass{*caster_,
                        *noise_,
                        gamma_lut_,
                        scene_,
                        tab.xy,
                        W,
                        H,
                        thermal,
                        key,
                        T_W_C.rotation_matrix().cast<float>(),
                        T_W_C.translation().cast<float>(),
                        Lighting(scene_),
                        static_cast<float>(cfg.rgb_noise_sigma),
                        static_cast<float>(cfg.thermal_noise_sigma_k),
                        out,
                        depth,
                        object,
                        temp,
                        pixel_random};
  pass.cast_tiles(view);
  if (thermal) {
    thermal_agc(cfg, temp, out);
  } else if (cal.has_depth) {
    depth_image(cfg, depth, pixel_random, key, W, H, out);
  }
  add_gt_boxes(object, box_class_of_label_, config_, scene_, taxonomy_, out);
  return out;
}

// ---------------------------------------------------------------------------------------------
// Whole sequence

GenerateResult generate_sequence(const Simulator& sim, SequenceSink& sink,
                                 const GenerateOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  struct Job {
    Stamp stamp;
    int camera;  // -1 = LiDAR
    std::size_t index;
  };
  std::vector<Job> jobs;
  for (std::size_t i = 0; i < sim.num_scans(); ++i) jobs.push_back({sim.scan_stamps()[i], -1, i});
  for (std::size_t c = 0; c < sim.num_cameras(); ++c) {
    for (std::size_t i = 0; i < sim.num_images(c); ++i) {
      jobs.push_back({sim.image_stamps(c)[i], static_cast<int>(c), i});
    }
  }
  std::stable_sort(jobs.begin(), jobs.end(), [](const Job& a, const Job& b) {
    return a.stamp != b.stamp ? a.stamp < b.stamp : a.camera < b.camera;
  });
  std::atomic<std::size_t> done{0};
  std::atomic<std::uint64_t> points{0};
  std::mutex progress_mutex;
  const int threads =
      options.threads > 0 ? options.threads : tbb::this_task_arena::max_concurrency();
  tbb::task_arena arena(threads);
  ForkJoinEdges edges;
  edges.fork();
  arena.execute([&] {
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, jobs.size(), 1),
        [&](const tbb::blocked_range<std::size_t>& range) {
          edges.enter();
          for (std::size_t j = range.begin(); j != range.end(); ++j) {
            const Job& job = jobs[j];
            if (job.camera < 0) {
              const data::LidarScan scan = sim.render_scan(job.index);
              points += scan.cloud.size();
              sink.write_scan(scan);
            } else {
              const auto cam = static_cast<std::size_t>(job.camera);
              sink.write_image(cam, sim.render_image(cam, job.index));
            }
            const std::size_t n = ++done;
            if (options.on_progress) {
              std::lock_guard<std::mutex> lock(progress_mutex);
              options.on_progress(
                  {n, jobs.size(),
                   std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()});
            }
          }
          edges.leave();
        },
        tbb::simple_partitioner());
  });
  edges.join();
  GenerateResult result;
  result.scans = sim.num_scans();
  result.images = jobs.size() - sim.num_scans();
  result.lidar_points = points;
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return result;
}

}  // namespace semfuse::sim
