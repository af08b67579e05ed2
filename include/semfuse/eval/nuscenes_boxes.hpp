#pragma once
/// Checks a labelled nuScenes LiDAR sample against its 3D annotations, as kitti_boxes.hpp does for
/// KITTI: of the points inside car boxes (and pedestrian boxes) that some camera sees, how many
/// are labelled car (person), and how many of the points seen by a camera and farther than a
/// margin from every box are labelled car (the false-car rate).

#include <optional>
#include <vector>

#include "semfuse/core/point_cloud.hpp"
#include "semfuse/core/pose.hpp"
#include "semfuse/core/probabilities.hpp"
#include "semfuse/io/nuscenes.hpp"

namespace semfuse::eval {

/// Counts of one or more samples.
struct NuScenesBoxCounts {
  std::size_t in_car_box = 0;            ///< points inside a car box that a camera sees
  std::size_t in_car_box_car = 0;        ///< of those, labelled car
  std::size_t in_person_box = 0;         ///< points inside a pedestrian box that a camera sees
  std::size_t in_person_box_person = 0;  ///< of those, labelled person
  std::size_t away = 0;          ///< points a camera sees, farther than the margin from every box
  std::size_t away_car = 0;      ///< of those, labelled car
  std::size_t car_boxes = 0;     ///< car boxes with at least one seen point
  std::size_t person_boxes = 0;  ///< pedestrian boxes with at least one seen point

  [[nodiscard]] static double fraction(std::size_t part, std::size_t whole) {
    return whole ? static_cast<double>(part) / static_cast<double>(whole) : 0.0;
  }
  [[nodiscard]] double in_car_box_car_fraction() const {
    return fraction(in_car_box_car, in_car_box);
  }
  [[nodiscard]] double in_person_box_person_fraction() const {
    return fraction(in_person_box_person, in_person_box);
  }
  [[nodiscard]] double away_car_fraction() const { return fraction(away_car, away); }
  NuScenesBoxCounts& operator+=(const NuScenesBoxCounts& o);
};

/// What the check compares with.
struct NuScenesBoxLabels {
  Label car = 0;
  Label person = 0;
  double margin_m = 0.25;  ///< "away" = farther than this outside every box
};

/// Counts for one sample: points_L in semfuse's LiDAR frame (T_B_L = `T_E_L`, as the import writes
/// it) with one label each; `box_labels[k]` is box k's taxonomy class (nullopt = unmapped).
[[nodiscard]] NuScenesBoxCounts check_nuscenes_boxes(
    const PointCloud& points_L, const std::vector<Label>& labels, const io::NuScenesSample& sample,
    const std::vector<std::optional<Label>>& box_labels, const Pose& T_E_L,
    const NuScenesBoxLabels& classes);

}  // namespace semfuse::eval
