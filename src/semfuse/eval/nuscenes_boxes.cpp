#include "semfuse/eval/nuscenes_boxes.hpp"

#include "semfuse/core/camera.hpp"
#include "semfuse/core/error.hpp"

namespace semfuse::eval {

namespace {

/// One camera of the sample: its model and T_C_L (through both ego poses: the camera fires
/// during the sweep, at its own timestamp).
struct View {
  PinholeCamera camera;
  Pose T_C_L;
};

std::vector<View> views_of(const io::NuScenesSample& s, const Pose& T_E_L) {
  std::vector<View> v;
  const Pose T_G_L = s.lidar.T_G_E * T_E_L;
  for (const auto& c : s.cameras) {
    const PinholeCamera cam(c.width, c.height, c.K(0, 0), c.K(1, 1), c.K(0, 2), c.K(1, 2));
    v.push_back({cam, (c.T_G_E * c.T_E_S).inverse() * T_G_L});
  }
  return v;
}

bool seen(const std::vector<View>& views, const Eigen::Vector3d& p_L) {
  for (const auto& v : views) {
    Eigen::Vector2d uv;
    if (v.camera.project(Eigen::Vector3d(v.T_C_L * p_L), &uv) && v.camera.in_image(uv)) return true;
  }
  return false;
}

}  // namespace

NuScenesBoxCounts& NuScenesBoxCounts::operator+=(const NuScenesBoxCounts& o) {
  in_car_box += o.in_car_box;
  in_car_box_car += o.in_car_box_car;
  in_person_box += o.in_person_box;
  in_person_box_person += o.in_person_box_person;
  away += o.away;
  away_car += o.away_car;
  car_boxes += o.car_boxes;
  person_boxes += o.person_boxes;
  return *this;
}

NuScenesBoxCounts check_nuscenes_boxes(const PointCloud& points_L, const std::vector<Label>& labels,
                                       const io::NuScenesSample& sample,
                                       const std::vector<std::optional<Label>>& box_labels,
                                       const Pose& T_E_L, const NuScenesBoxLabels& classes) {
  ensure<InputError>(labels.size() == points_L.size(),
                     "nuScenes box check: {} labels for {} points", labels.size(), points_L.size());
  ensure<InputError>(box_labels.size() == sample.boxes.size(),
                     "nuScenes box check: {} box classes for {} boxes", box_labels.size(),
                     sample.boxes.size());
  const std::vector<View> views = views_of(sample, T_E_L);
  const Pose T_G_L = sample.lidar.T_G_E * T_E_L;
  NuScenesBoxCounts c;
  std::vector<std::size_t> per_box(sample.boxes.size(), 0);
  for (std::size_t i = 0; i < points_L.size(); ++i) {
    const Eigen::Vector3d p = points_L.point(i).cast<double>();
    if (!p.allFinite() || !seen(views, p)) continue;
    const Eigen::Vector3d p_G = T_G_L * p;
    bool near_any = false;
    std::optional<Label> in_class;
    for (std::size_t k = 0; k < sample.boxes.size(); ++k) {
      if (!sample.boxes[k].contains(p_G, classes.margin_m)) continue;
      near_any = true;
      if (!sample.boxes[k].contains(p_G) || !box_labels[k]) continue;
      if (*box_labels[k] != classes.car && *box_labels[k] != classes.person) continue;
      in_class = box_labels[k];
      ++per_box[k];
    }
    if (in_class == classes.car) {
      ++c.in_car_box;
      c.in_car_box_car += labels[i] == classes.car ? 1 : 0;
    } else if (in_class == classes.person) {
      ++c.in_person_box;
      c.in_person_box_person += labels[i] == classes.person ? 1 : 0;
    } else if (!near_any) {
      ++c.away;
      c.away_car += labels[i] == classes.car ? 1 : 0;
    }
  }
  for (std::size_t k = 0; k < sample.boxes.size(); ++k) {
    if (per_box[k] == 0) continue;
    c.car_boxes += *box_labels[k] == classes.car ? 1 : 0;
    c.person_boxes += *box_labels[k] == classes.person ? 1 : 0;
  }
  return c;
}

}  // namespace semfuse::eval
