// Fuzz target: the binary map file (map::SemanticMap::load). The harness repairs the size field,
// the taxonomy fingerprint and the checksum so that mutations reach the field checks; a map
// that loads must then answer queries, export, take a new scan and save without failing.
#include <cstring>
#include <sstream>
#include <string>

#include "fuzz_support.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/map/detail/map_file_format.hpp"
#include "semfuse/map/semantic_map.hpp"

namespace {

using namespace semfuse;

/// Uses a loaded map the way `semfuse map` and the runtime do.
void exercise(map::SemanticMap& m) {
  for (const map::Horizon h : {map::Horizon::infinite, map::Horizon::window}) {
    if (!m.has_horizon(h)) continue;
    const SemanticCloud c = m.extract(h);
    if (c.labels.size() != c.size()) __builtin_trap();
    (void)m.voxel_at(Eigen::Vector3f(0.1f, 0.2f, 0.3f), h);
    if (c.size() > 0) (void)m.voxel_at(c.points.point(0), h);
  }
  PointCloud pts;
  pts.push_back(0.3f, 0.3f, 0.3f);
  pts.push_back(5.f, -2.f, 1.f);
  ClassProbabilities p(2, m.num_classes(), 1.f / static_cast<float>(m.num_classes()));
  (void)m.integrate(pts, p, 999, Stamp{1} << 40);
  std::ostringstream out;
  m.save(out, 1);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::uint64_t fingerprint = io::default_taxonomy().fingerprint();
  std::string bytes(fuzz::as_bytes(data, size));
  if (bytes.size() >= map::detail::kMapHeaderBytes + 8) {
    const std::uint64_t total = bytes.size();
    std::memcpy(bytes.data() + map::detail::kMapSizeOffset, &total, 8);
    std::memcpy(bytes.data() + map::detail::kMapFingerprintOffset, &fingerprint, 8);
    const std::uint64_t sum = map::detail::map_file_checksum(bytes.data(), bytes.size() - 8);
    std::memcpy(bytes.data() + bytes.size() - 8, &sum, 8);
  }
  fuzz::expect_only_input_errors([&] {
    map::SemanticMap m(map::MapConfig{}, 15);
    std::istringstream in(bytes);
    m.load(in, fingerprint, "fuzz.semfuse-map");
    exercise(m);
  });
  return 0;
}
