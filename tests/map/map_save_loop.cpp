// Helper of the kill -9 test (tests/apps/kill9_test.sh): grows a semantic map scan by scan and,
// after every scan, saves it over the same file the way `semfuse run` does (io::write_file_atomic:
// temporary file, flush, fsync, rename). Prints "saved N" once the file with N scans is in place,
// so a test that kills this process at a random point knows which map must at least be on disk.
// Usage: map_save_loop OUT.semfuse-map SCANS

#include <cstdio>
#include <cstdlib>
#include <random>

#include "semfuse/io/atomic_file.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/map/semantic_map.hpp"

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: map_save_loop OUT.semfuse-map SCANS\n");
    return 2;
  }
  using namespace semfuse;
  const Taxonomy tax = io::default_taxonomy();
  map::SemanticMap m(map::MapConfig{}, tax.size());
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> xy(-40.f, 40.f), z(0.f, 6.f), p(0.01f, 1.f);
  constexpr std::size_t kPoints = 20000;  // ≈ 0.4 MB more map a scan: saves take a while
  for (int s = 1; s <= std::atoi(argv[2]); ++s) {
    PointCloud points;
    ClassProbabilities probs(kPoints, tax.size());
    for (std::size_t i = 0; i < kPoints; ++i) {
      points.x.push_back(xy(rng) + 80.f * static_cast<float>(s));
      points.y.push_back(xy(rng));
      points.z.push_back(z(rng));
      for (std::size_t k = 0; k < tax.size(); ++k) probs.row(i)[k] = p(rng);
      normalize(probs.row(i), tax.size());
    }
    (void)m.integrate(points, probs, static_cast<std::uint64_t>(s), s * 100'000'000LL);
    io::write_file_atomic(argv[1], [&](std::ostream& out) { m.save(out, tax.fingerprint()); });
    std::printf("saved %d\n", s);
    std::fflush(stdout);
  }
  return 0;
}
