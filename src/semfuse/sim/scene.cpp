// Procedural town generation. Layout (top view): a grid of blocks; around each block a raised
// sidewalk ring (0.15 m curb); between blocks roads (z = 0) with dashed centre lines. Blocks hold
// buildings (split parcels, optional set-back upper storeys, hedges) or parks (grass, ring path,
// trees, bushes, benches, fence). Street furniture stands in a line 0.6 m from the curb: trees,
// street lights, signs, bins, parked bicycles. Moving objects drive, ride and walk around blocks
// on fixed lane offsets so that they never cross each other's lanes or the UAV corridor (the UAV
// stays within `lateral_max_m` of a street centre line, above 4 m, and no object reaches into
// that corridor above 3.2 m).
//
// No two surfaces are coplanar and overlapping with different materials (Embree would pick either
// one depending on the ray API): raised slabs never emit their bottom face, stacked boxes never
// emit the face they stand on, and markings float 1 cm above the road.

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>

#include "semfuse/core/error.hpp"
#include "semfuse/sim/random.hpp"
#include "semfuse/sim/scene.hpp"

namespace semfuse::sim {

namespace {

constexpr double kPi = std::numbers::pi;
constexpr float kCurb = 0.15f;  // height of sidewalks and block lots above the road

constexpr float kPalette[][3] = {{0.75f, 0.70f, 0.62f}, {0.62f, 0.40f, 0.32f},
                                 {0.80f, 0.78f, 0.74f}, {0.55f, 0.57f, 0.60f},
                                 {0.70f, 0.60f, 0.45f}, {0.45f, 0.42f, 0.40f}};  // facades
constexpr float kClothes[][3] = {{0.15f, 0.2f, 0.45f}, {0.6f, 0.1f, 0.1f},  {0.85f, 0.85f, 0.8f},
                                 {0.2f, 0.2f, 0.2f},   {0.3f, 0.5f, 0.25f}, {0.8f, 0.6f, 0.2f}};
constexpr float kPaint[][3] = {{0.7f, 0.7f, 0.72f}, {0.1f, 0.1f, 0.12f}, {0.6f, 0.05f, 0.05f},
                               {0.1f, 0.2f, 0.5f},  {0.9f, 0.9f, 0.9f},  {0.3f, 0.3f, 0.32f}};

using V3 = Eigen::Vector3f;
using V2 = Eigen::Vector2d;

/// Taxonomy labels the generator needs, resolved by name.
struct Labels {
  Label building, road, sidewalk, terrain, vegetation, sky, person, bicycle, car, truck, barrier,
      pole, sign, object, unlabeled;

  explicit Labels(const Taxonomy& t) {
    std::vector<std::string> missing;
    auto get = [&](const char* name) -> Label {
      const auto l = t.find(name);
      if (!l) missing.emplace_back(name);
      return l.value_or(0);
    };
    building = get("building");
    road = get("road");
    sidewalk = get("sidewalk");
    terrain = get("terrain");
    vegetation = get("vegetation");
    sky = get("sky");
    person = get("person");
    bicycle = get("bicycle");
    car = get("car");
    truck = get("truck");
    barrier = get("barrier");
    pole = get("pole");
    sign = get("traffic-sign");
    object = get("object");
    unlabeled = get("unlabeled");
    if (!missing.empty()) {
      std::string list;
      for (const auto& m : missing) list += (list.empty() ? "" : ", ") + m;
      fail<InputError>("simulator: taxonomy '{}' lacks the classes {} (it has: {})", t.name(), list,
                       t.names_joined());
    }
  }
};

/// Builds the scene: material table, static mesh, objects.
class Builder {
 public:
  Builder(const SceneConfig& cfg, std::uint64_t seed, const Taxonomy& taxonomy)
      : cfg_(cfg), rng_(hash2(seed, 0x5ce4e)), seed_(seed), L_(taxonomy) {}

  Scene build();

 private:
  std::uint16_t material(Label label, V3 albedo, TexturePattern pattern, float contrast,
                         float scale_m, float reflectivity, float temperature_c) {
    Material m;
    m.label = label;
    m.albedo = albedo;
    m.pattern = pattern;
    m.texture_contrast = contrast;
    m.texture_scale_m = scale_m;
    m.reflectivity = reflectivity;
    m.temperature_c = temperature_c;
    scene_.materials.push_back(m);
    return static_cast<std::uint16_t>(scene_.materials.size() - 1);
  }
  float ambient() const { return static_cast<float>(cfg_.ambient_temperature_c); }
  V3 vary(const V3& c, float amount) {
    const float f = 1.f + amount * static_cast<float>(rng_.uniform(-1.0, 1.0));
    return (c * f).cwiseMin(1.f).cwiseMax(0.f);
  }

  void layout();
  void ground();
  void slab(double x0, double y0, double x1, double y1, std::uint16_t top, std::uint16_t curb);
  void block_lot(int i, int j);
  void buildings(double x0, double y0, double x1, double y1);
  void building(double x0, double y0, double x1, double y1, double height);
  void park(double x0, double y0, double x1, double y1);
  void street_furniture();
  void tree(const V3& base, double crown_radius_max);
  void street_light(const V3& base, const V2& towards_road);
  void traffic_sign(const V3& base, const V2& towards_road);
  void small_object(const V3& base, float yaw);
  // moving_objects(): people, cyclists, vehicles (driving loops, then parked ones).
  void moving_objects();
  void random_block(int* i, int* j);
  void walkers();
  void standing_people();
  void cyclists();
  void driving_vehicles();
  struct ParkingSlot;
  [[nodiscard]] std::vector<ParkingSlot> parking_slots() const;
  void park_vehicle(ParkingSlot& s, double length, const std::string& kind, Mesh mesh);
  void parked_vehicles();

  Mesh person_mesh(double height, double lift);
  Mesh bicycle_mesh();
  Mesh car_mesh(bool driving);
  Mesh truck_mesh(bool driving);
  void add_object(const std::string& kind, Mesh mesh, MotionPath path) {
    SceneObject o;
    o.instance_id = static_cast<std::uint32_t>(scene_.objects.size() + 1);
    o.kind = kind;
    o.mesh = std::move(mesh);
    o.path = std::move(path);
    scene_.objects.push_back(std::move(o));
  }
  static Pose rest(double x, double y, double z, double yaw) {
    return Pose(Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ())),
                Eigen::Vector3d(x, y, z));
  }
  /// Block region (sidewalk ring + lot) of block (i, j): [x0, x1] × [y0, y1].
  void block_region(int i, int j, double* x0, double* y0, double* x1, double* y1) const {
    *x0 = sx_[i] + hr_;
    *x1 = sx_[i + 1] - hr_;
    *y0 = sy_[j] + hr_;
    *y1 = sy_[j + 1] - hr_;
  }
  /// Rectangle loop (clockwise seen from above when `clockwise`) around a block at `offset`
  /// outside its region (negative: inside).
  std::vector<V2> block_loop(int i, int j, double offset, bool clockwise) const {
    double x0, y0, x1, y1;
    block_region(i, j, &x0, &y0, &x1, &y1);
    x0 -= offset;
    y0 -= offset;
    x1 += offset;
    y1 += offset;
    std::vector<V2> loop = {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};  // counter-clockwise
    if (clockwise) std::reverse(loop.begin(), loop.end());
    return loop;
  }

  const SceneConfig& cfg_;
  Rng rng_;
  std::uint64_t seed_;
  Labels L_;
  Scene scene_;
  std::vector<double> sx_, sy_;  // street centre lines
  double hr_ = 5.0, sw_ = 3.0;
  std::vector<std::vector<bool>> is_park_;
  // shared materials
  std::uint16_t m_road_ = 0, m_marking_ = 0, m_sidewalk_ = 0, m_curb_ = 0, m_grass_ = 0,
                m_path_ = 0, m_trunk_ = 0, m_pole_ = 0, m_sign_ = 0, m_fence_ = 0, m_hedge_ = 0;
};

Scene Builder::build() {
  ensure<InputError>(cfg_.blocks_x >= 1 && cfg_.blocks_y >= 1,
                     "scene: blocks_x and blocks_y must be >= 1, got {} x {}", cfg_.blocks_x,
                     cfg_.blocks_y);
  ensure<InputError>(cfg_.block_size_m >= 16.0, "scene: block_size_m must be >= 16, got {}",
                     cfg_.block_size_m);
  ensure<InputError>(cfg_.road_width_m >= 8.0 && cfg_.sidewalk_width_m >= 2.5,
                     "scene: road_width_m must be >= 8 and sidewalk_width_m >= 2.5 (lanes and "
                     "walkways have fixed offsets), got {} / {}",
                     cfg_.road_width_m, cfg_.sidewalk_width_m);
  const float amb = ambient();
  scene_.sky_label = L_.sky;
  scene_.unlabeled_label = L_.unlabeled;
  scene_.daylight = static_cast<float>(cfg_.daylight);
  scene_.sky_temperature_c = static_cast<float>(cfg_.sky_temperature_c);
  scene_.ambient_temperature_c = amb;
  const double el = cfg_.sun_elevation_deg * kPi / 180, az = cfg_.sun_azimuth_deg * kPi / 180;
  scene_.sun_direction_W =
      V3(static_cast<float>(std::cos(el) * std::cos(az)),
         static_cast<float>(std::cos(el) * std::sin(az)), static_cast<float>(std::sin(el)));

  m_road_ = material(L_.road, {0.22f, 0.22f, 0.24f}, TexturePattern::kNoise, 0.12f, 0.4f, 0.10f,
                     amb + 7.f);
  m_marking_ = material(L_.road, {0.85f, 0.85f, 0.8f}, TexturePattern::kNoise, 0.05f, 0.3f, 0.85f,
                        amb + 8.f);
  m_sidewalk_ = material(L_.sidewalk, {0.58f, 0.56f, 0.52f}, TexturePattern::kTiles, 0.12f, 0.5f,
                         0.30f, amb + 5.f);
  m_curb_ = material(L_.sidewalk, {0.65f, 0.65f, 0.62f}, TexturePattern::kNoise, 0.05f, 0.2f, 0.35f,
                     amb + 6.f);
  m_grass_ = material(L_.terrain, {0.30f, 0.45f, 0.18f}, TexturePattern::kNoise, 0.25f, 0.35f,
                      0.25f, amb + 2.f);
  m_path_ = material(L_.sidewalk, {0.62f, 0.55f, 0.45f}, TexturePattern::kNoise, 0.10f, 0.3f, 0.30f,
                     amb + 6.f);
  m_trunk_ = material(L_.vegetation, {0.30f, 0.22f, 0.15f}, TexturePattern::kNoise, 0.2f, 0.1f,
                      0.30f, amb + 1.f);
  m_pole_ = material(L_.pole, {0.45f, 0.47f, 0.5f}, TexturePattern::kNoise, 0.05f, 0.2f, 0.45f,
                     amb + 3.f);
  m_sign_ = material(L_.sign, {0.85f, 0.75f, 0.1f}, TexturePattern::kNoise, 0.05f, 0.2f, 0.90f,
                     amb + 4.f);
  m_fence_ = material(L_.barrier, {0.55f, 0.42f, 0.35f}, TexturePattern::kNoise, 0.15f, 0.15f,
                      0.45f, amb + 4.f);
  m_hedge_ = material(L_.vegetation, {0.18f, 0.36f, 0.12f}, TexturePattern::kFoliage, 0.35f, 0.12f,
                      0.35f, amb - 1.f);

  layout();
  ground();
  for (int i = 0; i < cfg_.blocks_x; ++i) {
    for (int j = 0; j < cfg_.blocks_y; ++j) block_lot(i, j);
  }
  street_furniture();
  moving_objects();
  return std::move(scene_);
}

void Builder::layout() {
  hr_ = 0.5 * cfg_.road_width_m;
  sw_ = cfg_.sidewalk_width_m;
  const double pitch = cfg_.block_size_m + 2.0 * (hr_ + sw_);
  for (int i = 0; i <= cfg_.blocks_x; ++i) sx_.push_back(i * pitch);
  for (int j = 0; j <= cfg_.blocks_y; ++j) sy_.push_back(j * pitch);
  scene_.streets.street_x = sx_;
  scene_.streets.street_y = sy_;
  scene_.streets.half_road_m = hr_;
  scene_.streets.half_street_m = hr_ + sw_;
  // Parks: a share of the blocks, decided up front so that movers know where the paths are.
  is_park_.assign(cfg_.blocks_x, std::vector<bool>(cfg_.blocks_y, false));
  for (int i = 0; i < cfg_.blocks_x; ++i) {
    for (int j = 0; j < cfg_.blocks_y; ++j) is_park_[i][j] = rng_.bernoulli(cfg_.park_fraction);
  }
}

void Builder::slab(double x0, double y0, double x1, double y1, std::uint16_t top,
                   std::uint16_t curb) {
  const float a = static_cast<float>(x0), b = static_cast<float>(x1), c = static_cast<float>(y0),
              d = static_cast<float>(y1);
  Mesh& m = scene_.static_mesh;
  m.add_quad({a, c, kCurb}, {b, c, kCurb}, {b, d, kCurb}, {a, d, kCurb}, top);
  if (curb != top) {
    m.add_quad({a, c, 0}, {b, c, 0}, {b, c, kCurb}, {a, c, kCurb}, curb);
    m.add_quad({b, c, 0}, {b, d, 0}, {b, d, kCurb}, {b, c, kCurb}, curb);
    m.add_quad({b, d, 0}, {a, d, 0}, {a, d, kCurb}, {b, d, kCurb}, curb);
    m.add_quad({a, d, 0}, {a, c, 0}, {a, c, kCurb}, {a, d, kCurb}, curb);
  }
}

void Builder::ground() {
  Mesh& m = scene_.static_mesh;
  // Road: all cells of the street grid that are not block regions.
  std::vector<double> X, Y;
  for (double x : sx_) {
    X.push_back(x - hr_);
    X.push_back(x + hr_);
  }
  for (double y : sy_) {
    Y.push_back(y - hr_);
    Y.push_back(y + hr_);
  }
  for (std::size_t a = 0; a + 1 < X.size(); ++a) {
    for (std::size_t b = 0; b + 1 < Y.size(); ++b) {
      if (a % 2 == 1 && b % 2 == 1) continue;  // block region
      const float x0 = static_cast<float>(X[a]), x1 = static_cast<float>(X[a + 1]),
                  y0 = static_cast<float>(Y[b]), y1 = static_cast<float>(Y[b + 1]);
      m.add_quad({x0, y0, 0}, {x1, y0, 0}, {x1, y1, 0}, {x0, y1, 0}, m_road_);
    }
  }
  // Dashed centre lines between intersections.
  auto dashes = [&](const V2& from, const V2& to) {
    const V2 d = (to - from).normalized();
    const V2 n(-d.y(), d.x());
    const double len = (to - from).norm();
    for (double s = 1.5; s + 3.0 < len - 1.0; s += 6.0) {
      const V2 a = from + d * s, b = from + d * (s + 3.0);
      auto p = [](const V2& q, const V2& off) {
        return V3(static_cast<float>(q.x() + off.x()), static_cast<float>(q.y() + off.y()), 0.01f);
      };
      m.add_quad(p(a, -0.075 * n), p(b, -0.075 * n), p(b, 0.075 * n), p(a, 0.075 * n), m_marking_);
    }
  };
  for (double y : sy_) {
    for (std::size_t i = 0; i + 1 < sx_.size(); ++i)
      dashes({sx_[i] + hr_, y}, {sx_[i + 1] - hr_, y});
  }
  for (double x : sx_) {
    for (std::size_t j = 0; j + 1 < sy_.size(); ++j)
      dashes({x, sy_[j] + hr_}, {x, sy_[j + 1] - hr_});
  }
  // Outer ring: a sidewalk frame, then grass out to the horizon (no edge inside the LiDAR range).
  const double rx0 = X.front(), rx1 = X.back(), ry0 = Y.front(), ry1 = Y.back();
  auto frame = [&](double inner, double outer, std::uint16_t top, std::uint16_t curb) {
    slab(rx0 - outer, ry0 - outer, rx0 - inner, ry1 + outer, top, top);
    slab(rx1 + inner, ry0 - outer, rx1 + outer, ry1 + outer, top, top);
    slab(rx0 - inner, ry0 - outer, rx1 + inner, ry0 - inner, top, top);
    slab(rx0 - inner, ry1 + inner, rx1 + inner, ry1 + outer, top, top);
    if (curb != top) {
      const float a = static_cast<float>(rx0), b = static_cast<float>(rx1),
                  c = static_cast<float>(ry0), d = static_cast<float>(ry1);
      m.add_quad({a, c, 0}, {b, c, 0}, {b, c, kCurb}, {a, c, kCurb}, curb);
      m.add_quad({b, c, 0}, {b, d, 0}, {b, d, kCurb}, {b, c, kCurb}, curb);
      m.add_quad({b, d, 0}, {a, d, 0}, {a, d, kCurb}, {b, d, kCurb}, curb);
      m.add_quad({a, d, 0}, {a, c, 0}, {a, c, kCurb}, {a, d, kCurb}, curb);
    }
  };
  frame(0.0, sw_, m_sidewalk_, m_curb_);
  frame(sw_, 400.0, m_grass_, m_grass_);
  // Trees and bushes on the grass around the town, so the horizon is not empty.
  const int n_outer = 4 * (cfg_.blocks_x + cfg_.blocks_y);
  for (int k = 0; k < n_outer; ++k) {
    const int side = rng_.uniform_int(0, 3);
    const double off = rng_.uniform(sw_ + 3.0, sw_ + 25.0);
    double x, y;
    if (side < 2) {
      x = rng_.uniform(rx0, rx1);
      y = side == 0 ? ry0 - off : ry1 + off;
    } else {
      y = rng_.uniform(ry0, ry1);
      x = side == 2 ? rx0 - off : rx1 + off;
    }
    tree({static_cast<float>(x), static_cast<float>(y), kCurb}, 3.0);
  }
}

void Builder::block_lot(int i, int j) {
  double x0, y0, x1, y1;
  block_region(i, j, &x0, &y0, &x1, &y1);
  Mesh& m = scene_.static_mesh;
  // Sidewalk ring (four strips) with the curb on the outside, then the lot.
  const float a = static_cast<float>(x0), b = static_cast<float>(x1), c = static_cast<float>(y0),
              d = static_cast<float>(y1), s = static_cast<float>(sw_);
  m.add_quad({a, c, kCurb}, {b, c, kCurb}, {b, c + s, kCurb}, {a, c + s, kCurb}, m_sidewalk_);
  m.add_quad({a, d - s, kCurb}, {b, d - s, kCurb}, {b, d, kCurb}, {a, d, kCurb}, m_sidewalk_);
  m.add_quad({a, c + s, kCurb}, {a + s, c + s, kCurb}, {a + s, d - s, kCurb}, {a, d - s, kCurb},
             m_sidewalk_);
  m.add_quad({b - s, c + s, kCurb}, {b, c + s, kCurb}, {b, d - s, kCurb}, {b - s, d - s, kCurb},
             m_sidewalk_);
  m.add_quad({a, c, 0}, {b, c, 0}, {b, c, kCurb}, {a, c, kCurb}, m_curb_);
  m.add_quad({b, c, 0}, {b, d, 0}, {b, d, kCurb}, {b, c, kCurb}, m_curb_);
  m.add_quad({b, d, 0}, {a, d, 0}, {a, d, kCurb}, {b, d, kCurb}, m_curb_);
  m.add_quad({a, d, 0}, {a, c, 0}, {a, c, kCurb}, {a, d, kCurb}, m_curb_);
  const double lx0 = x0 + sw_, ly0 = y0 + sw_, lx1 = x1 - sw_, ly1 = y1 - sw_;
  m.add_quad({a + s, c + s, kCurb}, {b - s, c + s, kCurb}, {b - s, d - s, kCurb},
             {a + s, d - s, kCurb}, m_grass_);
  if (is_park_[i][j]) {
    park(lx0, ly0, lx1, ly1);
  } else {
    buildings(lx0, ly0, lx1, ly1);
  }
}

void Builder::buildings(double x0, double y0, double x1, double y1) {
  struct Rect {
    double x0, y0, x1, y1;
  };
  std::vector<Rect> parcels = {{x0, y0, x1, y1}};
  for (int level = 0; level < 2; ++level) {
    std::vector<Rect> next;
    for (const Rect& r : parcels) {
      const double w = r.x1 - r.x0, h = r.y1 - r.y0;
      if (rng_.bernoulli(level == 0 ? 0.75 : 0.5) && std::max(w, h) > 16.0) {
        const double f = rng_.uniform(0.38, 0.62);
        if (w >= h) {
          const double xm = r.x0 + f * w;
          next.push_back({r.x0, r.y0, xm, r.y1});
          next.push_back({xm, r.y0, r.x1, r.y1});
        } else {
          const double ym = r.y0 + f * h;
          next.push_back({r.x0, r.y0, r.x1, ym});
          next.push_back({r.x0, ym, r.x1, r.y1});
        }
      } else {
        next.push_back(r);
      }
    }
    parcels.swap(next);
  }
  for (const Rect& r : parcels) {
    const double ix0 = rng_.uniform(0.6, 2.5), ix1 = rng_.uniform(0.6, 2.5),
                 iy0 = rng_.uniform(0.6, 2.5), iy1 = rng_.uniform(0.6, 2.5);
    const Rect f{r.x0 + ix0, r.y0 + iy0, r.x1 - ix1, r.y1 - iy1};
    if (f.x1 - f.x0 < 5.0 || f.y1 - f.y0 < 5.0) continue;
    const double floors =
        std::round(rng_.uniform(cfg_.building_height_min_m, cfg_.building_height_max_m) / 3.0);
    building(f.x0, f.y0, f.x1, f.y1, std::max(2.0, floors) * 3.0 + 0.4);
    // A hedge in front of some buildings, where the gap to the lot edge allows it.
    if (rng_.bernoulli(0.35) && iy0 > 1.4) {
      scene_.static_mesh.add_box({static_cast<float>(0.5 * (f.x0 + f.x1)),
                                  static_cast<float>(r.y0 + 0.5 * iy0), kCurb + 0.6f},
                                 {static_cast<float>(0.5 * (f.x1 - f.x0) - 0.5), 0.35f, 0.6f}, 0.f,
                                 m_hedge_, false);
    }
  }
}

void Builder::building(double x0, double y0, double x1, double y1, double height) {
  const int k = rng_.uniform_int(0, 5);
  const V3 facade = vary(V3(kPalette[k][0], kPalette[k][1], kPalette[k][2]), 0.08f);
  const std::uint16_t wall = material(L_.building, facade, TexturePattern::kWindows, 0.5f, 3.0f,
                                      0.40f, ambient() + static_cast<float>(rng_.uniform(1, 5)));
  const std::uint16_t roof = material(L_.building, vary(V3(0.35f, 0.33f, 0.32f), 0.15f),
                                      TexturePattern::kNoise, 0.15f, 0.6f, 0.30f, ambient() + 9.f);
  auto box = [&](double a, double c, double b, double d, float z0, float z1) {
    const float fa = static_cast<float>(a), fb = static_cast<float>(b), fc = static_cast<float>(c),
                fd = static_cast<float>(d);
    Mesh& m = scene_.static_mesh;
    m.add_quad({fa, fc, z0}, {fb, fc, z0}, {fb, fc, z1}, {fa, fc, z1}, wall);
    m.add_quad({fb, fc, z0}, {fb, fd, z0}, {fb, fd, z1}, {fb, fc, z1}, wall);
    m.add_quad({fb, fd, z0}, {fa, fd, z0}, {fa, fd, z1}, {fb, fd, z1}, wall);
    m.add_quad({fa, fd, z0}, {fa, fc, z0}, {fa, fc, z1}, {fa, fd, z1}, wall);
    m.add_quad({fa, fc, z1}, {fb, fc, z1}, {fb, fd, z1}, {fa, fd, z1}, roof);
  };
  const float top = kCurb + static_cast<float>(height);
  box(x0, y0, x1, y1, kCurb, top);
  if (rng_.bernoulli(0.3) && x1 - x0 > 10 && y1 - y0 > 10) {
    const double in = rng_.uniform(2.0, 4.0);
    box(x0 + in, y0 + in, x1 - in, y1 - in, top, top + static_cast<float>(rng_.uniform(3.0, 6.0)));
  }
}

void Builder::park(double x0, double y0, double x1, double y1) {
  Mesh& m = scene_.static_mesh;
  // Ring path 5 m inside the lot, 2 m wide, 3 cm above the grass.
  const double in = 5.0, w = 2.0;
  const float z = kCurb + 0.03f;
  auto strip = [&](double a, double c, double b, double d) {
    m.add_box(
        {static_cast<float>(0.5 * (a + b)), static_cast<float>(0.5 * (c + d)), kCurb + 0.015f},
        {static_cast<float>(0.5 * (b - a)), static_cast<float>(0.5 * (d - c)), 0.015f}, 0.f,
        m_path_, false);
  };
  (void)z;
  strip(x0 + in, y0 + in, x1 - in, y0 + in + w);
  strip(x0 + in, y1 - in - w, x1 - in, y1 - in);
  strip(x0 + in, y0 + in + w + 0.01, x0 + in + w, y1 - in - w - 0.01);
  strip(x1 - in - w, y0 + in + w + 0.01, x1 - in, y1 - in - w - 0.01);
  // Fence along the lot edge with an entrance gap in the middle of each side.
  const float fh = 0.55f, ft = 0.03f;
  auto fence = [&](double a, double c, double b, double d) {
    if (std::abs(b - a) < 0.2 && std::abs(d - c) < 0.2) return;
    m.add_box({static_cast<float>(0.5 * (a + b)), static_cast<float>(0.5 * (c + d)), kCurb + fh},
              {static_cast<float>(std::max(0.5 * std::abs(b - a), static_cast<double>(ft))),
               static_cast<float>(std::max(0.5 * std::abs(d - c), static_cast<double>(ft))), fh},
              0.f, m_fence_, false);
  };
  const double e = 0.3, xm = 0.5 * (x0 + x1), ym = 0.5 * (y0 + y1), gap = 1.8;
  fence(x0 + e, y0 + e, xm - gap, y0 + e);
  fence(xm + gap, y0 + e, x1 - e, y0 + e);
  fence(x0 + e, y1 - e, xm - gap, y1 - e);
  fence(xm + gap, y1 - e, x1 - e, y1 - e);
  fence(x0 + e, y0 + e + 0.1, x0 + e, ym - gap);
  fence(x0 + e, ym + gap, x0 + e, y1 - e - 0.1);
  fence(x1 - e, y0 + e + 0.1, x1 - e, ym - gap);
  fence(x1 - e, ym + gap, x1 - e, y1 - e - 0.1);
  // Trees and bushes away from the path; benches beside it.
  const double cx0 = x0 + in + 0.5 * w, cx1 = x1 - in - 0.5 * w, cy0 = y0 + in + 0.5 * w,
               cy1 = y1 - in - 0.5 * w;
  auto path_distance = [&](double x, double y) {
    const double dx = std::min(std::abs(x - cx0), std::abs(x - cx1));
    const double dy = std::min(std::abs(y - cy0), std::abs(y - cy1));
    const bool inside_x = x > cx0 - 1 && x<cx1 + 1, inside_y = y> cy0 - 1 && y < cy1 + 1;
    double d = 1e9;
    if (inside_y) d = std::min(d, dx);
    if (inside_x) d = std::min(d, dy);
    return d;
  };
  const int n_trees = rng_.uniform_int(6, 12);
  for (int k = 0, tries = 0; k < n_trees && tries < 200; ++tries) {
    const double x = rng_.uniform(x0 + 2.5, x1 - 2.5), y = rng_.uniform(y0 + 2.5, y1 - 2.5);
    if (path_distance(x, y) < 3.0) continue;
    tree({static_cast<float>(x), static_cast<float>(y), kCurb}, 2.8);
    ++k;
  }
  const int n_bushes = rng_.uniform_int(4, 10);
  for (int k = 0, tries = 0; k < n_bushes && tries < 200; ++tries) {
    const double x = rng_.uniform(x0 + 1.5, x1 - 1.5), y = rng_.uniform(y0 + 1.5, y1 - 1.5);
    if (path_distance(x, y) < 2.0) continue;
    const float r = static_cast<float>(rng_.uniform(0.5, 1.0));
    m.add_ellipsoid({static_cast<float>(x), static_cast<float>(y), kCurb + 0.6f * r},
                    {r, r * 1.1f, 0.8f * r}, 2, 0.18f, rng_.next(), m_hedge_);
    ++k;
  }
  for (int k = 0; k < 2; ++k) {
    const double x = rng_.uniform(cx0 + 3, cx1 - 3);
    small_object({static_cast<float>(x), static_cast<float>(cy0 - 2.0), kCurb}, 0.f);
  }
  (void)ym;
}

void Builder::tree(const V3& base, double crown_radius_max) {
  Mesh& m = scene_.static_mesh;
  const float trunk_h = static_cast<float>(rng_.uniform(2.6, 3.6));
  const float trunk_r = static_cast<float>(rng_.uniform(0.12, 0.22));
  m.add_cylinder(base, trunk_r, trunk_h + 0.5f, 8, m_trunk_);
  const float rh = static_cast<float>(rng_.uniform(1.4, crown_radius_max));
  const float rv = static_cast<float>(rng_.uniform(1.6, 2.8));
  const V3 crown_albedo = vary(V3(0.20f, 0.38f, 0.12f), 0.2f);
  const std::uint16_t crown = material(L_.vegetation, crown_albedo, TexturePattern::kFoliage, 0.4f,
                                       0.15f, 0.35f, ambient() - 1.f);
  m.add_ellipsoid(base + V3(0.f, 0.f, trunk_h + rv * 0.85f), {rh, rh, rv}, 2, 0.2f, rng_.next(),
                  crown);
}

void Builder::street_light(const V3& base, const V2& towards_road) {
  Mesh& m = scene_.static_mesh;
  const float h = 6.0f;
  m.add_cylinder(base, 0.08f, h, 8, m_pole_);
  const V3 dir(static_cast<float>(towards_road.x()), static_cast<float>(towards_road.y()), 0.f);
  const V3 end = base + V3(0, 0, h - 0.1f) + 1.1f * dir;
  m.add_tube(base + V3(0, 0, h - 0.1f), end, 0.04f, 6, m_pole_);
  m.add_box(end + V3(0, 0, -0.12f), {0.25f, 0.12f, 0.06f},
            static_cast<float>(std::atan2(dir.y(), dir.x())), m_pole_);
}

void Builder::traffic_sign(const V3& base, const V2& towards_road) {
  Mesh& m = scene_.static_mesh;
  m.add_cylinder(base, 0.035f, 2.6f, 6, m_pole_);
  // The plate faces the road, 6 cm in front of the post (never coplanar with it).
  const V3 dir(static_cast<float>(towards_road.x()), static_cast<float>(towards_road.y()), 0.f);
  const float yaw = static_cast<float>(std::atan2(dir.y(), dir.x()));
  m.add_box(base + 0.07f * dir + V3(0, 0, 2.3f), {0.02f, 0.32f, 0.32f}, yaw, m_sign_);
}

void Builder::small_object(const V3& base, float yaw) {
  Mesh& m = scene_.static_mesh;
  const int kind = rng_.uniform_int(0, 2);
  const V3 colour = vary(kind == 0 ? V3(0.2f, 0.35f, 0.25f) : V3(0.45f, 0.32f, 0.2f), 0.3f);
  const std::uint16_t mat =
      material(L_.object, colour, TexturePattern::kNoise, 0.1f, 0.2f, 0.35f, ambient() + 3.f);
  if (kind == 0) {  // bin
    m.add_cylinder(base, 0.25f, 0.95f, 10, mat);
  } else if (kind == 1) {  // bench
    const float c = std::cos(yaw), s = std::sin(yaw);
    const V3 back(-s * 0.22f, c * 0.22f, 0.f);
    m.add_box(base + V3(0, 0, 0.45f), {0.8f, 0.22f, 0.03f}, yaw, mat);
    m.add_box(base + back + V3(0, 0, 0.75f), {0.8f, 0.03f, 0.22f}, yaw, mat);
    for (float side : {-0.7f, 0.7f}) {
      m.add_box(base + V3(c * side, s * side, 0.21f), {0.03f, 0.2f, 0.21f}, yaw, mat, false);
    }
  } else {  // stacked crates
    m.add_box(base + V3(0, 0, 0.3f), {0.4f, 0.3f, 0.3f}, yaw, mat, false);
    m.add_box(base + V3(0.05f, 0.02f, 0.8f), {0.3f, 0.25f, 0.2f}, yaw + 0.3f, mat, false);
  }
}

void Builder::street_furniture() {
  // Each block side has a furniture line 0.6 m inside the curb; items reserve 1D intervals.
  struct Side {
    V2 start, dir, towards_road;
    double length;
    std::vector<std::pair<double, double>> used;
    bool free(double a, double b) const {
      for (const auto& u : used) {
        if (a < u.second && b > u.first) return false;
      }
      return a > 2.0 && b < length - 2.0;
    }
  };
  std::vector<Side> sides;
  for (int i = 0; i < cfg_.blocks_x; ++i) {
    for (int j = 0; j < cfg_.blocks_y; ++j) {
      double x0, y0, x1, y1;
      block_region(i, j, &x0, &y0, &x1, &y1);
      const double o = 0.6;
      sides.push_back({{x0, y0 + o}, {1, 0}, {0, -1}, x1 - x0, {}});
      sides.push_back({{x0, y1 - o}, {1, 0}, {0, 1}, x1 - x0, {}});
      sides.push_back({{x0 + o, y0}, {0, 1}, {-1, 0}, y1 - y0, {}});
      sides.push_back({{x1 - o, y0}, {0, 1}, {1, 0}, y1 - y0, {}});
    }
  }
  auto at = [&](const Side& s, double u, double inward = 0.0) {
    const V2 p = s.start + s.dir * u - s.towards_road * inward;
    return V3(static_cast<float>(p.x()), static_cast<float>(p.y()), kCurb);
  };
  // Signs near corners.
  for (int k = 0; k < cfg_.traffic_signs && !sides.empty(); ++k) {
    Side& s = sides[rng_.next() % sides.size()];
    const double u =
        rng_.bernoulli(0.5) ? rng_.uniform(2.2, 3.5) : s.length - rng_.uniform(2.2, 3.5);
    if (!s.free(u - 0.4, u + 0.4)) continue;
    s.used.emplace_back(u - 0.4, u + 0.4);
    traffic_sign(at(s, u), s.towards_road);
  }
  for (Side& s : sides) {
    if (cfg_.street_pole_spacing_m > 0) {
      for (double u = rng_.uniform(4.0, 10.0); u < s.length - 3.0;
           u += cfg_.street_pole_spacing_m * rng_.uniform(0.8, 1.2)) {
        if (!s.free(u - 0.5, u + 0.5)) continue;
        s.used.emplace_back(u - 0.5, u + 0.5);
        street_light(at(s, u), s.towards_road);
      }
    }
    if (cfg_.street_tree_spacing_m > 0) {
      for (double u = rng_.uniform(3.0, 8.0); u < s.length - 3.0;
           u += cfg_.street_tree_spacing_m * rng_.uniform(0.7, 1.3)) {
        if (!s.free(u - 1.5, u + 1.5)) continue;
        s.used.emplace_back(u - 1.5, u + 1.5);
        tree(at(s, u), 2.2);
      }
    }
  }
  for (int k = 0; k < cfg_.small_objects && !sides.empty(); ++k) {
    Side& s = sides[rng_.next() % sides.size()];
    const double u = rng_.uniform(2.5, s.length - 2.5);
    if (!s.free(u - 1.0, u + 1.0)) continue;
    s.used.emplace_back(u - 1.0, u + 1.0);
    // Bins stand at the furniture line; benches and crates by the lot edge.
    const V3 base = at(s, u, rng_.bernoulli(0.5) ? -0.15 : sw_ - 1.2);
    small_object(base, static_cast<float>(std::atan2(s.dir.y(), s.dir.x())));
  }
  for (int k = 0; k < cfg_.bicycles_parked && !sides.empty(); ++k) {
    Side& s = sides[rng_.next() % sides.size()];
    const double u = rng_.uniform(2.5, s.length - 2.5);
    if (!s.free(u - 1.0, u + 1.0)) continue;
    s.used.emplace_back(u - 1.0, u + 1.0);
    const V3 p = at(s, u, -0.1);
    MotionPath path;
    path.rest_pose = rest(p.x(), p.y(), kCurb, std::atan2(s.dir.y(), s.dir.x()));
    add_object("bicycle", bicycle_mesh(), path);
  }
}

Mesh Builder::person_mesh(double height, double lift) {
  const float s = static_cast<float>(height / 1.75), z0 = static_cast<float>(lift);
  const int a = rng_.uniform_int(0, 5), b = rng_.uniform_int(0, 5);
  const float skin_t = static_cast<float>(rng_.uniform(32.5, 34.5));
  const float cloth_t = static_cast<float>(rng_.uniform(28.5, 31.0));
  const std::uint16_t shirt =
      material(L_.person, vary(V3(kClothes[a][0], kClothes[a][1], kClothes[a][2]), 0.15f),
               TexturePattern::kNoise, 0.1f, 0.1f, 0.30f, cloth_t);
  const std::uint16_t trousers =
      material(L_.person, vary(V3(kClothes[b][0], kClothes[b][1], kClothes[b][2]) * 0.6f, 0.15f),
               TexturePattern::kNoise, 0.1f, 0.1f, 0.25f, cloth_t - 1.0f);
  const std::uint16_t skin = material(L_.person, vary(V3(0.75f, 0.55f, 0.42f), 0.25f),
                                      TexturePattern::kNoise, 0.05f, 0.1f, 0.30f, skin_t);
  Mesh m;
  for (float y : {-0.1f, 0.1f})
    m.add_box(V3(0, y, 0.43f) * s + V3(0, 0, z0), V3(0.08f, 0.075f, 0.43f) * s, 0, trousers);
  m.add_box(V3(0, 0, 1.13f) * s + V3(0, 0, z0), V3(0.12f, 0.2f, 0.31f) * s, 0, shirt);
  for (float y : {-0.27f, 0.27f})
    m.add_box(V3(0, y, 1.12f) * s + V3(0, 0, z0), V3(0.06f, 0.06f, 0.3f) * s, 0, shirt);
  m.add_ellipsoid(V3(0, 0, 1.6f) * s + V3(0, 0, z0), V3(0.1f, 0.09f, 0.125f) * s, 1, 0.f, 0, skin);
  return m;
}

Mesh Builder::bicycle_mesh() {
  const V3 colour = vary(V3(0.6f, 0.1f, 0.1f), 0.6f);
  const std::uint16_t frame =
      material(L_.bicycle, colour, TexturePattern::kNoise, 0.05f, 0.1f, 0.45f, ambient() + 2.f);
  const std::uint16_t tyre = material(L_.bicycle, {0.08f, 0.08f, 0.08f}, TexturePattern::kNoise,
                                      0.05f, 0.1f, 0.1f, ambient() + 3.f);
  Mesh m;
  const float r = 0.34f;
  for (float cx : {-0.52f, 0.52f}) {
    const int n = 14;
    for (int k = 0; k < n; ++k) {
      const float a0 = 2.f * std::numbers::pi_v<float> * static_cast<float>(k) / n;
      const float a1 = 2.f * std::numbers::pi_v<float> * static_cast<float>(k + 1) / n;
      m.add_tube({cx + r * std::cos(a0), 0.f, r + r * std::sin(a0)},
                 {cx + r * std::cos(a1), 0.f, r + r * std::sin(a1)}, 0.022f, 5, tyre);
    }
  }
  const V3 rear(-0.52f, 0, r), front(0.52f, 0, r), bb(0.f, 0, 0.3f), seat(-0.15f, 0, 0.82f),
      head(0.38f, 0, 0.82f);
  for (auto [p, q] :
       {std::pair{rear, seat}, {seat, bb}, {bb, head}, {seat, head}, {head, front}, {rear, bb}}) {
    m.add_tube(p, q, 0.02f, 6, frame);
  }
  m.add_tube(head, head + V3(0, 0, 0.14f), 0.02f, 6, frame);
  m.add_tube(head + V3(0, -0.25f, 0.14f), head + V3(0, 0.25f, 0.14f), 0.018f, 6, frame);
  m.add_box(seat + V3(0, 0, 0.05f), {0.12f, 0.06f, 0.025f}, 0, frame);
  return m;
}

Mesh Builder::car_mesh(bool driving) {
  const int k = rng_.uniform_int(0, 5);
  const V3 paint = vary(V3(kPaint[k][0], kPaint[k][1], kPaint[k][2]), 0.1f);
  const float amb = ambient();
  const std::uint16_t body =
      material(L_.car, paint, TexturePattern::kNoise, 0.03f, 0.5f, 0.55f, amb + 4.f);
  const std::uint16_t hood = material(L_.car, paint, TexturePattern::kNoise, 0.03f, 0.5f, 0.55f,
                                      driving ? amb + 28.f : amb + 5.f);
  const std::uint16_t glass =
      material(L_.car, {0.08f, 0.1f, 0.12f}, TexturePattern::kNoise, 0.02f, 0.5f, 0.08f, amb - 2.f);
  const std::uint16_t tyre = material(L_.car, {0.05f, 0.05f, 0.05f}, TexturePattern::kNoise, 0.02f,
                                      0.2f, 0.05f, driving ? amb + 18.f : amb + 2.f);
  const float len = static_cast<float>(rng_.uniform(4.0, 4.7)), hw = 0.9f;
  Mesh m;
  const float xh = 0.5f * len - 0.9f;  // hood starts here
  m.add_box({0.5f * (-0.5f * len + xh), 0, 0.66f}, {0.5f * (xh + 0.5f * len), hw, 0.36f}, 0, body);
  m.add_box({0.5f * (xh + 0.5f * len), 0, 0.64f}, {0.5f * (0.5f * len - xh), hw - 0.01f, 0.34f}, 0,
            hood);
  m.add_box({-0.25f, 0, 1.3f}, {0.5f * len * 0.5f, hw - 0.08f, 0.28f}, 0, glass, false);
  for (float x : {-0.5f * len + 0.75f, 0.5f * len - 0.75f}) {
    for (float y : {-hw + 0.1f, hw - 0.1f}) {
      m.add_tube({x, y - 0.12f, 0.32f}, {x, y + 0.12f, 0.32f}, 0.32f, 10, tyre);
    }
  }
  return m;
}

Mesh Builder::truck_mesh(bool driving) {
  const float amb = ambient();
  const std::uint16_t cargo = material(L_.truck, vary(V3(0.85f, 0.85f, 0.85f), 0.1f),
                                       TexturePattern::kNoise, 0.05f, 0.8f, 0.55f, amb + 5.f);
  const std::uint16_t cab =
      material(L_.truck, vary(V3(0.2f, 0.3f, 0.6f), 0.4f), TexturePattern::kNoise, 0.05f, 0.5f,
               0.5f, driving ? amb + 25.f : amb + 5.f);
  const std::uint16_t dark = material(L_.truck, {0.06f, 0.06f, 0.06f}, TexturePattern::kNoise,
                                      0.02f, 0.2f, 0.06f, driving ? amb + 15.f : amb + 2.f);
  Mesh m;
  m.add_box({-0.05f, 0, 0.62f}, {3.7f, 0.9f, 0.17f}, 0, dark);         // chassis
  m.add_box({-1.25f, 0, 2.0f}, {2.5f, 1.12f, 1.2f}, 0, cargo, false);  // cargo box
  m.add_box({2.55f, 0, 1.85f}, {1.05f, 1.08f, 1.05f}, 0, cab, false);  // cab
  for (float x : {-2.8f, -1.6f, 2.6f}) {
    for (float y : {-0.95f, 0.95f})
      m.add_tube({x, y - 0.15f, 0.45f}, {x, y + 0.15f, 0.45f}, 0.45f, 10, dark);
  }
  return m;
}

void Builder::moving_objects() {
  walkers();
  standing_people();
  cyclists();
  driving_vehicles();
  parked_vehicles();
  (void)seed_;
}

void Builder::random_block(int* i, int* j) {
  *i = rng_.uniform_int(0, cfg_.blocks_x - 1);
  *j = rng_.uniform_int(0, cfg_.blocks_y - 1);
}

void Builder::walkers() {
  // Around a block on the sidewalk (1.8 m inside the curb) or around a park's ring path.
  for (int k = 0; k < cfg_.people_walking; ++k) {
    int i, j;
    random_block(&i, &j);
    MotionPath path;
    if (is_park_[i][j] && rng_.bernoulli(0.5)) {
      path.loop = block_loop(i, j, -(sw_ + 6.0), rng_.bernoulli(0.5));
    } else {
      path.loop = block_loop(i, j, -1.8, rng_.bernoulli(0.5));
    }
    path.speed_mps = rng_.uniform(0.9, 1.6);
    path.phase_m = rng_.uniform(0.0, 200.0);
    path.z_m = kCurb;
    path.turn_m = 1.0;
    path.bob_m = 0.03;
    add_object("person", person_mesh(rng_.uniform(1.6, 1.92), 0.0), path);
  }
}

void Builder::standing_people() {
  // By the lot edge of a sidewalk, or on a park lawn.
  for (int k = 0; k < cfg_.people_standing; ++k) {
    int i, j;
    random_block(&i, &j);
    double x0, y0, x1, y1;
    block_region(i, j, &x0, &y0, &x1, &y1);
    double x, y;
    if (is_park_[i][j]) {
      x = rng_.uniform(x0 + sw_ + 2.0, x0 + sw_ + 4.5);
      y = rng_.uniform(y0 + sw_ + 8.0, y1 - sw_ - 8.0);
    } else {
      const int side = rng_.uniform_int(0, 3);
      const double u = rng_.uniform(0.15, 0.85), off = 2.5;
      x = side < 2 ? x0 + u * (x1 - x0) : (side == 2 ? x0 + off : x1 - off);
      y = side >= 2 ? y0 + u * (y1 - y0) : (side == 0 ? y0 + off : y1 - off);
    }
    MotionPath path;
    path.rest_pose = rest(x, y, kCurb, rng_.uniform(-kPi, kPi));
    add_object("person", person_mesh(rng_.uniform(1.55, 1.92), 0.0), path);
  }
}

void Builder::cyclists() {
  // Around a block on the sidewalk, 1.1 m inside the curb.
  for (int k = 0; k < cfg_.bicycles_riding; ++k) {
    int i, j;
    random_block(&i, &j);
    MotionPath path;
    path.loop = block_loop(i, j, -1.1, rng_.bernoulli(0.5));
    path.speed_mps = rng_.uniform(3.0, 5.0);
    path.phase_m = rng_.uniform(0.0, 200.0);
    path.z_m = kCurb;
    path.turn_m = 2.0;
    Mesh mesh = bicycle_mesh();
    mesh.append(person_mesh(1.75, 0.32));
    add_object("cyclist", std::move(mesh), path);
  }
}

void Builder::driving_vehicles() {
  // Cars (and some trucks): clockwise around a block in the lane 2 m from the centre line
  // (right-hand traffic); all vehicles of one loop share a speed and are spaced evenly.
  const int n_trucks_driving = cfg_.trucks - cfg_.trucks / 2;
  struct Loop {
    int i, j;
    double speed, next_phase, spacing;
  };
  std::vector<Loop> loops;
  auto vehicle_loop = [&]() -> Loop& {
    if (loops.empty() || rng_.bernoulli(0.5)) {
      int i, j;
      random_block(&i, &j);
      loops.push_back({i, j, rng_.uniform(4.5, 8.0), rng_.uniform(0.0, 50.0), 25.0});
    }
    return loops[rng_.next() % loops.size()];
  };
  for (int k = 0; k < cfg_.cars_driving + n_trucks_driving; ++k) {
    const bool truck = k >= cfg_.cars_driving;
    Loop& lp = vehicle_loop();
    MotionPath path;
    path.loop = block_loop(lp.i, lp.j, hr_ - (truck ? 1.8 : 2.0), true);
    path.speed_mps = lp.speed;
    path.phase_m = lp.next_phase;
    lp.next_phase += lp.spacing + rng_.uniform(0.0, 8.0);
    path.z_m = 0.0;
    path.turn_m = 5.0;
    add_object(truck ? "truck" : "car", truck ? truck_mesh(true) : car_mesh(true), path);
  }
}

/// A curb segment where vehicles park, with the stretches already taken.
struct Builder::ParkingSlot {
  V2 start, dir, normal;
  double length;
  std::vector<std::pair<double, double>> used;
};

std::vector<Builder::ParkingSlot> Builder::parking_slots() const {
  // Along the curbs of street segments (between intersections), centre 0.95 m from the curb.
  std::vector<ParkingSlot> slots;
  for (std::size_t j = 0; j < sy_.size(); ++j) {
    for (std::size_t i = 0; i + 1 < sx_.size(); ++i) {
      for (double side : {-1.0, 1.0}) {
        slots.push_back({{sx_[i] + hr_ + 1.0, sy_[j] + side * (hr_ - 0.95)},
                         {1, 0},
                         {0, side},
                         sx_[i + 1] - sx_[i] - 2 * hr_ - 2.0,
                         {}});
      }
    }
  }
  for (std::size_t i = 0; i < sx_.size(); ++i) {
    for (std::size_t j = 0; j + 1 < sy_.size(); ++j) {
      for (double side : {-1.0, 1.0}) {
        slots.push_back({{sx_[i] + side * (hr_ - 0.95), sy_[j] + hr_ + 1.0},
                         {0, 1},
                         {side, 0},
                         sy_[j + 1] - sy_[j] - 2 * hr_ - 2.0,
                         {}});
      }
    }
  }
  return slots;
}

void Builder::park_vehicle(ParkingSlot& s, double length, const std::string& kind, Mesh mesh) {
  for (int tries = 0; tries < 20; ++tries) {
    const double u = rng_.uniform(0.5 * length, s.length - 0.5 * length);
    bool ok = true;
    for (const auto& used : s.used)
      ok = ok && (u + 0.5 * length + 0.8 < used.first || u - 0.5 * length - 0.8 > used.second);
    if (!ok) continue;
    s.used.emplace_back(u - 0.5 * length, u + 0.5 * length);
    const V2 p = s.start + s.dir * u;
    const double yaw = std::atan2(s.dir.y(), s.dir.x()) + (rng_.bernoulli(0.5) ? 0.0 : kPi);
    MotionPath path;
    path.rest_pose = rest(p.x(), p.y(), 0.0, yaw);
    add_object(kind, std::move(mesh), path);
    return;
  }
}

void Builder::parked_vehicles() {
  // Parked cars along the curbs; the driving lanes stay free. Parked trucks only on the outer
  // side of outer streets, where no loop runs.
  std::vector<ParkingSlot> slots = parking_slots();
  for (int k = 0; k < cfg_.cars_parked && !slots.empty(); ++k) {
    park_vehicle(slots[rng_.next() % slots.size()], 4.8, "car", car_mesh(false));
  }
  std::vector<std::size_t> outer;
  for (std::size_t s = 0; s < slots.size(); ++s) {
    const V2 p = slots[s].start;
    const bool outer_y = (slots[s].dir.x() != 0) &&
                         ((std::abs(p.y() - sy_.front()) < hr_ && slots[s].normal.y() < 0) ||
                          (std::abs(p.y() - sy_.back()) < hr_ && slots[s].normal.y() > 0));
    const bool outer_x = (slots[s].dir.y() != 0) &&
                         ((std::abs(p.x() - sx_.front()) < hr_ && slots[s].normal.x() < 0) ||
                          (std::abs(p.x() - sx_.back()) < hr_ && slots[s].normal.x() > 0));
    if (outer_x || outer_y) outer.push_back(s);
  }
  for (int k = 0; k < cfg_.trucks / 2 && !outer.empty(); ++k) {
    ParkingSlot& s = slots[outer[rng_.next() % outer.size()]];
    // A truck is wider: keep its outer side off the curb (no driving loop runs on this side).
    ParkingSlot shifted = s;
    shifted.start -= 0.3 * s.normal;
    park_vehicle(shifted, 7.8, "truck", truck_mesh(false));
    s.used = shifted.used;
  }
}

}  // namespace

Scene generate_scene(const SceneConfig& config, std::uint64_t seed, const Taxonomy& taxonomy) {
  return Builder(config, seed, taxonomy).build();
}

}  // namespace semfuse::sim
