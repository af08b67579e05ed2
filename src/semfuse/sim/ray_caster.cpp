#include "semfuse/sim/ray_caster.hpp"

#include <fmt/format.h>

#include <Eigen/Geometry>
#include <cstring>
#include <limits>
#include <string>

#include "semfuse/core/error.hpp"

namespace semfuse::sim {

namespace {

RTCScene build_mesh_scene(RTCDevice device, const Mesh& mesh, RTCBuildQuality quality) {
  RTCScene scene = rtcNewScene(device);
  rtcSetSceneBuildQuality(scene, quality);
  if (!mesh.triangles.empty()) {
    RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    rtcSetGeometryBuildQuality(g, quality);
    // Embree reads vertices with 16-byte loads: one spare vertex at the end keeps them in bounds.
    auto* v =
        static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                    3 * sizeof(float), mesh.vertices.size() + 1));
    for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
      v[3 * i] = mesh.vertices[i].x();
      v[3 * i + 1] = mesh.vertices[i].y();
      v[3 * i + 2] = mesh.vertices[i].z();
    }
    v[3 * mesh.vertices.size()] = v[3 * mesh.vertices.size() + 1] =
        v[3 * mesh.vertices.size() + 2] = 0.f;
    auto* idx = static_cast<unsigned*>(
        rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned),
                                mesh.triangles.size()));
    for (std::size_t i = 0; i < mesh.triangles.size(); ++i) {
      idx[3 * i] = static_cast<unsigned>(mesh.triangles[i].x());
      idx[3 * i + 1] = static_cast<unsigned>(mesh.triangles[i].y());
      idx[3 * i + 2] = static_cast<unsigned>(mesh.triangles[i].z());
    }
    rtcCommitGeometry(g);
    rtcAttachGeometry(scene, g);  // geomID 0
    rtcReleaseGeometry(g);
  }
  rtcCommitScene(scene);
  return scene;
}

void set_transform(RTCGeometry g, const Eigen::Matrix3f& R, const Eigen::Vector3f& t) {
  float xfm[12];  // column-major 3×4
  for (int c = 0; c < 3; ++c) {
    for (int r = 0; r < 3; ++r) xfm[3 * c + r] = R(r, c);
  }
  xfm[9] = t.x();
  xfm[10] = t.y();
  xfm[11] = t.z();
  rtcSetGeometryTransform(g, 0, RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR, xfm);
  rtcCommitGeometry(g);
}

}  // namespace

void RayPacket16::set(int i, const Eigen::Vector3f& origin, const Eigen::Vector3f& direction,
                      float tnear, float tfar) {
  valid[i] = -1;
  RTCRay16& r = rayhit.ray;
  r.org_x[i] = origin.x();
  r.org_y[i] = origin.y();
  r.org_z[i] = origin.z();
  r.dir_x[i] = direction.x();
  r.dir_y[i] = direction.y();
  r.dir_z[i] = direction.z();
  r.tnear[i] = tnear;
  r.tfar[i] = tfar;
  r.time[i] = 0.f;
  r.mask[i] = 0xffffffffu;
  r.id[i] = static_cast<unsigned>(i);
  r.flags[i] = 0;
  rayhit.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
  rayhit.hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;
}

RayCaster::RayCaster(const Scene& scene, int build_threads) : scene_(scene) {
  const std::string config = build_threads > 0 ? fmt::format("threads={}", build_threads) : "";
  device_ = rtcNewDevice(config.empty() ? nullptr : config.c_str());
  ensure(device_ != nullptr, "Embree: cannot create a device (error {})",
         static_cast<int>(rtcGetDeviceError(nullptr)));
  static_scene_ = build_mesh_scene(device_, scene.static_mesh, RTC_BUILD_QUALITY_HIGH);
  object_scenes_.reserve(scene.objects.size());
  for (const SceneObject& o : scene.objects) {
    object_scenes_.push_back(build_mesh_scene(device_, o.mesh, RTC_BUILD_QUALITY_HIGH));
  }
  const RTCError err = rtcGetDeviceError(device_);
  ensure(err == RTC_ERROR_NONE, "Embree: building the scene failed (error {})",
         static_cast<int>(err));
}

RayCaster::~RayCaster() {
  for (RTCScene s : object_scenes_) rtcReleaseScene(s);
  if (static_scene_) rtcReleaseScene(static_scene_);
  if (device_) rtcReleaseDevice(device_);
}

std::size_t RayCaster::triangle_count() const {
  std::size_t n = scene_.static_mesh.size();
  for (const SceneObject& o : scene_.objects) n += o.mesh.size();
  return n;
}

std::unique_ptr<RayCaster::View> RayCaster::make_view() const {
  return std::unique_ptr<View>(new View(*this));
}

RayCaster::View::View(const RayCaster& caster) : caster_(caster) {
  top_ = rtcNewScene(caster.device_);
  rtcSetSceneFlags(top_, RTC_SCENE_FLAG_DYNAMIC);
  rtcSetSceneBuildQuality(top_, RTC_BUILD_QUALITY_LOW);
  const std::size_t n = 1 + caster.object_scenes_.size();
  rotation_.assign(n, Eigen::Matrix3f::Identity());
  translation_.assign(n, Eigen::Vector3f::Zero());
  // Attach order gives dense geometry IDs: 0 = static, k = object k − 1 (sparse IDs make commits
  // much slower).
  for (std::size_t k = 0; k < n; ++k) {
    RTCGeometry g = rtcNewGeometry(caster.device_, RTC_GEOMETRY_TYPE_INSTANCE);
    rtcSetGeometryInstancedScene(g, k == 0 ? caster.static_scene_ : caster.object_scenes_[k - 1]);
    rtcSetGeometryTimeStepCount(g, 1);
    set_transform(g, rotation_[k], translation_[k]);
    const unsigned id = rtcAttachGeometry(top_, g);
    ensure(id == k, "Embree: unexpected geometry id {} for instance {}", id, k);
    instances_.push_back(g);
  }
  set_time(0.0);
}

RayCaster::View::~View() {
  for (RTCGeometry g : instances_) rtcReleaseGeometry(g);
  if (top_) rtcReleaseScene(top_);
}

void RayCaster::View::set_time(double t_s) {
  if (t_s == time_s_) return;
  const bool first = time_s_ < -1e299;
  time_s_ = t_s;
  const auto& objects = caster_.scene_.objects;
  for (std::size_t k = 0; k < objects.size(); ++k) {
    if (!first && !objects[k].path.moving()) continue;
    const Pose T_W_O = objects[k].path.pose_at(t_s);
    rotation_[k + 1] = T_W_O.rotation_matrix().cast<float>();
    translation_[k + 1] = T_W_O.translation().cast<float>();
    set_transform(instances_[k + 1], rotation_[k + 1], translation_[k + 1]);
  }
  rtcCommitScene(top_);
}

void RayCaster::View::intersect(RayPacket16& packet) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  rtcIntersect16(packet.valid, top_, &context, &packet.rayhit);
}

RayHit RayCaster::View::intersect1(const Eigen::Vector3f& origin, const Eigen::Vector3f& direction,
                                   float tnear, float tfar) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit rh;
  std::memset(&rh, 0, sizeof(rh));
  rh.ray.org_x = origin.x();
  rh.ray.org_y = origin.y();
  rh.ray.org_z = origin.z();
  rh.ray.dir_x = direction.x();
  rh.ray.dir_y = direction.y();
  rh.ray.dir_z = direction.z();
  rh.ray.tnear = tnear;
  rh.ray.tfar = tfar;
  rh.ray.mask = 0xffffffffu;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(top_, &context, &rh);
  RayHit out;
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return out;
  out.hit = true;
  out.t = rh.ray.tfar;
  out.object = rh.hit.instID[0];
  out.prim = rh.hit.primID;
  Eigen::Vector3f n =
      rotation_[out.object] * Eigen::Vector3f(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z);
  n.normalize();
  if (n.dot(direction) > 0) n = -n;
  out.normal_W = n;
  return out;
}

}  // namespace semfuse::sim
