// The shipped models on real data in ../shared/data (skipped when it is absent): KITTI detection
// recall, ENet labels on LiDAR points inside KITTI 3D car boxes, people in RoadScene thermal
// images.

#include <gtest/gtest.h>

#include <algorithm>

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

/// Share of the people found (a person box with IoU >= 0.3) in the RoadScene thermal images.
double thermal_recall(Detector& det, const fs::path& data, const std::vector<ThermalTruth>& truth,
                      bool three_channels) {
  const Label person = io::default_taxonomy().index_of("person");
  int found = 0, total = 0;
  for (const ThermalTruth& t : truth) {
    cv::Mat img =
        cv::imread((data / "rgbt_roadscene_pairs/ir" / t.file).string(), cv::IMREAD_UNCHANGED);
    EXPECT_EQ(img.channels(), 1) << t.file;  // 8-bit gray thermal
    if (three_channels) cv::cvtColor(img, img, cv::COLOR_GRAY2BGR);
    const auto dets = det.detect(img);
    for (const Box2f& gt : t.people) {
      ++total;
      found += std::any_of(dets.begin(), dets.end(), [&](const Detection& d) {
        return d.label == person && iou(d.box, gt) >= 0.3f;
      });
    }
  }
  return static_cast<double>(found) / std::max(1, total);
}

Detector detector(const std::string& name, const fs::path& data) {
  return Detector(
      config::load_model_manifest(manifest(name), data, io::default_taxonomy()).detector);
}

TEST(RealModels, ThermalPeopleAreDetectedInGrayAndThreeChannelImages) {
  REQUIRE_SHARED_DATA();
  // The frames yolo-fastest-1.1-xl-thermal.yaml was tuned on.
  const std::vector<ThermalTruth> truth = {
      {"FLIR_06570.jpg", {{72, 240, 155, 426}, {414, 212, 500, 405}}},
      {"FLIR_07786.jpg", {{435, 140, 476, 280}}},
      {"FLIR_06282.jpg", {{399, 143, 420, 219}, {444, 141, 463, 215}, {477, 132, 499, 216}}},
      {"FLIR_08248.jpg", {{425, 113, 479, 278}}},
      {"FLIR_05005.jpg", {{320, 143, 367, 219}}},
  };
  Detector det = detector("yolo-fastest-1.1-xl-thermal", data);
  for (const bool three_channels : {false, true}) {
    const double r = thermal_recall(det, data, truth, three_channels);
    std::printf("thermal people (%s): %.2f\n", three_channels ? "3 channels" : "gray", r);
    EXPECT_GE(r, 0.6);
  }
}

TEST(RealModels, ThermalManifestFindsMostPeopleInHeldOutRoadSceneFrames) {
  REQUIRE_SHARED_DATA();
  // The other RoadScene frames with people, never used for tuning. RoadScene has no boxes: these
  // are the people two unrelated COCO detectors both find in the aligned colour image (NanoDet-m
  // 416 and Yolo-Fastest-XL 640x480, score >= 0.3, IoU >= 0.5, mean box), each checked by eye on
  // thermal | colour crops: `tools/train/evaluate_thermal.py truth` makes them. People only the
  // thermal camera sees are not in the list, so this measures recall only.
  const std::vector<ThermalTruth> truth = {
      {"FLIR_01130.jpg", {{347, 149, 374, 220}, {363, 152, 389, 221}}},
      {"FLIR_04269.jpg", {{468, 118, 493, 186}, {440, 116, 465, 160}}},
      {"FLIR_04593.jpg", {{417, 143, 449, 211}}},
      {"FLIR_04688.jpg", {{282, 127, 335, 252}}},
      {"FLIR_04943.jpg", {{393, 114, 407, 156}, {374, 116, 387, 158}}},
      {"FLIR_05893.jpg", {{202, 229, 220, 285}, {223, 222, 243, 286}}},
      {"FLIR_06430.jpg", {{443, 222, 482, 327}}},
      {"FLIR_06506.jpg", {{298, 215, 319, 265}, {255, 216, 274, 262}, {336, 220, 369, 284}}},
      {"FLIR_07732.jpg", {{316, 203, 336, 258}}},
      {"FLIR_07809.jpg", {{335, 168, 373, 320}}},
      {"FLIR_07968.jpg", {{430, 164, 471, 300}}},
      {"FLIR_08058.jpg", {{113, 179, 147, 276}}},
      {"FLIR_08858.jpg", {{329, 143, 346, 178}, {358, 150, 372, 177}}},
      {"FLIR_09465.jpg", {{387, 127, 403, 164}}},
      {"FLIR_video_02829.jpg", {{390, 141, 407, 180}}},
  };
  // Measured: the thermal manifest 16 / 22, Yolo-Fastest 1.1 (the RGB detector of
  // configs/real-networks.yaml, which ran on thermal images before) 12 / 22.
  Detector thermal = detector("yolo-fastest-1.1-xl-thermal", data);
  Detector rgb = detector("yolo-fastest-1.1", data);
  const double r_thermal = thermal_recall(thermal, data, truth, false);
  const double r_rgb = thermal_recall(rgb, data, truth, false);
  std::printf("held-out thermal people: thermal manifest %.2f, yolo-fastest-1.1 %.2f\n", r_thermal,
              r_rgb);
  EXPECT_GE(r_thermal, 0.65);
  EXPECT_GE(r_thermal, r_rgb + 0.1);
}

}  // namespace
}  // namespace semfuse::perception
