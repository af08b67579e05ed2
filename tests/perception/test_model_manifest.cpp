// Model manifests: the shipped ones load against ../shared/data, and broken ones fail at start-up
// naming the manifest, the field and the path tried.

#include <gtest/gtest.h>

#include <filesystem>

#include "semfuse/config/model_manifest.hpp"
#include "semfuse/core/error.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/perception/detector.hpp"
#include "semfuse/perception/image_segmenter.hpp"
#include "test_support.hpp"

namespace semfuse::io {
namespace {

std::filesystem::path models_dir() { return std::filesystem::path(SEMFUSE_SOURCE_DIR) / "models"; }

std::string error_of(const std::filesystem::path& manifest, const std::filesystem::path& root) {
  try {
    (void)config::load_model_manifest(manifest, root, default_taxonomy());
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(ModelManifest, MissingModelFileNamesManifestFieldAndPathTried) {
  const auto path = testing::write_temp("missing.yaml", R"(
name: missing
task: detection
format: onnx
files: {model: nowhere/model.onnx}
input: {width: 320, height: 320}
classes: {mapping: {native_classes: [person], mapping: {person: person}}}
detector: {head: yolo_darknet}
)");
  const std::string msg = error_of(path, "/tmp/models-root");
  EXPECT_NE(msg.find(path.string()), std::string::npos) << msg;
  EXPECT_NE(msg.find("files.model"), std::string::npos) << msg;
  EXPECT_NE(msg.find("/tmp/models-root/nowhere/model.onnx"), std::string::npos) << msg;
}

TEST(ModelManifest, UnknownFieldsAndBadValuesAreErrorsWithTheLine) {
  const auto path = testing::write_temp("typo.yaml", R"(
name: typo
task: detection
format: onnx
files: {model: image_red_blue.onnx}
input: {width: 64, height: 32, chanel_order: rgb}
classes: {mapping: {native_classes: [person], mapping: {person: person}}}
detector: {head: yolo_darknet}
)");
  const std::string msg = error_of(path, testing::fixture_dir());
  EXPECT_NE(msg.find("chanel_order"), std::string::npos) << msg;
  EXPECT_NE(msg.find(path.string() + ":6"), std::string::npos) << msg;

  const auto head = testing::write_temp("head.yaml", R"(
name: head
task: detection
format: onnx
files: {model: image_red_blue.onnx}
input: {width: 64, height: 32}
classes: {mapping: {native_classes: [person], mapping: {person: person}}}
detector: {head: yolo9000}
)");
  EXPECT_NE(error_of(head, testing::fixture_dir()).find("detector.head"), std::string::npos);
}

TEST(ModelManifest, ZeroStdIsAnErrorNamingTheField) {
  // std is a divisor: [0, 0, 0] divided by zero later. Every std list is checked, including the
  // colour statistics an image segmenter matches.
  const auto input_std = testing::write_temp("std0.yaml", R"(
name: std0
task: image_segmentation
format: onnx
files: {model: image_red_blue.onnx}
input: {width: 64, height: 32, std: [0, 0, 0]}
classes: {mapping: {native_classes: [person], mapping: {person: person}}}
)");
  const std::string a = error_of(input_std, testing::fixture_dir());
  EXPECT_NE(a.find(input_std.string()), std::string::npos) << a;
  EXPECT_NE(a.find("input.std"), std::string::npos) << a;
  const auto match_std = testing::write_temp("std_rgb0.yaml", R"(
name: std_rgb0
task: image_segmentation
format: onnx
files: {model: image_red_blue.onnx}
input: {width: 64, height: 32}
classes: {mapping: {native_classes: [person], mapping: {person: person}}}
segmenter: {match_color_statistics: {mean_rgb: [0.4, 0.4, 0.4], std_rgb: [0.2, 0, 0.2]}}
)");
  const std::string b = error_of(match_std, testing::fixture_dir());
  EXPECT_NE(b.find(match_std.string() + ":8"), std::string::npos) << b;
  EXPECT_NE(b.find("std_rgb"), std::string::npos) << b;
}

TEST(ModelManifest, OverlongPathComponentIsAnErrorNamingTheField) {
  const auto path = testing::write_temp("long.yaml",
                                        "name: long\ntask: detection\nformat: onnx\n"
                                        "files: {model: " +
                                            std::string(300, 'x') +
                                            ".onnx}\n"
                                            "input: {width: 64, height: 32}\n"
                                            "classes: {mapping: {native_classes: "
                                            "[person], mapping: {person: person}}}\n"
                                            "detector: {head: yolo_darknet}\n");
  const std::string msg = error_of(path, testing::fixture_dir());
  EXPECT_NE(msg.find(path.string() + ":4"), std::string::npos) << msg;
  EXPECT_NE(msg.find("files.model"), std::string::npos) << msg;
  EXPECT_NE(msg.find("bytes"), std::string::npos) << msg;
}

TEST(ModelManifest, NamesFileMustAgreeWithTheMapping) {
  const auto names = testing::write_temp("two.names", "person\ncar\n");
  const auto path = testing::write_temp("names.yaml", R"(
name: names
task: detection
format: onnx
files: {model: )" + (testing::fixture_dir() / "image_red_blue.onnx").string() +
                                                          R"(}
input: {width: 64, height: 32}
classes:
  names_file: )" + names.string() + R"(
  mapping: {native_classes: [person, bicycle], mapping: {person: person, bicycle: bicycle}}
detector: {head: yolo_darknet}
)");
  const std::string msg = error_of(path, "/");
  EXPECT_NE(msg.find("'car'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'bicycle'"), std::string::npos) << msg;
}

TEST(ModelManifest, DetectorWithWrongClassCountFailsAtStartUp) {
  // The red/blue segmentation network is not a YOLO head: the start-up check must say so.
  const auto path = testing::write_temp("wrong.yaml", R"(
name: wrong
task: detection
format: onnx
files: {model: image_red_blue.onnx}
input: {width: 64, height: 32}
classes: {mapping: {native_classes: [person], mapping: {person: person}}}
detector: {head: nanodet}
)");
  const config::ModelManifest m =
      config::load_model_manifest(path, testing::fixture_dir(), default_taxonomy());
  try {
    perception::Detector d(m.detector);
    FAIL() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("nanodet"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
  }
}

TEST(ModelManifest, ShippedManifestsLoadAndTheirModelsStart) {
  const auto data = testing::shared_data();
  if (data.empty()) GTEST_SKIP() << "shared data not found at " << SEMFUSE_TEST_DATA_DIR;
  const Taxonomy tax = default_taxonomy();
  int detectors = 0, segmenters = 0;
  for (const auto& e : std::filesystem::directory_iterator(models_dir())) {
    if (e.path().extension() != ".yaml") continue;
    SCOPED_TRACE(e.path().string());
    // Manifests for generated timing-only models need the script's output: skip those here.
    if (e.path().filename().string().find("timing") != std::string::npos) continue;
    const config::ModelManifest m = config::load_model_manifest(e.path(), data, tax);
    if (m.task == config::ModelTask::kDetection) {
      perception::Detector d(m.detector);  // runs the start-up shape check
      EXPECT_GE(d.config().native_names.size(), 1u);
      ++detectors;
    } else if (m.task == config::ModelTask::kImageSegmentation) {
      perception::ImageSegmenter s(m.image_segmenter);
      ++segmenters;
    }
  }
  EXPECT_GE(detectors, 4);  // 1.1, 1.1-xl, v2, nanodet (+ variants)
  EXPECT_GE(segmenters, 1);
  for (const char* needle : {"yolo-fastest-1.1.yaml", "yolo-fastest-1.1-xl.yaml",
                             "yolo-fastestv2.yaml", "nanodet-m-416.yaml"}) {
    EXPECT_TRUE(std::filesystem::exists(models_dir() / needle)) << needle;
  }
}

TEST(ModelManifest, ProjectTrainedModelsSitBesideTheirManifestsAndNeedNoModelsRoot) {
  // models/NAME/NAME.yaml names NAME.onnx beside it: found with a models root that lacks it.
  const Taxonomy tax = default_taxonomy();
  int found = 0;
  for (const auto& e : std::filesystem::directory_iterator(models_dir())) {
    if (!e.is_directory()) continue;
    const auto manifest = e.path() / (e.path().filename().string() + ".yaml");
    if (!std::filesystem::exists(manifest)) continue;
    SCOPED_TRACE(manifest.string());
    const config::ModelManifest m =
        config::load_model_manifest(manifest, "/nonexistent/models-root", tax);
    const std::filesystem::path file =
        m.task == config::ModelTask::kDetection           ? m.detector.files.model
        : m.task == config::ModelTask::kImageSegmentation ? m.image_segmenter.files.model
                                                          : m.lidar_segmenter.files.model;
    EXPECT_EQ(file.parent_path(), e.path());
    ++found;
  }
  // rangeds-os0-128 / -os0-128x512 / -hdl64-64x1024, imageds-sim-224x128 / -384x224, tinydet
  EXPECT_GE(found, 6);
}

TEST(ModelManifest, ModelsRootFallsBackToTheEnvironment) {
  EXPECT_EQ(resolve_models_root("/x/y"), std::filesystem::path("/x/y"));
  ::setenv("SEMFUSE_MODELS_ROOT", "/from/env", 1);
  EXPECT_EQ(resolve_models_root(""), std::filesystem::path("/from/env"));
  ::unsetenv("SEMFUSE_MODELS_ROOT");
  EXPECT_EQ(resolve_models_root("").filename(), "data");
}

}  // namespace
}  // namespace semfuse::io
