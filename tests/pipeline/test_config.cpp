#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <cctype>
#include <filesystem>
#include <fstream>
#include <functional>
#include <set>

#include "semfuse/config/pipeline_config.hpp"
#include "semfuse/core/error.hpp"

namespace semfuse::config {
namespace {

namespace fs = std::filesystem;

std::string error_of(const std::string& yaml) {
  try {
    (void)parse_pipeline_config(yaml, "test.yaml");
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(PipelineConfig, ShippedConfigsLoad) {
  const PipelineConfig d =
      load_pipeline_config(std::string(SEMFUSE_SOURCE_DIR) + "/configs/default.yaml");
  EXPECT_EQ(d.map.mode, map::HorizonMode::both);
  EXPECT_EQ(d.runtime.threads, 2);
  // The map's observation weights of the shipped file are the built-in defaults (semfuse demo
  // without --config runs the same map).
  const PipelineConfig builtin;
  EXPECT_TRUE(d.map_weighting.enabled);
  EXPECT_EQ(d.map_weighting.enabled, builtin.map_weighting.enabled);
  EXPECT_FLOAT_EQ(d.map_weighting.full_range_m, builtin.map_weighting.full_range_m);
  EXPECT_FLOAT_EQ(d.map_weighting.range_exponent, builtin.map_weighting.range_exponent);
  EXPECT_FLOAT_EQ(d.map_weighting.without_camera, builtin.map_weighting.without_camera);
  EXPECT_FLOAT_EQ(d.map_weighting.min_weight, builtin.map_weighting.min_weight);
  const PipelineConfig off =
      parse_pipeline_config("map:\n  observation_weight:\n    enabled: false\n", "t.yaml");
  EXPECT_FALSE(off.map_weighting.enabled);
  const std::string e = error_of("map:\n  observation_weight:\n    full_range: 5\n");
  EXPECT_NE(e.find("full_range"), std::string::npos) << e;
  EXPECT_NE(e.find("test.yaml:3"), std::string::npos) << e;
  // No sink reads the fused float image: the shipped file does not make it (built-in: made).
  EXPECT_TRUE(builtin.image_fusion.output_probabilities);
  EXPECT_FALSE(d.image_fusion.output_probabilities);
  const PipelineConfig k =
      load_pipeline_config(std::string(SEMFUSE_SOURCE_DIR) + "/configs/kitti-object.yaml");
  EXPECT_EQ(k.perception, PerceptionKind::kModels);
  EXPECT_TRUE(k.modules.lidar_segmentation);  // LiDAR network fused with the cameras
  EXPECT_FLOAT_EQ(k.cloud_fusion.w_img, 0.5f);
  EXPECT_NE(k.models.lidar_segmenter.find("mininet3d-tiny-fov.yaml"), std::string::npos);
  EXPECT_NE(k.models.image_segmenter.find("enet-cityscapes.yaml"), std::string::npos);
  const PipelineConfig s =
      load_pipeline_config(std::string(SEMFUSE_SOURCE_DIR) + "/configs/semantickitti.yaml");
  EXPECT_TRUE(s.modules.lidar_segmentation);
  EXPECT_NE(s.models.lidar_segmenter.find("mininet3d-tiny.yaml"), std::string::npos);
  EXPECT_TRUE(s.eval.enabled);
}

TEST(PipelineConfig, UnknownKeyNamesFileLineAndKey) {
  const std::string e = error_of("runtime:\n  threads: 2\n  treads: 3\n");
  EXPECT_NE(e.find("test.yaml"), std::string::npos) << e;
  EXPECT_NE(e.find("treads"), std::string::npos) << e;
  EXPECT_NE(e.find(":3"), std::string::npos) << e;  // line of the bad key
}

TEST(PipelineConfig, WrongTypeNamesKeyAndExpectedType) {
  const std::string e = error_of("cloud_fusion:\n  occlusion: maybe\n");
  EXPECT_NE(e.find("occlusion"), std::string::npos) << e;
  EXPECT_NE(e.find("true or false"), std::string::npos) << e;
  EXPECT_NE(e.find("test.yaml:2"), std::string::npos) << e;
}

TEST(PipelineConfig, OutOfRangeNamesTheRange) {
  const std::string e = error_of("cloud_fusion:\n  w_img: 1.5\n");
  EXPECT_NE(e.find("w_img"), std::string::npos) << e;
  EXPECT_NE(e.find("out of range"), std::string::npos) << e;
  const std::string e2 = error_of("map:\n  mode: sometimes\n");
  EXPECT_NE(e2.find("infinite, window, both"), std::string::npos) << e2;
}

TEST(PipelineConfig, PerClassImageWeightsParseAndBadOnesNameFileLineAndClass) {
  const PipelineConfig c =
      parse_pipeline_config("cloud_fusion:\n  class_w_img: {person: 0.8, pole: 0.4}\n", "t.yaml");
  ASSERT_EQ(c.cloud_fusion.class_w_img.size(), 2u);
  EXPECT_EQ(c.cloud_fusion.class_w_img[0].first, "person");
  EXPECT_FLOAT_EQ(c.cloud_fusion.class_w_img[0].second, 0.8f);
  EXPECT_FLOAT_EQ(c.cloud_fusion.class_w_img[1].second, 0.4f);
  const std::string e = error_of("cloud_fusion:\n  class_w_img:\n    person: 1.8\n");
  EXPECT_NE(e.find("test.yaml:3"), std::string::npos) << e;
  EXPECT_NE(e.find("class_w_img.person"), std::string::npos) << e;
  const std::string e2 = error_of("cloud_fusion:\n  class_w_img: [person]\n");
  EXPECT_NE(e2.find("map class name -> image weight"), std::string::npos) << e2;
  const std::string e3 = error_of("cloud_fusion:\n  class_w_img: {person: much}\n");
  EXPECT_NE(e3.find("a number"), std::string::npos) << e3;
}

TEST(PipelineConfig, OverlongPathComponentNamesFileLineAndKey) {
  // A component over NAME_MAX used to escape as std::filesystem::filesystem_error (no file, key).
  const std::string long_name(300, 'm');
  for (const std::string key : {"lidar_segmenter", "rgb_detector", "models_root"}) {
    const std::string e =
        error_of("models:\n  threads: 1\n  " + key + ": models/" + long_name + ".yaml\n");
    EXPECT_NE(e.find("test.yaml:3"), std::string::npos) << e;
    EXPECT_NE(e.find(key), std::string::npos) << e;
    EXPECT_NE(e.find("305 bytes"), std::string::npos) << e;  // name + ".yaml"
  }
  const std::string t = error_of("taxonomy: " + long_name + "\n");
  EXPECT_NE(t.find("test.yaml:1"), std::string::npos) << t;
  EXPECT_NE(t.find("'taxonomy'"), std::string::npos) << t;
  EXPECT_EQ(error_of("taxonomy: " + std::string(255, 't') + "\n"), "");  // the limit itself is fine
}

/// Wrong values for a field whose default is `value`: a wrong type, and where the field has a
/// range or a set of values, values out of it. Path fields name files that are opened (and named
/// when missing) where they are used, so they get wrong types only.
std::vector<std::string> wrong_values(const std::string& key, const YAML::Node& value) {
  static const std::set<std::string> paths = {"taxonomy",        "sim_perception",  "models_root",
                                              "lidar_segmenter", "image_segmenter", "rgb_detector",
                                              "thermal_detector"};
  if (value.IsSequence()) return {"7", "{a: 1}"};
  const std::string v = value.as<std::string>();
  if (v == "true" || v == "false") return {"maybe", "[1, 2]"};
  if (!v.empty() && (std::isdigit(static_cast<unsigned char>(v[0])) != 0 || v[0] == '-')) {
    return {"abc", "[1, 2]", "-1000000", "1e300"};
  }
  if (paths.count(key) != 0) return {"[1, 2]", "{a: 1}"};
  return {"[1, 2]", "{a: 1}", "nonsense"};
}

TEST(PipelineConfig, ACopyOfTheDefaultYamlElsewhereFindsTheShippedModels) {
  // A user copies configs/default.yaml into their own folder and names it bare: the manifests
  // (models/...) resolve against the repository, as they do for the shipped file.
  const fs::path dir = fs::temp_directory_path() / "semfuse-config-copy";
  fs::create_directories(dir);
  fs::copy_file(std::string(SEMFUSE_SOURCE_DIR) + "/configs/default.yaml", dir / "mine.yaml",
                fs::copy_options::overwrite_existing);
  const fs::path cwd = fs::current_path();
  fs::current_path(dir);
  const PipelineConfig c = load_pipeline_config("mine.yaml");
  fs::current_path(cwd);
  EXPECT_TRUE(fs::is_regular_file(c.models.lidar_segmenter)) << c.models.lidar_segmenter;
  EXPECT_TRUE(fs::is_regular_file(c.models.image_segmenter)) << c.models.image_segmenter;
  fs::remove_all(dir);
}

TEST(PipelineConfig, ABaseConfigIsReadFirstAndTheFileOverridesWhatItNames) {
  const fs::path dir = fs::temp_directory_path() / "semfuse-config-base";
  fs::remove_all(dir);
  fs::create_directories(dir / "sub");
  const auto write = [](const fs::path& p, const std::string& text) { std::ofstream(p) << text; };
  write(dir / "b.yaml", "cloud_fusion: {w_img: 0.25}\nruntime: {threads: 5, max_scans: 7}\n");
  write(dir / "sub" / "c.yaml", "base: ../b.yaml\nruntime: {threads: 3}\n");
  const PipelineConfig c = load_pipeline_config(dir / "sub" / "c.yaml");
  EXPECT_FLOAT_EQ(c.cloud_fusion.w_img, 0.25f);  // from the base, found relative to the file
  EXPECT_EQ(c.runtime.max_scans, 7);             // from the base
  EXPECT_EQ(c.runtime.threads, 3);               // the file's own value wins
  EXPECT_EQ(c.source, (dir / "sub" / "c.yaml").string());
  // The shipped soak config: configs/default.yaml's networks and fusion, its own runtime.
  const PipelineConfig d =
      load_pipeline_config(std::string(SEMFUSE_SOURCE_DIR) + "/configs/default.yaml");
  const PipelineConfig s =
      load_pipeline_config(std::string(SEMFUSE_SOURCE_DIR) + "/configs/soak.yaml");
  EXPECT_EQ(s.models.lidar_segmenter, d.models.lidar_segmenter);
  EXPECT_FALSE(s.models.lidar_segmenter.empty());
  EXPECT_NE(d.cloud_fusion.pooling, PipelineConfig{}.cloud_fusion.pooling);  // so this tells
  EXPECT_EQ(s.cloud_fusion.pooling, d.cloud_fusion.pooling);
  EXPECT_EQ(s.cloud_fusion.fuse_detections, d.cloud_fusion.fuse_detections);
  EXPECT_TRUE(s.runtime.realtime);
  EXPECT_FALSE(d.runtime.realtime);
  // Errors name the field and the file: a missing base, an empty one, a cycle.
  write(dir / "missing.yaml", "base: nowhere.yaml\n");
  write(dir / "empty.yaml", "base: \"\"\n");
  write(dir / "x.yaml", "base: y.yaml\n");
  write(dir / "y.yaml", "base: x.yaml\n");
  const auto error = [](const fs::path& p) {
    try {
      (void)load_pipeline_config(p);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  const std::string m = error(dir / "missing.yaml");
  EXPECT_NE(m.find("missing.yaml:1"), std::string::npos) << m;
  EXPECT_NE(m.find("nowhere.yaml"), std::string::npos) << m;
  EXPECT_NE(error(dir / "empty.yaml").find("'base' is empty"), std::string::npos);
  EXPECT_NE(error(dir / "x.yaml").find("a cycle?"), std::string::npos) << error(dir / "x.yaml");
  fs::remove_all(dir);
}

TEST(PipelineConfig, EveryFieldOfTheDefaultYamlSetWrongIsRefusedNamingLineAndKey) {
  const YAML::Node d = YAML::LoadFile(std::string(SEMFUSE_SOURCE_DIR) + "/configs/default.yaml");
  std::size_t fields = 0, cases = 0;
  std::function<void(const YAML::Node&, const std::vector<std::string>&)> walk;
  walk = [&](const YAML::Node& n, const std::vector<std::string>& path) {
    if (n.IsMap()) {
      for (const auto& kv : n) {
        auto p = path;
        p.push_back(kv.first.as<std::string>());
        walk(kv.second, p);
      }
      return;
    }
    ++fields;
    for (const std::string& bad : wrong_values(path.back(), n)) {
      std::string yaml, indent;
      for (std::size_t i = 0; i < path.size(); ++i, indent += "  ") {
        yaml += indent + path[i] + ":" + (i + 1 < path.size() ? "\n" : " " + bad + "\n");
      }
      const std::string e = error_of(yaml);
      const std::string where = "test.yaml:" + std::to_string(path.size());
      EXPECT_NE(e.find(where), std::string::npos) << yaml << "-> '" << e << "'";
      EXPECT_NE(e.find("'" + path.back() + "'"), std::string::npos) << yaml << "-> '" << e << "'";
      ++cases;
    }
  };
  walk(d, {});
  EXPECT_GT(fields, 70u);  // the whole file was walked
  EXPECT_GT(cases, 180u);
}

TEST(PipelineConfig, ModulesListParses) {
  const PipelineModules m = parse_modules("lidar, cloud,map");
  EXPECT_TRUE(m.lidar_segmentation && m.cloud_fusion && m.map);
  EXPECT_FALSE(m.image_segmentation || m.image_fusion || m.rgb_detection);
  EXPECT_EQ(m.names(), "lidar,cloud,map");
  EXPECT_THROW((void)parse_modules("lidar,radar"), InputError);
}

}  // namespace
}  // namespace semfuse::config
