// The shipped models on real data in ../shared/data (skipped when it is absent): KITTI detection
// recall, ENet labels on LiDAR points inside KITTI 3D car boxes, people in RoadScene thermal
// images.

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "kitti_fixture.hpp"
#include "semfuse/config/model_manifest.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/perception/detector.hpp"
#include "semfuse/perception/image_segmenter.hpp"
#include "test_support.hpp"

namespace semfuse::perception {
namespace {

namespace fs = std::filesystem;

fs::path manifest(const std::string& name) {
  return fs::path(SEMFUSE_SOURCE_DIR) / "models" / (name + ".yaml");
}

#define REQUIRE_SHARED_DATA()                                          \
  const fs::path data = testing::shared_data();                        \
  if (data.empty())                                                    \
  GTEST_SKIP() << "shared data not found at " << SEMFUSE_TEST_DATA_DIR \
               << " (real-model checks need ../shared/data)"

/// Labelled KITTI objects a COCO detector should find, and the taxonomy labels that count.
std::vector<std::string> accepted_labels(const std::string& kitti_type) {
  if (kitti_type == "Car" || kitti_type == "Van") return {"car", "truck"};
  if (kitti_type == "Truck") return {"truck", "car"};
  if (kitti_type == "Pedestrian" || kitti_type == "Person_sitting") return {"person"};
  if (kitti_type == "Cyclist") return {"person", "bicycle"};
  return {};
}

struct Recall {
  int found = 0, total = 0;
  [[nodiscard]] double value() const { return total ? static_cast<double>(found) / total : 0.0; }
};

Recall kitti_recall(const std::string& model, const fs::path& data, const Taxonomy& tax) {
  const config::ModelManifest m = config::load_model_manifest(manifest(model), data, tax);
  Detector det(m.detector);
  Recall r;
  for (const char* frame : {"000000", "000001", "000002"}) {
    const cv::Mat img = cv::imread(
        (data / "kitti_object_samples/image_2" / (std::string(frame) + ".png")).string());
    const auto dets = det.detect(img);
    for (const auto& o : testing::read_kitti_labels(data / "kitti_object_samples/label_2" /
                                                    (std::string(frame) + ".txt"))) {
      const auto ok = accepted_labels(o.type);
      // non-tiny, not heavily truncated or occluded: the objects a detector must find
      if (ok.empty() || o.box.height() < 25.f || o.truncation > 0.5f || o.occlusion > 1) continue;
      ++r.total;
      for (const Detection& d : dets) {
        const bool label_ok = std::find(ok.begin(), ok.end(), tax[d.label].name) != ok.end();
        if (label_ok && iou(d.box, o.box) >= 0.5f) {
          ++r.found;
          break;
        }
      }
    }
  }
  return r;
}

TEST(RealModels, KittiDetectionFindsThePedestrianCarsAndTruck) {
  REQUIRE_SHARED_DATA();
  const Taxonomy tax = io::default_taxonomy();
  double best = 0;
  for (const char* model :
       {"yolo-fastest-1.1", "yolo-fastest-1.1-xl", "yolo-fastestv2", "nanodet-m-416"}) {
    const Recall r = kitti_recall(model, data, tax);
    std::printf("%-22s KITTI 000000-000002 recall %d/%d\n", model, r.found, r.total);
    EXPECT_EQ(r.total, 3);  // pedestrian (000000), truck (000001), car (000002)
    best = std::max(best, r.value());
  }
  EXPECT_GE(best, 0.8);
  EXPECT_GE(kitti_recall("yolo-fastest-1.1-xl", data, tax).value(), 0.8);
}

TEST(RealModels, EnetLabelsMostLidarPointsInsideCarBoxesCar) {
  REQUIRE_SHARED_DATA();
  const Taxonomy tax = io::default_taxonomy();
  const config::ModelManifest m =
      config::load_model_manifest(manifest("enet-cityscapes"), data, tax);
  ImageSegmenter seg(m.image_segmenter);
  const Label car = tax.index_of("car");
  int in_box = 0, labelled_car = 0;
  for (const char* frame : {"000000", "000001", "000002"}) {
    const auto labels =
        testing::car_point_labels(data / "kitti_object_samples", frame, [&](const cv::Mat& img) {
          const ProbabilityImage p = seg.segment(img);
          EXPECT_EQ(p.width(), img.cols);  // camera resolution
          EXPECT_EQ(p.height(), img.rows);
          return p;
        });
    for (const Label l : labels) {
      ++in_box;
      labelled_car += l == car;
    }
  }
  std::printf("ENet: %d of %d LiDAR points inside labelled car boxes are labelled car\n",
              labelled_car, in_box);
  ASSERT_GE(in_box, 30);
  EXPECT_GT(labelled_car * 2, in_box);  // a majority
}

/// People in RoadScene thermal images, boxes drawn by hand (x0, y0, x1, y1 in pixels).
struct ThermalTruth {
  const char* file;
  std::vector<Box2f> people;
};

TEST(RealModels, ThermalPeopleAreDetectedInGrayAndThreeChannelImages) {
  REQUIRE_SHARED_DATA();
  const std::vector<ThermalTruth> truth = {
      {"FLIR_06570.jpg", {{72, 240, 155, 426}, {414, 212, 500, 405}}},
      {"FLIR_07786.jpg", {{435, 140, 476, 280}}},
      {"FLIR_06282.jpg", {{399, 143, 420, 219}, {444, 141, 463, 215}, {477, 132, 499, 216}}},
      {"FLIR_08248.jpg", {{425, 113, 479, 278}}},
      {"FLIR_05005.jpg", {{320, 143, 367, 219}}},
  };
  const Taxonomy tax = io::default_taxonomy();
  const config::ModelManifest m =
      config::load_model_manifest(manifest("yolo-fastest-1.1-xl-thermal"), data, tax);
  Detector det(m.detector);
  const Label person = tax.index_of("person");
  for (const bool three_channels : {false, true}) {
    int found = 0, total = 0;
    for (const ThermalTruth& t : truth) {
      cv::Mat img =
          cv::imread((data / "rgbt_roadscene_pairs/ir" / t.file).string(), cv::IMREAD_UNCHANGED);
      ASSERT_EQ(img.channels(), 1) << t.file;  // 8-bit gray thermal
      if (three_channels) cv::cvtColor(img, img, cv::COLOR_GRAY2BGR);
      const auto dets = det.detect(img);
      for (const Box2f& gt : t.people) {
        ++total;
        for (const Detection& d : dets) {
          if (d.label == person && iou(d.box, gt) >= 0.3f) {
            ++found;
            break;
          }
        }
      }
    }
    std::printf("thermal people (%s): %d/%d\n", three_channels ? "3 channels" : "gray", found,
                total);
    EXPECT_GE(static_cast<double>(found) / total, 0.6);
  }
}

}  // namespace
}  // namespace semfuse::perception
