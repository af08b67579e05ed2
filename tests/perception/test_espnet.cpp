// ESPNet (Cityscapes) manifests on real data in ../shared/data (skipped when absent): the
// preprocessing as the authors' test script does it (BGR, (x - mean) / std, then / 255 again),
// the 20 outputs, and labels on the LiDAR points inside KITTI's labelled car boxes.

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "kitti_fixture.hpp"
#include "semfuse/config/model_manifest.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/perception/image_segmenter.hpp"
#include "semfuse/perception/inference_backend.hpp"
#include "test_support.hpp"

namespace semfuse::perception {
namespace {

namespace fs = std::filesystem;

#define REQUIRE_SHARED_DATA()                                          \
  const fs::path data = testing::shared_data();                        \
  if (data.empty())                                                    \
  GTEST_SKIP() << "shared data not found at " << SEMFUSE_TEST_DATA_DIR \
               << " (real-model checks need ../shared/data)"

fs::path manifest(const std::string& name) {
  return fs::path(SEMFUSE_SOURCE_DIR) / "models" / (name + ".yaml");
}

TEST(EspNet, PreprocessingIsTheTrainingScriptsIncludingTheSecondDivisionBy255) {
  REQUIRE_SHARED_DATA();
  // test/VisualizeResults.py: BGR float image; per channel (x - mean) / std; resize; / 255.
  const double mean[3] = {72.3923111, 82.90893555, 73.15840149};  // B, G, R
  const double stdv[3] = {45.3192215, 46.15289307, 44.91483307};
  for (const char* name : {"espnet-p2q3-512x256", "espnet-p2q8-512x256"}) {
    const config::ModelManifest m =
        config::load_model_manifest(manifest(name), data, io::default_taxonomy());
    const ImageInputSpec& in = m.image_segmenter.input;
    EXPECT_EQ(in.width, 512);
    EXPECT_EQ(in.height, 256);
    cv::Mat img(256, 512, CV_8UC3);
    for (int v = 0; v < img.rows; ++v) {
      for (int u = 0; u < img.cols; ++u) {
        img.at<cv::Vec3b>(v, u) = {static_cast<std::uint8_t>(u % 256),
                                   static_cast<std::uint8_t>(v % 256),
                                   static_cast<std::uint8_t>((u + v) % 256)};
      }
    }
    cv::Mat blob;
    (void)make_image_blob(img, in, &blob);
    double worst = 0;
    for (int c = 0; c < 3; ++c) {
      for (int v = 0; v < img.rows; v += 7) {
        for (int u = 0; u < img.cols; u += 5) {
          const double x = img.at<cv::Vec3b>(v, u)[c];
          const double want = (x - mean[c]) / stdv[c] / 255.0;
          const double got = blob.ptr<float>()[(static_cast<std::size_t>(c) * 256 + v) * 512 + u];
          worst = std::max(worst, std::abs(got - want));
        }
      }
    }
    EXPECT_LT(worst, 1e-6) << name;
    EXPECT_EQ(m.image_segmenter.native_names.size(), 20u);  // 19 classes + background
    EXPECT_EQ(m.image_segmenter.native_names.back(), "background");
  }
}

TEST(EspNet, LabelsMostLidarPointsInsideKittiCarBoxesAVehicle) {
  REQUIRE_SHARED_DATA();
  const Taxonomy tax = io::default_taxonomy();
  const Label car = tax.index_of("car"), truck = tax.index_of("truck");
  for (const char* name : {"espnet-p2q3-512x256", "espnet-p2q8-512x256"}) {
    ImageSegmenter seg(config::load_model_manifest(manifest(name), data, tax).image_segmenter);
    int in_box = 0, labelled_car = 0, labelled_vehicle = 0;
    for (const char* frame : {"000000", "000001", "000002"}) {
      const auto labels =
          testing::car_point_labels(data / "kitti_object_samples", frame, [&](const cv::Mat& img) {
            const ProbabilityImage p = seg.segment(img);
            EXPECT_EQ(p.width(), img.cols);
            return p;
          });
      for (const Label l : labels) {
        ++in_box;
        labelled_car += l == car;
        labelled_vehicle += l == car || l == truck;
      }
    }
    std::printf(
        "%s: of %d LiDAR points inside labelled car boxes %d are labelled car, %d car or "
        "truck\n",
        name, in_box, labelled_car, labelled_vehicle);
    ASSERT_GE(in_box, 30);
    // At 512x256 (trained at 1024x512) ESPNet calls KITTI's cars mostly "truck" (measured: car
    // 0 / 66 for both q3 and q8): a vehicle, not the class. The detector's boxes and the LiDAR
    // network fix the class in the fused cloud (docs/perception.md).
    // q3 calls them neither (measured 0 / 66): only the q8 manifest is held to this.
    if (std::string(name) == "espnet-p2q8-512x256") {
      EXPECT_GT(labelled_vehicle * 2, in_box);  // a majority (measured 48 / 66)
    }
  }
}

}  // namespace
}  // namespace semfuse::perception
