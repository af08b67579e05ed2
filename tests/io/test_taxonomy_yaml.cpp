#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "semfuse/core/error.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"

namespace semfuse::io {
namespace {

namespace fs = std::filesystem;

// Writes `text` to a file in a fresh temp folder and returns its path.
fs::path write_temp(const std::string& name, const std::string& text) {
  const fs::path dir =
      fs::temp_directory_path() / ("semfuse_test_io_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::ofstream(dir / name) << text;
  return dir / name;
}

// Expects InputError whose message contains every fragment.
template <typename F>
void expect_error(F&& f, std::initializer_list<std::string> fragments) {
  try {
    f();
    FAIL() << "no error";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    for (const auto& frag : fragments) EXPECT_NE(msg.find(frag), std::string::npos) << msg;
  }
}

TEST(TaxonomyYaml, DefaultHas15ClassesWithColoursAndAlphas) {
  const Taxonomy t = default_taxonomy();
  EXPECT_EQ(t.size(), 15u);
  EXPECT_EQ(t.name(), "uav15");
  EXPECT_EQ(t[t.index_of("person")].color, (Rgb{220, 20, 60}));
  EXPECT_GT(t[t.index_of("person")].smoothing_alpha, t[t.index_of("building")].smoothing_alpha);
  ASSERT_TRUE(t.ignore_label().has_value());
  EXPECT_EQ(t[*t.ignore_label()].name, "unlabeled");
  // The shipped file and the compiled-in copy are the same taxonomy.
  EXPECT_EQ(
      load_taxonomy(fs::path(SEMFUSE_SOURCE_DIR) / "configs/taxonomy/uav15.yaml").fingerprint(),
      t.fingerprint());
}

TEST(TaxonomyYaml, MissingFileNamesThePath) {
  expect_error([] { (void)load_taxonomy("/nonexistent/tax.yaml"); },
               {"/nonexistent/tax.yaml", "not found"});
}

TEST(TaxonomyYaml, DuplicateClassNamesFileLineAndClass) {
  const auto p =
      write_temp("dup.yaml",
                 "classes:\n  - {name: road, color: [1, 2, 3]}\n  - {name: road, color: [1, "
                 "2, 3]}\n");
  expect_error([&] { (void)load_taxonomy(p); }, {p.string() + ":3", "duplicate class 'road'"});
}

TEST(TaxonomyYaml, BadColourNamesTheField) {
  const auto p = write_temp("colour.yaml", "classes:\n  - {name: road, color: [1, 2, 300]}\n");
  expect_error([&] { (void)load_taxonomy(p); },
               {p.string() + ":2", "classes[road].color", "0-255"});
  const auto q = write_temp("colour2.yaml", "classes:\n  - {name: road, color: [1, 2]}\n");
  expect_error([&] { (void)load_taxonomy(q); }, {q.string(), "classes[road].color"});
}

TEST(TaxonomyYaml, WrongTypeNamesFieldAndExpectedType) {
  const auto p = write_temp(
      "type.yaml", "classes:\n  - {name: road, color: [1, 2, 3], smoothing_alpha: high}\n");
  expect_error([&] { (void)load_taxonomy(p); }, {p.string() + ":2", "smoothing_alpha", "'high'"});
  const auto q = write_temp("type2.yaml", "classes: 5\n");
  expect_error([&] { (void)load_taxonomy(q); }, {q.string() + ":1", "'classes'", "list"});
}

TEST(TaxonomyYaml, UnknownFieldAndSyntaxError) {
  const auto p = write_temp("unk.yaml", "classes:\n  - {name: road, colour: [1, 2, 3]}\n");
  expect_error([&] { (void)load_taxonomy(p); }, {p.string() + ":2", "unknown field 'colour'"});
  const auto q = write_temp("syntax.yaml", "classes: [\n  {name: road\n");
  expect_error([&] { (void)load_taxonomy(q); }, {q.string(), "YAML syntax error"});
}

TEST(LabelMappingYaml, CityscapesMappingLoads) {
  const Taxonomy t = default_taxonomy();
  const LabelMapping m =
      load_label_mapping(fs::path(SEMFUSE_SOURCE_DIR) / "configs/mappings/cityscapes19.yaml", t);
  EXPECT_EQ(m.native_size(), 19u);
  // bus and truck both land in 'truck', motorcycle with bicycle.
  const auto idx = [&](const std::string& n) {
    const auto& names = m.native_names();
    return static_cast<std::size_t>(std::find(names.begin(), names.end(), n) - names.begin());
  };
  EXPECT_EQ(*m.target(idx("bus")), t.index_of("truck"));
  EXPECT_EQ(*m.target(idx("truck")), t.index_of("truck"));
  EXPECT_EQ(*m.target(idx("motorcycle")), t.index_of("bicycle"));
}

TEST(LabelMappingYaml, UnknownTaxonomyClassNamesFileFieldAndKnownClasses) {
  const Taxonomy t = default_taxonomy();
  const auto p = write_temp("map.yaml",
                            "native_classes: [road, automobile]\nmapping:\n  road: road\n  "
                            "automobile: vehicle\n");
  expect_error(
      [&] { (void)load_label_mapping(p, t); },
      {p.string() + ":4", "mapping.automobile", "unknown taxonomy class 'vehicle'", "car"});
}

TEST(LabelMappingYaml, UnmappedAndUnlistedNativeClasses) {
  const Taxonomy t = default_taxonomy();
  const auto p = write_temp("map2.yaml", "native_classes: [road, sky]\nmapping:\n  road: road\n");
  expect_error([&] { (void)load_label_mapping(p, t); }, {p.string(), "'sky' has no entry"});
  const auto q =
      write_temp("map3.yaml", "native_classes: [road]\nmapping:\n  road: road\n  sky: sky\n");
  expect_error([&] { (void)load_label_mapping(q, t); },
               {q.string() + ":4", "'sky'", "native_classes"});
  const auto r =
      write_temp("map4.yaml", "native_classes: [road, sky]\nmapping:\n  road: road\n  sky: ~\n");
  const LabelMapping m = load_label_mapping(r, t);
  EXPECT_FALSE(m.target(1).has_value());
}

}  // namespace
}  // namespace semfuse::io
