// Ray casting against analytic primitives, packets against single rays (the naive reference),
// moving instances, scene generation invariants.

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "semfuse/core/error.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/sim/random.hpp"
#include "semfuse/sim/ray_caster.hpp"
#include "semfuse/sim/scene.hpp"
#include "sim_test_util.hpp"

namespace semfuse::sim {
namespace {

Scene box_scene() {
  Scene s;
  s.materials.push_back({});  // material 0
  Material m1;
  m1.label = 3;
  s.materials.push_back(m1);
  // Unit box centred at (10, 0, 0) (x faces at 9.5 / 10.5), and a ground plane z = -2.
  s.static_mesh.add_box({10.f, 0.f, 0.f}, {0.5f, 0.5f, 0.5f}, 0.f, 1);
  s.static_mesh.add_quad({-50, -50, -2}, {50, -50, -2}, {50, 50, -2}, {-50, 50, -2}, 0);
  // A moving 1 m cube circling a square loop.
  SceneObject o;
  o.instance_id = 1;
  o.kind = "cube";
  o.mesh.add_box({0.f, 0.f, 0.5f}, {0.5f, 0.5f, 0.5f}, 0.f, 1);
  o.path.loop = {{0, 20}, {10, 20}, {10, 30}, {0, 30}};
  o.path.speed_mps = 1.0;
  o.path.z_m = -2.0;
  s.objects.push_back(o);
  return s;
}

TEST(RayCaster, DistancesMatchAnalyticPrimitives) {
  const Scene s = box_scene();
  RayCaster caster(s);
  auto view = caster.make_view();
  // Straight at the box face: 9.5 m.
  RayHit h = view->intersect1({0, 0, 0}, {1, 0, 0});
  ASSERT_TRUE(h.hit);
  EXPECT_NEAR(h.t, 9.5f, 1e-4f);
  EXPECT_EQ(h.object, 0u);
  EXPECT_EQ(caster.material(h.object, h.prim).label, 3);
  EXPECT_NEAR(h.normal_W.x(), -1.f, 1e-5f);
  // Oblique ray to the ground: z = -2 reached at t = 2 / sin(30°) = 4 along a unit direction.
  const float a = static_cast<float>(std::numbers::pi / 6);
  h = view->intersect1({0, 0, 0}, {std::cos(a), 0.f, -std::sin(a)});
  ASSERT_TRUE(h.hit);
  EXPECT_NEAR(h.t, 4.f, 1e-4f);
  EXPECT_NEAR(h.normal_W.z(), 1.f, 1e-5f);
  // Upwards: nothing.
  EXPECT_FALSE(view->intersect1({0, 0, 0}, {0, 0, 1}).hit);
  // A non-unit direction: t is in units of the direction's length (z = 1 camera rays).
  h = view->intersect1({0, 0, 0}, {2, 0, 0});
  ASSERT_TRUE(h.hit);
  EXPECT_NEAR(h.t, 4.75f, 1e-4f);
}

TEST(RayCaster, MovingInstanceFollowsItsPath) {
  const Scene s = box_scene();
  RayCaster caster(s);
  auto view = caster.make_view();
  // At t = 0 the cube is at (0, 20); at t = 5 s at (5, 20) (1 m/s along the first edge).
  for (double t : {0.0, 5.0}) {
    view->set_time(t);
    const float x = static_cast<float>(t);
    const RayHit h = view->intersect1({x, 20.f, 10.f}, {0, 0, -1});
    ASSERT_TRUE(h.hit) << t;
    EXPECT_EQ(h.object, 1u);
    EXPECT_NEAR(h.t, 10.f - (-2.f + 1.f), 1e-4f);  // top face at z = −1
    // Beside the cube's path position the ray reaches the ground instead.
    const RayHit miss = view->intersect1({x + 2.f, 20.f, 10.f}, {0, 0, -1});
    ASSERT_TRUE(miss.hit);
    EXPECT_EQ(miss.object, 0u);
  }
}

TEST(RayCaster, PacketsAgreeWithSingleRaysInTheTown) {
  const Taxonomy tax = io::default_taxonomy();
  const Scene s = generate_scene(SceneConfig{}, 7, tax);
  RayCaster caster(s);
  auto view = caster.make_view();
  view->set_time(3.0);
  Rng rng(5);
  int compared = 0, hits = 0;
  for (int p = 0; p < 200; ++p) {
    RayPacket16 packet;
    Eigen::Vector3f origins[16], dirs[16];
    const Eigen::Vector3f base(static_cast<float>(rng.uniform(0, 150)),
                               static_cast<float>(rng.uniform(0, 150)),
                               static_cast<float>(rng.uniform(4, 15)));
    for (int l = 0; l < 16; ++l) {
      origins[l] = base;
      dirs[l] = Eigen::Vector3f(static_cast<float>(rng.normal()), static_cast<float>(rng.normal()),
                                static_cast<float>(rng.normal()))
                    .normalized();
      if (l == 7) {
        packet.disable(l);
      } else {
        packet.set(l, origins[l], dirs[l], 0.1f, 200.f);
      }
    }
    view->intersect(packet);
    for (int l = 0; l < 16; ++l) {
      if (l == 7) {
        EXPECT_FALSE(packet.hit(l));
        continue;
      }
      const RayHit ref = view->intersect1(origins[l], dirs[l], 0.1f, 200.f);
      ASSERT_EQ(packet.hit(l), ref.hit);
      ++compared;
      if (!ref.hit) continue;
      ++hits;
      EXPECT_NEAR(packet.t(l), ref.t, 1e-3f * std::max(1.f, ref.t));
      EXPECT_EQ(packet.object(l), ref.object);
      EXPECT_EQ(caster.material(packet.object(l), packet.prim(l)).label,
                caster.material(ref.object, ref.prim).label);
    }
  }
  EXPECT_EQ(compared, 200 * 15);
  EXPECT_GT(hits, compared / 3);
}

TEST(SceneGeneration, SameSeedSameTownAndAllClassesPresent) {
  const Taxonomy tax = io::default_taxonomy();
  const Scene a = generate_scene(SceneConfig{}, 11, tax),
              b = generate_scene(SceneConfig{}, 11, tax);
  const Scene c = generate_scene(SceneConfig{}, 12, tax);
  ASSERT_EQ(a.static_mesh.vertices.size(), b.static_mesh.vertices.size());
  EXPECT_EQ(a.static_mesh.vertices, b.static_mesh.vertices);
  EXPECT_NE(a.static_mesh.vertices.size() == c.static_mesh.vertices.size() &&
                a.static_mesh.vertices == c.static_mesh.vertices,
            true);
  std::vector<bool> seen(tax.size(), false);
  for (const Material& m : a.materials) seen[m.label] = true;
  for (const char* name :
       {"building", "road", "sidewalk", "terrain", "vegetation", "person", "bicycle", "car",
        "truck", "barrier", "pole", "traffic-sign", "object"}) {
    EXPECT_TRUE(seen[tax.index_of(name)]) << name;
  }
  int moving = 0;
  for (const SceneObject& o : a.objects) moving += o.path.moving();
  EXPECT_GT(moving, 10);
}

TEST(SceneGeneration, TaxonomyWithoutNeededClassesIsAnInputError) {
  const Taxonomy tiny({{"road", {}, 0.5f, false, false}, {"sky", {}, 0.5f, false, false}}, "tiny");
  try {
    (void)generate_scene(SceneConfig{}, 1, tiny);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("building"), std::string::npos) << e.what();
  }
}

TEST(UavTrajectory, StaysInAltitudeBandAndAboveStreets) {
  const Taxonomy tax = io::default_taxonomy();
  const SceneConfig sc;
  const Scene s = generate_scene(sc, 3, tax);
  const UavTrajectoryConfig tc;
  const Stamp start = 1'000'000'000'000;
  const Trajectory traj = generate_uav_trajectory(s, tc, 3, start, 30.0);
  ASSERT_TRUE(traj.covers(start - 400'000'000));
  ASSERT_TRUE(traj.covers(start + 30'400'000'000));
  double path = 0, max_tilt = 0;
  for (std::size_t i = 0; i < traj.size(); ++i) {
    const Pose& T = traj.poses()[i].T_W_B;
    const Eigen::Vector3d p = T.translation();
    EXPECT_GE(p.z(), tc.altitude_min_m - 1e-6);
    EXPECT_LE(p.z(), tc.altitude_max_m + 1e-6);
    // Within a street corridor: near some street centre line in x or y.
    double d = 1e9;
    for (double x : s.streets.street_x) d = std::min(d, std::abs(p.x() - x));
    for (double y : s.streets.street_y) d = std::min(d, std::abs(p.y() - y));
    EXPECT_LT(d, s.streets.half_road_m) << "pose " << i;
    const Eigen::Vector3d z_B = T.rotation() * Eigen::Vector3d::UnitZ();
    max_tilt = std::max(max_tilt, std::acos(std::clamp(z_B.z(), -1.0, 1.0)));
    if (i > 0) path += (p - traj.poses()[i - 1].T_W_B.translation()).norm();
  }
  EXPECT_GT(path, tc.speed_min_mps * 30.0);         // it flies
  EXPECT_LT(path, tc.speed_max_mps * 31.0 + 10.0);  // not faster than allowed
  EXPECT_GT(max_tilt, 0.005);                       // accelerations tilt the platform
  EXPECT_LT(max_tilt, 0.5);                         // … like a multicopter, not a stunt plane
}

}  // namespace
}  // namespace semfuse::sim
