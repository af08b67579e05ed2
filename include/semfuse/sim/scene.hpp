#pragma once
/// The simulated world: triangle meshes whose every triangle carries a material (taxonomy class,
/// colour and texture for RGB, LiDAR reflectivity, temperature for thermal), static geometry plus
/// rigid objects that move along paths, and the UAV flight through it.

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "semfuse/core/pose.hpp"
#include "semfuse/core/taxonomy.hpp"
#include "semfuse/core/trajectory.hpp"
#include "semfuse/sim/config.hpp"

namespace semfuse::sim {

/// Procedural surface pattern of a material (evaluated at the hit point in object coordinates).
enum class TexturePattern : std::uint8_t {
  kNoise,    ///< two octaves of value noise
  kWindows,  ///< facade with a grid of dark windows
  kTiles,    ///< paving tiles (sidewalks)
  kFoliage,  ///< strong fine noise (tree crowns, hedges)
};

/// Appearance and physics of a surface.
struct Material {
  Label label = 0;                           ///< taxonomy class of the surface
  Eigen::Vector3f albedo{0.5f, 0.5f, 0.5f};  ///< linear RGB in [0, 1]
  TexturePattern pattern = TexturePattern::kNoise;
  float texture_contrast = 0.15f;  ///< relative brightness variation of the pattern
  float texture_scale_m = 0.5f;    ///< feature size of the pattern
  float reflectivity = 0.3f;       ///< LiDAR remission in [0, 1]
  float temperature_c = 18.0f;     ///< thermal: surface temperature
};

/// A triangle mesh with one material index per triangle.
struct Mesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<Eigen::Vector3i> triangles;
  std::vector<std::uint16_t> materials;  ///< per triangle, index into Scene::materials

  [[nodiscard]] std::size_t size() const { return triangles.size(); }
  /// Axis-aligned box: centre, half extents, rotation about z (rad). Bottom face optional.
  void add_box(const Eigen::Vector3f& center, const Eigen::Vector3f& half, float yaw_rad,
               std::uint16_t material, bool bottom = true);
  /// Quad from four corners in counter-clockwise order seen from the front.
  void add_quad(const Eigen::Vector3f& a, const Eigen::Vector3f& b, const Eigen::Vector3f& c,
                const Eigen::Vector3f& d, std::uint16_t material);
  /// Vertical cylinder (closed at the top) from z0 to z1.
  void add_cylinder(const Eigen::Vector3f& base, float radius, float height, int sides,
                    std::uint16_t material);
  /// Cylinder along an arbitrary axis from a to b (closed at both ends).
  void add_tube(const Eigen::Vector3f& a, const Eigen::Vector3f& b, float radius, int sides,
                std::uint16_t material);
  /// Ellipsoid (subdivided octahedron) with per-vertex radial jitter in [1 − jitter, 1 + jitter].
  void add_ellipsoid(const Eigen::Vector3f& center, const Eigen::Vector3f& radii, int subdivisions,
                     float jitter, std::uint64_t seed, std::uint16_t material);
  /// Appends another mesh.
  void append(const Mesh& other);
};

/// How an object moves: at rest, or at constant speed around a closed polygon (heading = travel
/// direction, yaw interpolated over `turn_m` at each corner so turns are smooth).
struct MotionPath {
  std::vector<Eigen::Vector2d> loop;  ///< closed polygon (≥ 3 corners); empty = at rest
  double speed_mps = 0.0;
  double phase_m = 0.0;  ///< arc length at t = 0
  double z_m = 0.0;      ///< height of the object origin
  double turn_m = 2.0;   ///< arc length over which the heading turns at a corner
  Pose rest_pose;        ///< pose when `loop` is empty
  double bob_m = 0.0;    ///< vertical bobbing amplitude (walkers)

  /// T_W_O at time t (seconds since the sequence start).
  [[nodiscard]] Pose pose_at(double t_s) const;
  [[nodiscard]] bool moving() const { return !loop.empty() && speed_mps > 0.0; }
};

/// A rigid object (person, vehicle, bicycle+rider): a mesh in its own frame O (x forward, z up,
/// origin on the ground) and how it moves.
struct SceneObject {
  std::uint32_t instance_id = 0;  ///< stable id (≥ 1), written into GT boxes
  std::string kind;               ///< "person", "car", "truck", "bicycle", "cyclist"
  Mesh mesh;
  MotionPath path;
};

/// Street grid: centre lines of the streets along x (at y = street_y[j]) and along y.
struct StreetLayout {
  std::vector<double> street_x;  ///< x of the streets running along y
  std::vector<double> street_y;  ///< y of the streets running along x
  double half_road_m = 5.0;
  double half_street_m = 8.0;  ///< road + sidewalk
};

/// The whole world. Label of a static triangle: materials[static_mesh.materials[prim]].label.
struct Scene {
  std::vector<Material> materials;
  Mesh static_mesh;
  std::vector<SceneObject> objects;
  StreetLayout streets;
  Eigen::Vector3f sun_direction_W{0.f, 0.f, 1.f};  ///< unit vector towards the sun
  float daylight = 1.f;
  float sky_temperature_c = -25.f;
  float ambient_temperature_c = 18.f;
  Label sky_label = 0;        ///< label of rays that hit nothing
  Label unlabeled_label = 0;  ///< label for "no information"
};

/// Generates the town for `seed`. Labels come from `taxonomy` by name (building, road, sidewalk,
/// terrain, vegetation, sky, person, bicycle, car, truck, barrier, pole, traffic-sign, object,
/// unlabeled); InputError lists the missing names when the taxonomy lacks one.
[[nodiscard]] Scene generate_scene(const SceneConfig& config, std::uint64_t seed,
                                   const Taxonomy& taxonomy);

/// Generates the UAV flight along the scene's streets: GT poses T_W_B at config.pose_rate_hz from
/// start − 0.5 s to start + seconds + 0.5 s (so every sensor time has poses on both sides).
[[nodiscard]] Trajectory generate_uav_trajectory(const Scene& scene,
                                                 const UavTrajectoryConfig& config,
                                                 std::uint64_t seed, Stamp start, double seconds);

}  // namespace semfuse::sim
