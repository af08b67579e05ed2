#pragma once
/// Checks a labelled KITTI scan against the frame's label_2 boxes: how many points inside the 3D
/// boxes of labelled cars (that project into the image) are labelled car, and how many points away
/// from every box are (the false-car rate). The acceptance test of `semfuse run` on KITTI.

#include <vector>

#include "semfuse/core/point_cloud.hpp"
#include "semfuse/core/probabilities.hpp"
#include "semfuse/io/kitti.hpp"

namespace semfuse::eval {

/// Counts of one or more frames.
struct KittiBoxCounts {
  std::size_t in_car_box = 0;      ///< points inside a Car box that project into the image
  std::size_t in_car_box_car = 0;  ///< of those, labelled car
  std::size_t away = 0;       ///< points in the image > margin outside every box, not in DontCare
  std::size_t away_car = 0;   ///< of those, labelled car
  std::size_t car_boxes = 0;  ///< Car boxes with at least one point

  [[nodiscard]] double in_box_car_fraction() const {
    return in_car_box ? static_cast<double>(in_car_box_car) / static_cast<double>(in_car_box) : 0;
  }
  [[nodiscard]] double away_car_fraction() const {
    return away ? static_cast<double>(away_car) / static_cast<double>(away) : 0;
  }
  KittiBoxCounts& operator+=(const KittiBoxCounts& o);
};

/// Counts for one frame: points_L in the velodyne frame with one label each.
[[nodiscard]] KittiBoxCounts check_kitti_boxes(const PointCloud& points_L,
                                               const std::vector<Label>& labels, Label car_label,
                                               const std::vector<io::KittiObject>& objects,
                                               const io::KittiCalib& calib, int image_width,
                                               int image_height, double margin_m = 0.25);

}  // namespace semfuse::eval
