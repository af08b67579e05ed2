#include <gtest/gtest.h>

#include "semfuse/eval/nuscenes_boxes.hpp"
#include "semfuse/io/nuscenes.hpp"

namespace semfuse::eval {
namespace {

/// Ego at the global origin turned by 90 deg (facing global +y), LiDAR = ego frame, one camera
/// looking forward; a car box 10 m ahead and a pedestrian box 6 m ahead, 3 m left.
io::NuScenesSample sample() {
  io::NuScenesSample s;
  const Eigen::Quaterniond yaw(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()));
  s.lidar.T_G_E = Pose(yaw, Eigen::Vector3d(100, 200, 0));
  io::NuScenesSensorFrame cam;
  cam.channel = "CAM_FRONT";
  cam.width = 640;
  cam.height = 480;
  cam.K << 320, 0, 319.5, 0, 320, 239.5, 0, 0, 1;
  Eigen::Matrix3d R_E_C;
  R_E_C << 0, 0, 1, -1, 0, 0, 0, -1, 0;  // camera z forward = ego x
  cam.T_E_S = Pose(Eigen::Quaterniond(R_E_C), Eigen::Vector3d::Zero());
  cam.T_G_E = s.lidar.T_G_E;
  s.cameras.push_back(cam);
  io::NuScenesBox car;
  car.center_G = s.lidar.T_G_E * Eigen::Vector3d(10, 0, 0);
  car.size_wlh = {2, 4, 1.5};
  car.q_G_O = yaw;
  io::NuScenesBox ped = car;
  ped.center_G = s.lidar.T_G_E * Eigen::Vector3d(6, 3, 0);
  ped.size_wlh = {0.6, 0.6, 1.8};
  s.boxes = {car, ped};
  return s;
}

TEST(NuScenesBoxes, CountsInBoxAwayAndUnseenPoints) {
  const io::NuScenesSample s = sample();
  const Label car = 8, person = 6, road = 1;
  PointCloud pts;
  std::vector<Label> labels;
  const auto add = [&](double x, double y, double z, Label l) {
    pts.push_back(static_cast<float>(x), static_cast<float>(y), static_cast<float>(z));
    labels.push_back(l);
  };
  add(10.0, 0.5, 0.0, car);    // in the car box (length 4 along ego x), labelled car
  add(11.8, -0.5, 0.2, road);  // in the car box, not car
  add(6.0, 3.1, 0.5, person);  // in the pedestrian box
  add(10.0, 1.1, 0.0, car);    // 0.1 m outside the car box: near, neither in nor away
  add(20.0, -5.0, 0.0, car);   // away, false car
  add(20.0, 5.0, 0.0, road);   // away
  add(-10.0, 0.0, 0.0, car);   // behind the camera: not counted at all
  NuScenesBoxLabels cls;
  cls.car = car;
  cls.person = person;
  const auto c = check_nuscenes_boxes(pts, labels, s, {car, person}, Pose(), cls);
  EXPECT_EQ(c.in_car_box, 2u);
  EXPECT_EQ(c.in_car_box_car, 1u);
  EXPECT_EQ(c.in_person_box, 1u);
  EXPECT_EQ(c.in_person_box_person, 1u);
  EXPECT_EQ(c.away, 2u);
  EXPECT_EQ(c.away_car, 1u);
  EXPECT_EQ(c.car_boxes, 1u);
  EXPECT_EQ(c.person_boxes, 1u);
  EXPECT_DOUBLE_EQ(c.in_car_box_car_fraction(), 0.5);
  // An unmapped box still keeps its points out of "away" but gives no in-box figure.
  const auto u = check_nuscenes_boxes(pts, labels, s, {std::nullopt, person}, Pose(), cls);
  EXPECT_EQ(u.in_car_box, 0u);
  EXPECT_EQ(u.away, 2u);
}

}  // namespace
}  // namespace semfuse::eval
