#include <gtest/gtest.h>

#include "semfuse/config/pipeline_config.hpp"
#include "semfuse/core/error.hpp"

namespace semfuse::config {
namespace {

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

TEST(PipelineConfig, ModulesListParses) {
  const PipelineModules m = parse_modules("lidar, cloud,map");
  EXPECT_TRUE(m.lidar_segmentation && m.cloud_fusion && m.map);
  EXPECT_FALSE(m.image_segmentation || m.image_fusion || m.rgb_detection);
  EXPECT_EQ(m.names(), "lidar,cloud,map");
  EXPECT_THROW((void)parse_modules("lidar,radar"), InputError);
}

}  // namespace
}  // namespace semfuse::config
