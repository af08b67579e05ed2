#pragma once
/// Ray casting over the scene with Intel Embree 3. The static triangles live in one scene that is
/// instanced once into a top-level scene together with one instance per moving object, so moving
/// objects cost a transform update (≈ µs) instead of a BVH rebuild. Each RayCaster::View owns its
/// own top-level scene (its own object poses): one view per thread, any number of views.

#include <embree3/rtcore.h>

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

#include "semfuse/sim/scene.hpp"

namespace semfuse::sim {

/// A packet of 16 rays with their hits, in Embree's layout (64-byte aligned).
struct alignas(64) RayPacket16 {
  RTCRayHit16 rayhit;
  alignas(64) int valid[16];  ///< -1 = active lane, 0 = inactive

  /// Sets lane i's ray and marks it active.
  void set(int i, const Eigen::Vector3f& origin, const Eigen::Vector3f& direction, float tnear,
           float tfar);
  /// Marks lane i inactive.
  void disable(int i) { valid[i] = 0; }
  [[nodiscard]] bool hit(int i) const {
    return valid[i] != 0 && rayhit.hit.geomID[i] != RTC_INVALID_GEOMETRY_ID;
  }
  /// Distance along the ray (in units of the direction's length) of lane i's hit.
  [[nodiscard]] float t(int i) const { return rayhit.ray.tfar[i]; }
  /// 0 for static geometry, k ≥ 1 for Scene::objects[k − 1] (valid when hit(i)).
  [[nodiscard]] std::uint32_t object(int i) const { return rayhit.hit.instID[0][i]; }
  [[nodiscard]] std::uint32_t prim(int i) const { return rayhit.hit.primID[i]; }
  /// Unnormalised geometric normal in the object's frame.
  [[nodiscard]] Eigen::Vector3f normal_object(int i) const {
    return {rayhit.hit.Ng_x[i], rayhit.hit.Ng_y[i], rayhit.hit.Ng_z[i]};
  }
};

/// Result of a single-ray query (tests, simple tools).
struct RayHit {
  bool hit = false;
  float t = 0.f;
  std::uint32_t object = 0;  ///< 0 static, k ≥ 1 Scene::objects[k − 1]
  std::uint32_t prim = 0;
  Eigen::Vector3f normal_W = Eigen::Vector3f::Zero();  ///< unit, facing the ray origin
};

/// Embree scenes for one Scene. Thread-safe to create views from; views are used by one thread.
class RayCaster {
 public:
  /// Builds the BVHs. `build_threads` limits Embree's builder threads (0 = Embree's default).
  explicit RayCaster(const Scene& scene, int build_threads = 0);
  ~RayCaster();
  RayCaster(const RayCaster&) = delete;
  RayCaster& operator=(const RayCaster&) = delete;

  /// A top-level scene with its own object poses (set_time) and ray queries on it.
  class View {
   public:
    ~View();
    View(const View&) = delete;
    View& operator=(const View&) = delete;
    /// Moves every moving object to its pose at t_s (seconds since the sequence start) and
    /// commits the top-level scene. Cheap; no-op when t_s did not change.
    void set_time(double t_s);
    [[nodiscard]] double time() const { return time_s_; }
    /// Intersects the active lanes of a packet (COHERENT context: neighbouring pixels/beams).
    void intersect(RayPacket16& packet) const;
    /// Single ray (for tests and tools; 4–5× slower per ray than packets).
    [[nodiscard]] RayHit intersect1(const Eigen::Vector3f& origin, const Eigen::Vector3f& direction,
                                    float tnear = 0.f, float tfar = 1e30f) const;
    /// Rotation of object k (0 = static → identity) at the current time, object → world.
    [[nodiscard]] const Eigen::Matrix3f& rotation(std::uint32_t k) const { return rotation_[k]; }
    [[nodiscard]] const Eigen::Vector3f& translation(std::uint32_t k) const {
      return translation_[k];
    }
    /// Unit world normal of lane i's hit, facing against the ray direction d.
    [[nodiscard]] Eigen::Vector3f normal_world(const RayPacket16& p, int i,
                                               const Eigen::Vector3f& d) const {
      const std::uint32_t k = p.object(i);
      Eigen::Vector3f n = p.normal_object(i);
      if (k != 0) n = rotation_[k] * n;
      const float len2 = n.squaredNorm();
      n *= len2 > 0 ? 1.f / std::sqrt(len2) : 0.f;
      return n.dot(d) > 0 ? Eigen::Vector3f(-n) : n;
    }

   private:
    friend class RayCaster;
    explicit View(const RayCaster& caster);
    const RayCaster& caster_;
    RTCScene top_ = nullptr;
    std::vector<RTCGeometry> instances_;  // index k: static (0) or object k − 1
    std::vector<Eigen::Matrix3f> rotation_;
    std::vector<Eigen::Vector3f> translation_;
    double time_s_ = -1e300;
  };

  /// A new view at time 0.
  [[nodiscard]] std::unique_ptr<View> make_view() const;

  [[nodiscard]] const Scene& scene() const { return scene_; }
  /// Material of triangle `prim` of object k (0 = static mesh).
  [[nodiscard]] const Material& material(std::uint32_t k, std::uint32_t prim) const {
    const Mesh& m = k == 0 ? scene_.static_mesh : scene_.objects[k - 1].mesh;
    return scene_.materials[m.materials[prim]];
  }
  /// Index into Scene::materials of triangle `prim` of object k.
  [[nodiscard]] std::uint16_t material_index(std::uint32_t k, std::uint32_t prim) const {
    const Mesh& m = k == 0 ? scene_.static_mesh : scene_.objects[k - 1].mesh;
    return m.materials[prim];
  }
  /// Total number of triangles (static + objects).
  [[nodiscard]] std::size_t triangle_count() const;

 private:
  const Scene& scene_;
  RTCDevice device_ = nullptr;
  RTCScene static_scene_ = nullptr;
  std::vector<RTCScene> object_scenes_;
};

}  // namespace semfuse::sim
