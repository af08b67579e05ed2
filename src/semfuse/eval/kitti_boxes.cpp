#include "semfuse/eval/kitti_boxes.hpp"

#include "semfuse/core/error.hpp"

namespace semfuse::eval {

KittiBoxCounts& KittiBoxCounts::operator+=(const KittiBoxCounts& o) {
  in_car_box += o.in_car_box;
  in_car_box_car += o.in_car_box_car;
  away += o.away;
  away_car += o.away_car;
  car_boxes += o.car_boxes;
  return *this;
}

KittiBoxCounts check_kitti_boxes(const PointCloud& points_L, const std::vector<Label>& labels,
                                 Label car_label, const std::vector<io::KittiObject>& objects,
                                 const io::KittiCalib& calib, int image_width, int image_height,
                                 double margin_m) {
  ensure<InputError>(labels.size() == points_L.size(), "KITTI box check: {} labels for {} points",
                     labels.size(), points_L.size());
  const Pose T_R_L = calib.T_R_L(), T_C_L = calib.T_C2_L();
  const PinholeCamera cam = calib.camera2(image_width, image_height);
  KittiBoxCounts c;
  std::vector<std::size_t> per_box(objects.size(), 0);
  for (std::size_t i = 0; i < points_L.size(); ++i) {
    const Eigen::Vector3d p = points_L.point(i).cast<double>();
    if (!p.allFinite()) continue;
    Eigen::Vector2d uv;
    if (!cam.project(Eigen::Vector3d(T_C_L * p), &uv) || !cam.in_image(uv)) continue;
    const Eigen::Vector3d pr = T_R_L * p;
    bool in_car = false, near_any = false, in_dontcare = false;
    for (std::size_t k = 0; k < objects.size(); ++k) {
      const auto& o = objects[k];
      if (o.type == "DontCare") {
        in_dontcare =
            in_dontcare || (uv.x() >= o.x0 && uv.x() <= o.x1 && uv.y() >= o.y0 && uv.y() <= o.y1);
        continue;
      }
      if (o.contains(pr, margin_m)) near_any = true;
      if (o.type == "Car" && o.contains(pr)) {
        in_car = true;
        ++per_box[k];
      }
    }
    const bool is_car = labels[i] == car_label;
    if (in_car) {
      ++c.in_car_box;
      c.in_car_box_car += is_car ? 1 : 0;
    } else if (!near_any && !in_dontcare) {
      ++c.away;
      c.away_car += is_car ? 1 : 0;
    }
  }
  for (std::size_t k = 0; k < objects.size(); ++k) c.car_boxes += per_box[k] > 0 ? 1 : 0;
  return c;
}

}  // namespace semfuse::eval
