// YAML front-end of the simulator: the shipped configs parse to the built-in defaults, fields
// override, unknown keys and out-of-range values are errors naming file, line and field.

#include <gtest/gtest.h>

#include "semfuse/core/error.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/sim/config_yaml.hpp"

namespace semfuse::sim {
namespace {

const std::string kConfigDir = std::string(SEMFUSE_SOURCE_DIR) + "/configs/sim/";

TEST(SimConfig, ShippedDefaultYamlEqualsBuiltInDefaults) {
  const SimConfig c = load_sim_config(kConfigDir + "default.yaml");
  const SimConfig d;
  EXPECT_EQ(c.seed, d.seed);
  EXPECT_EQ(c.seconds, d.seconds);
  EXPECT_EQ(c.scene.blocks_x, d.scene.blocks_x);
  EXPECT_EQ(c.scene.people_walking, d.scene.people_walking);
  EXPECT_EQ(c.trajectory.altitude_max_m, d.trajectory.altitude_max_m);
  EXPECT_EQ(c.lidar.model.rings(), d.lidar.model.rings());
  EXPECT_EQ(c.lidar.range_noise_sigma_m, d.lidar.range_noise_sigma_m);
  ASSERT_EQ(c.cameras.size(), d.cameras.size());
  for (std::size_t k = 0; k < c.cameras.size(); ++k) {
    EXPECT_EQ(c.cameras[k].name, d.cameras[k].name);
    EXPECT_EQ(c.cameras[k].width, d.cameras[k].width);
    EXPECT_EQ(c.cameras[k].rate_hz, d.cameras[k].rate_hz);
    EXPECT_EQ(c.cameras[k].mount_pitch_deg, d.cameras[k].mount_pitch_deg);
  }
  EXPECT_EQ(c.box_classes, d.box_classes);
}

TEST(SimConfig, FieldsOverrideAndErrorsNameTheField) {
  const SimConfig c = parse_sim_config(
      "seed: 9\nscene: {blocks_x: 2, daylight: 0.2}\ncameras:\n  - {name: rgb0, width: 424, "
      "height: 240}\n",
      "inline.yaml");
  EXPECT_EQ(c.seed, 9u);
  EXPECT_EQ(c.scene.blocks_x, 2);
  EXPECT_DOUBLE_EQ(c.scene.daylight, 0.2);
  ASSERT_EQ(c.cameras.size(), 1u);
  EXPECT_EQ(c.cameras[0].width, 424);
  EXPECT_EQ(c.cameras[0].mount_pitch_deg, 15.0);  // rest from the default rgb0
  try {
    (void)parse_sim_config("scene: {blocks: 2}\n", "bad.yaml");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.yaml:1"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("blocks"), std::string::npos) << e.what();
  }
  try {
    (void)parse_sim_config("lidar: {range_noise_sigma_m: -1}\n", "bad.yaml");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("range_noise_sigma_m"), std::string::npos) << e.what();
  }
}

TEST(SimPerceptionConfig, ShippedYamlParsesAndMergesClasses) {
  const SimPerceptionConfig c = load_sim_perception_config(kConfigDir + "perception.yaml");
  const SimPerceptionConfig d;
  EXPECT_EQ(c.lidar_segmenter.adapted_normalisation, d.lidar_segmenter.adapted_normalisation);
  EXPECT_EQ(c.lidar_segmenter.classes.size(), d.lidar_segmenter.classes.size());
  EXPECT_EQ(c.thermal_detector.lighting_sensitivity, 0.f);
  const SimPerceptionConfig o = parse_sim_perception_config(
      "lidar_segmenter:\n  classes:\n    person: {accuracy: 0.5}\n", "inline.yaml");
  const auto it =
      std::find_if(o.lidar_segmenter.classes.begin(), o.lidar_segmenter.classes.end(),
                   [](const sim::ClassErrorModel& m) { return m.true_class == "person"; });
  ASSERT_NE(it, o.lidar_segmenter.classes.end());
  EXPECT_FLOAT_EQ(it->accuracy, 0.5f);
  EXPECT_FALSE(it->confusions.empty());  // kept from the default
  EXPECT_EQ(o.lidar_segmenter.classes.size(), d.lidar_segmenter.classes.size());
  EXPECT_THROW((void)parse_sim_perception_config("rgb_detector: {lighting: 3}\n", "x.yaml"),
               InputError);
}

}  // namespace
}  // namespace semfuse::sim
