// Mesh building blocks of the procedural scene and the motion of rigid objects.

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>

#include "semfuse/sim/random.hpp"
#include "semfuse/sim/scene.hpp"

namespace semfuse::sim {

namespace {

constexpr float kTwoPi = 2.0f * std::numbers::pi_v<float>;

int add_vertex(Mesh& m, const Eigen::Vector3f& v) {
  m.vertices.push_back(v);
  return static_cast<int>(m.vertices.size()) - 1;
}

void add_triangle(Mesh& m, int a, int b, int c, std::uint16_t material) {
  m.triangles.emplace_back(a, b, c);
  m.materials.push_back(material);
}

}  // namespace

void Mesh::add_quad(const Eigen::Vector3f& a, const Eigen::Vector3f& b, const Eigen::Vector3f& c,
                    const Eigen::Vector3f& d, std::uint16_t material) {
  const int ia = add_vertex(*this, a), ib = add_vertex(*this, b), ic = add_vertex(*this, c),
            id = add_vertex(*this, d);
  add_triangle(*this, ia, ib, ic, material);
  add_triangle(*this, ia, ic, id, material);
}

void Mesh::add_box(const Eigen::Vector3f& center, const Eigen::Vector3f& half, float yaw_rad,
                   std::uint16_t material, bool bottom) {
  const float c = std::cos(yaw_rad), s = std::sin(yaw_rad);
  auto corner = [&](float sx, float sy, float sz) {
    const float x = sx * half.x(), y = sy * half.y();
    return Eigen::Vector3f(center.x() + c * x - s * y, center.y() + s * x + c * y,
                           center.z() + sz * half.z());
  };
  const int base = static_cast<int>(vertices.size());
  for (int i = 0; i < 8; ++i) {
    vertices.push_back(corner((i & 1) ? 1.f : -1.f, (i & 2) ? 1.f : -1.f, (i & 4) ? 1.f : -1.f));
  }
  auto quad = [&](int a, int b, int cc, int d) {
    add_triangle(*this, base + a, base + b, base + cc, material);
    add_triangle(*this, base + a, base + cc, base + d, material);
  };
  quad(4, 5, 7, 6);              // top
  if (bottom) quad(0, 2, 3, 1);  // bottom
  quad(0, 1, 5, 4);              // -y
  quad(2, 6, 7, 3);              // +y
  quad(0, 4, 6, 2);              // -x
  quad(1, 3, 7, 5);              // +x
}

void Mesh::add_cylinder(const Eigen::Vector3f& base, float radius, float height, int sides,
                        std::uint16_t material) {
  const int b0 = static_cast<int>(vertices.size());
  for (int i = 0; i < sides; ++i) {
    const float a = kTwoPi * static_cast<float>(i) / static_cast<float>(sides);
    const Eigen::Vector3f r(radius * std::cos(a), radius * std::sin(a), 0.f);
    vertices.push_back(base + r);
    vertices.push_back(base + r + Eigen::Vector3f(0.f, 0.f, height));
  }
  const int top = add_vertex(*this, base + Eigen::Vector3f(0.f, 0.f, height));
  for (int i = 0; i < sides; ++i) {
    const int j = (i + 1) % sides;
    add_triangle(*this, b0 + 2 * i, b0 + 2 * j, b0 + 2 * j + 1, material);
    add_triangle(*this, b0 + 2 * i, b0 + 2 * j + 1, b0 + 2 * i + 1, material);
    add_triangle(*this, b0 + 2 * i + 1, b0 + 2 * j + 1, top, material);
  }
}

void Mesh::add_tube(const Eigen::Vector3f& a, const Eigen::Vector3f& b, float radius, int sides,
                    std::uint16_t material) {
  const Eigen::Vector3f axis = (b - a).normalized();
  const Eigen::Vector3f helper =
      std::abs(axis.z()) < 0.9f ? Eigen::Vector3f::UnitZ() : Eigen::Vector3f::UnitX();
  const Eigen::Vector3f u = axis.cross(helper).normalized();
  const Eigen::Vector3f v = axis.cross(u);
  const int b0 = static_cast<int>(vertices.size());
  for (int i = 0; i < sides; ++i) {
    const float ang = kTwoPi * static_cast<float>(i) / static_cast<float>(sides);
    const Eigen::Vector3f r = radius * (std::cos(ang) * u + std::sin(ang) * v);
    vertices.push_back(a + r);
    vertices.push_back(b + r);
  }
  const int ca = add_vertex(*this, a), cb = add_vertex(*this, b);
  for (int i = 0; i < sides; ++i) {
    const int j = (i + 1) % sides;
    add_triangle(*this, b0 + 2 * i, b0 + 2 * j, b0 + 2 * j + 1, material);
    add_triangle(*this, b0 + 2 * i, b0 + 2 * j + 1, b0 + 2 * i + 1, material);
    add_triangle(*this, b0 + 2 * i, ca, b0 + 2 * j, material);
    add_triangle(*this, b0 + 2 * i + 1, b0 + 2 * j + 1, cb, material);
  }
}

void Mesh::add_ellipsoid(const Eigen::Vector3f& center, const Eigen::Vector3f& radii,
                         int subdivisions, float jitter, std::uint64_t seed,
                         std::uint16_t material) {
  // Subdivided octahedron on the unit sphere; the jitter of a vertex is a hash of its quantised
  // direction, so vertices shared by neighbouring faces get the same offset (no cracks).
  struct Tri {
    Eigen::Vector3f a, b, c;
  };
  std::vector<Tri> tris;
  const Eigen::Vector3f px(1, 0, 0), nx(-1, 0, 0), py(0, 1, 0), ny(0, -1, 0), pz(0, 0, 1),
      nz(0, 0, -1);
  tris = {{px, py, pz}, {py, nx, pz}, {nx, ny, pz}, {ny, px, pz},
          {py, px, nz}, {nx, py, nz}, {ny, nx, nz}, {px, ny, nz}};
  for (int s = 0; s < subdivisions; ++s) {
    std::vector<Tri> next;
    next.reserve(tris.size() * 4);
    for (const Tri& t : tris) {
      const Eigen::Vector3f ab = (t.a + t.b).normalized(), bc = (t.b + t.c).normalized(),
                            ca = (t.c + t.a).normalized();
      next.push_back({t.a, ab, ca});
      next.push_back({ab, t.b, bc});
      next.push_back({ca, bc, t.c});
      next.push_back({ab, bc, ca});
    }
    tris.swap(next);
  }
  auto place = [&](const Eigen::Vector3f& d) {
    const auto q = [](float f) {
      return static_cast<std::uint64_t>(std::lround(f * 4096.f) + 8192);
    };
    const float j =
        1.f + jitter * (2.f * unit_float(hash3(seed, q(d.x()) * 16384 + q(d.y()), q(d.z()))) - 1.f);
    return Eigen::Vector3f(center + j * d.cwiseProduct(radii));
  };
  for (const Tri& t : tris) {
    const int a = add_vertex(*this, place(t.a)), b = add_vertex(*this, place(t.b)),
              c = add_vertex(*this, place(t.c));
    add_triangle(*this, a, b, c, material);
  }
}

void Mesh::append(const Mesh& other) {
  const int base = static_cast<int>(vertices.size());
  vertices.insert(vertices.end(), other.vertices.begin(), other.vertices.end());
  for (const Eigen::Vector3i& t : other.triangles) {
    triangles.emplace_back(t.x() + base, t.y() + base, t.z() + base);
  }
  materials.insert(materials.end(), other.materials.begin(), other.materials.end());
}

Pose MotionPath::pose_at(double t_s) const {
  if (loop.size() < 3 || speed_mps <= 0.0) return rest_pose;
  const std::size_t n = loop.size();
  double perimeter = 0.0;
  for (std::size_t i = 0; i < n; ++i) perimeter += (loop[(i + 1) % n] - loop[i]).norm();
  double s = std::fmod(phase_m + speed_mps * t_s, perimeter);
  if (s < 0) s += perimeter;
  const double arc = s;
  std::size_t seg = 0;
  double len = (loop[1] - loop[0]).norm();
  while (s > len && seg + 1 < n) {
    s -= len;
    ++seg;
    len = (loop[(seg + 1) % n] - loop[seg]).norm();
  }
  const Eigen::Vector2d a = loop[seg], b = loop[(seg + 1) % n];
  const Eigen::Vector2d d = (b - a) / std::max(len, 1e-9);
  const Eigen::Vector2d p = a + d * std::min(s, len);
  auto heading = [&](std::size_t k) {
    const Eigen::Vector2d v = loop[(k + 1) % n] - loop[k];
    return std::atan2(v.y(), v.x());
  };
  const auto wrap = [](double x) { return std::remainder(x, 2.0 * std::numbers::pi); };
  double yaw = heading(seg);
  const double half_turn = 0.5 * turn_m;
  if (len - s < half_turn) {  // approaching the next corner: start turning
    const double f = 0.5 * (1.0 - (len - s) / half_turn);
    yaw += f * wrap(heading((seg + 1) % n) - yaw);
  } else if (s < half_turn) {  // just after a corner: finish turning
    const double f = 0.5 * (1.0 - s / half_turn);
    yaw += f * wrap(heading((seg + n - 1) % n) - yaw);
  }
  double z = z_m;
  if (bob_m > 0.0) z += bob_m * std::abs(std::sin(arc * std::numbers::pi / 0.75));
  return Pose(Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ())),
              Eigen::Vector3d(p.x(), p.y(), z));
}

}  // namespace semfuse::sim
