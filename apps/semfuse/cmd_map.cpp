// `semfuse map info|export|query FILE.semfuse-map`: read a saved semantic map (written by
// `semfuse run` / `semfuse demo` as map.semfuse-map): summary, export to PLY, class
// probabilities at a point. A damaged file is an error of one line naming it (exit 1).

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <numeric>

#include "commands.hpp"
#include "semfuse/io/ply.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/map/semantic_map.hpp"

namespace semfuse::app {
namespace fs = std::filesystem;

namespace {

struct MapOptions {
  std::string file;
  std::string taxonomy_file;  // "" = built-in
  std::string horizon;        // "" = infinite when kept, else window
  std::string out;            // export: PLY path
  bool probabilities = false;
  std::string at;  // query: "x,y,z"
};

struct LoadedMap {
  Taxonomy taxonomy;
  map::SemanticMap map;
};

/// Loads and validates the map file against the taxonomy (fingerprint and class count).
LoadedMap load_map(const MapOptions& o) {
  Taxonomy tax =
      o.taxonomy_file.empty() ? io::default_taxonomy() : io::load_taxonomy(o.taxonomy_file);
  map::SemanticMap m(map::MapConfig{}, tax.size());
  std::ifstream in(o.file, std::ios::binary);
  m.load(in, tax.fingerprint(), o.file);
  ensure<InputError>(m.num_classes() == tax.size(),
                     "map file '{}': malformed ({} classes, taxonomy '{}' has {})", o.file,
                     m.num_classes(), tax.name(), tax.size());
  return {std::move(tax), std::move(m)};
}

const char* mode_name(map::HorizonMode m) {
  switch (m) {
    case map::HorizonMode::infinite:
      return "infinite";
    case map::HorizonMode::window:
      return "window";
    case map::HorizonMode::both:
      return "both";
  }
  return "?";
}

map::Horizon pick_horizon(const map::SemanticMap& m, const MapOptions& o) {
  const std::string& name = o.horizon;
  if (name.empty()) {
    return m.has_horizon(map::Horizon::infinite) ? map::Horizon::infinite : map::Horizon::window;
  }
  if (name != "infinite" && name != "window") {
    throw UsageError(fmt::format("--horizon '{}': expected infinite or window", name));
  }
  const map::Horizon h = name == "infinite" ? map::Horizon::infinite : map::Horizon::window;
  if (!m.has_horizon(h)) {
    throw UsageError(fmt::format("--horizon {}: the map in '{}' (mode {}) does not keep it", name,
                                 o.file, mode_name(m.config().mode)));
  }
  return h;
}

/// Voxels, bounds and arg-max histogram of the voxels that are non-empty for h.
struct MapSummary {
  std::size_t voxels = 0;
  std::array<std::int64_t, 3> lo{}, hi{};  // voxel index bounds (inclusive)
  std::vector<std::size_t> per_class;
};

MapSummary summarise(const map::SemanticMap& m, map::Horizon h) {
  MapSummary s;
  s.per_class.assign(m.num_classes(), 0);
  s.lo.fill(std::numeric_limits<std::int64_t>::max());
  s.hi.fill(std::numeric_limits<std::int64_t>::min());
  m.for_each(h, [&](const map::VoxelView& v) {
    ++s.voxels;
    ++s.per_class[v.label];
    for (int a = 0; a < 3; ++a) {
      s.lo[a] = std::min<std::int64_t>(s.lo[a], v.index[a]);
      s.hi[a] = std::max<std::int64_t>(s.hi[a], v.index[a]);
    }
  });
  return s;
}

void run_info(const MapOptions& o) {
  const LoadedMap lm = load_map(o);
  const map::SemanticMap& m = lm.map;
  const map::MapConfig& c = m.config();
  const map::Horizon h = pick_horizon(m, o);
  const MapSummary s = summarise(m, h);
  std::error_code ec;
  fmt::print("map file      {} ({} bytes)\n", o.file, fs::file_size(o.file, ec));
  fmt::print("taxonomy      {} ({} classes)\n", lm.taxonomy.name(), m.num_classes());
  fmt::print("resolution    {} m voxels\n", c.voxel_size_m);
  fmt::print("horizon mode  {}", mode_name(c.mode));
  if (c.mode != map::HorizonMode::infinite) {
    fmt::print(" (window {} scans{}, outside: {})", c.window_scans,
               c.window_seconds > 0 ? fmt::format(" or {} s", c.window_seconds) : "",
               c.outside_horizon == map::OutsideHorizon::free ? "free" : "report_empty");
  }
  fmt::print("{}\n", c.clamp ? fmt::format(", clamped at p >= {}", c.clamp_min_probability) : "");
  fmt::print("scans         {}\n", m.scans_integrated());
  fmt::print("voxels        {} stored, {} non-empty for the {} horizon\n", m.size(), s.voxels,
             h == map::Horizon::infinite ? "infinite" : "window");
  if (s.voxels > 0) {
    const double vs = c.voxel_size_m;
    fmt::print("bounds (m)    x [{:.2f}, {:.2f}]  y [{:.2f}, {:.2f}]  z [{:.2f}, {:.2f}]\n",
               s.lo[0] * vs, (s.hi[0] + 1) * vs, s.lo[1] * vs, (s.hi[1] + 1) * vs, s.lo[2] * vs,
               (s.hi[2] + 1) * vs);
  }
  fmt::print("classes (arg-max per voxel):\n");
  for (std::size_t k = 0; k < s.per_class.size(); ++k) {
    if (s.per_class[k] == 0) continue;
    fmt::print("  {:>3} {:<16} {:>10} {:>6.2f} %\n", k, lm.taxonomy[k].name, s.per_class[k],
               100.0 * static_cast<double>(s.per_class[k]) / static_cast<double>(s.voxels));
  }
}

void run_export(const MapOptions& o) {
  const LoadedMap lm = load_map(o);
  const map::Horizon h = pick_horizon(lm.map, o);
  const SemanticCloud cloud = lm.map.extract(h);
  io::SemanticPlyOptions po;
  po.with_probabilities = o.probabilities;
  io::write_semantic_ply(o.out, cloud, lm.taxonomy, po);  // atomic (io::write_file_atomic)
  fmt::print("wrote {} ({} voxels, {} horizon)\n", o.out, cloud.size(),
             h == map::Horizon::infinite ? "infinite" : "window");
}

Eigen::Vector3f parse_point(const std::string& text) {
  Eigen::Vector3f p;
  std::size_t start = 0;
  for (int a = 0; a < 3; ++a) {
    const std::size_t comma = a < 2 ? text.find(',', start) : text.size();
    if (comma == std::string::npos) break;
    const std::string part = text.substr(start, comma - start);
    float v = 0;
    const auto r = std::from_chars(part.data(), part.data() + part.size(), v);
    if (r.ec != std::errc() || r.ptr != part.data() + part.size() || !std::isfinite(v)) break;
    p[a] = v;
    start = comma + 1;
    if (a == 2) return p;
  }
  throw UsageError(fmt::format("--at '{}': expected three finite numbers x,y,z (metres)", text));
}

void run_query(const MapOptions& o) {
  const Eigen::Vector3f p = parse_point(o.at);
  const LoadedMap lm = load_map(o);
  const map::Horizon h = pick_horizon(lm.map, o);
  const auto v = lm.map.voxel_at(p, h);
  if (!v) {
    fmt::print("({}, {}, {}): no voxel with observations for the {} horizon\n", p.x(), p.y(), p.z(),
               h == map::Horizon::infinite ? "infinite" : "window");
    return;
  }
  fmt::print("({}, {}, {}): voxel [{}, {}, {}], {} points{}, class {} ({}), entropy {:.3f} nats\n",
             p.x(), p.y(), p.z(), v->index.x(), v->index.y(), v->index.z(), v->count,
             h == map::Horizon::window ? fmt::format(", {} scans in window", v->window_size) : "",
             v->label, lm.taxonomy[v->label].name, v->entropy);
  std::vector<std::size_t> order(v->probabilities.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return v->probabilities[a] > v->probabilities[b];
  });
  for (const std::size_t k : order) {
    fmt::print("  {:<16} {:.6f}\n", lm.taxonomy[k].name, v->probabilities[k]);
  }
}

CLI::App* add_file_options(CLI::App* sub, MapOptions& o) {
  sub->add_option("file", o.file, "Map file (map.semfuse-map)")->required();
  sub->add_option("--taxonomy", o.taxonomy_file,
                  "Taxonomy YAML the map was made with (default: built-in uav15)")
      ->check(CLI::ExistingFile);
  sub->add_option("--horizon", o.horizon,
                  "infinite or window (default: infinite when the map keeps it)");
  return sub;
}

}  // namespace

void add_map_command(CLI::App& app) {
  auto opt = std::make_shared<MapOptions>();
  CLI::App* cmd =
      app.add_subcommand("map", "Inspect a saved semantic map: info, export to PLY, query a point");
  cmd->require_subcommand(1);
  CLI::App* info = add_file_options(
      cmd->add_subcommand("info", "Voxel count, bounds, resolution, horizons, class histogram"),
      *opt);
  info->callback([opt] { run_info(*opt); });
  CLI::App* exp = add_file_options(
      cmd->add_subcommand("export", "Write the map's voxels as a labelled PLY (atomically)"), *opt);
  exp->add_option("--out", opt->out, "Output PLY file")->required();
  exp->add_flag("--probabilities", opt->probabilities, "Add one prob_<class> property per class");
  exp->callback([opt] { run_export(*opt); });
  CLI::App* query = add_file_options(
      cmd->add_subcommand("query", "Class and class probabilities of the voxel at a point"), *opt);
  query->add_option("--at", opt->at, "Point x,y,z in the map frame (metres)")->required();
  query->callback([opt] { run_query(*opt); });
}

}  // namespace semfuse::app
