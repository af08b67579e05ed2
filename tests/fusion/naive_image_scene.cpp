#include "naive_image_scene.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace semfuse::fusion::testing {

SceneView render(const PlaneScene& scene, const PinholeCamera& cam, const Pose& T_W_C) {
  SceneView view;
  view.labels.assign(static_cast<std::size_t>(cam.width()) * cam.height(), scene.sky_label);
  view.depth = cv::Mat(cam.height(), cam.width(), CV_32FC1,
                       cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  const Eigen::Matrix3d R = T_W_C.rotation_matrix();
  const Eigen::Vector3d o = T_W_C.translation();
  for (int v = 0; v < cam.height(); ++v) {
    for (int u = 0; u < cam.width(); ++u) {
      const Eigen::Vector3d ray_C = cam.unproject(Eigen::Vector2d(u, v));  // z = 1
      const Eigen::Vector3d d = R * ray_C;
      double best = scene.max_range_m / ray_C.norm();  // parameter t along d (z_C = t)
      Label label = scene.sky_label;
      bool hit = false;
      const auto consider = [&](double t, Label l) {
        if (t > 1e-6 && t < best) {
          best = t;
          label = l;
          hit = true;
        }
      };
      if (std::abs(d.y()) > 1e-12) {
        consider((scene.ground_y_m - o.y()) / d.y(), scene.ground_label);
      }
      if (std::abs(d.z()) > 1e-12) {
        const double t = (scene.wall_z_m - o.z()) / d.z();
        const double x = o.x() + t * d.x(), y = o.y() + t * d.y();
        Label l = scene.wall_label;
        if (scene.stripe_m > 0 && static_cast<long>(std::floor(x / scene.stripe_m)) % 2 != 0) {
          l = scene.stripe_label;
        }
        if (y >= scene.wall_top_y_m) consider(t, l);
      }
      for (const SceneObject& ob : scene.objects) {  // slab test
        double t0 = 0, t1 = std::numeric_limits<double>::max();
        bool miss = false;
        for (int a = 0; a < 3 && !miss; ++a) {
          if (std::abs(d[a]) < 1e-12) {
            miss = o[a] < ob.min[a] || o[a] > ob.max[a];
            continue;
          }
          double ta = (ob.min[a] - o[a]) / d[a], tb = (ob.max[a] - o[a]) / d[a];
          if (ta > tb) std::swap(ta, tb);
          t0 = std::max(t0, ta);
          t1 = std::min(t1, tb);
          miss = t0 > t1;
        }
        if (!miss) consider(t0, ob.label);
      }
      const std::size_t i = static_cast<std::size_t>(v) * cam.width() + u;
      view.labels[i] = label;
      if (hit) view.depth.at<float>(v, u) = static_cast<float>(best);  // ray z = 1 → t = depth
    }
  }
  return view;
}

ProbabilityImage noisy_probabilities(const std::vector<Label>& truth, int width, int height,
                                     std::size_t classes, float gain, float sigma,
                                     std::mt19937& rng) {
  ProbabilityImage p(width, height, classes);
  std::normal_distribution<float> noise(0.f, sigma);
  for (std::size_t i = 0; i < p.pixels(); ++i) {
    float* c = p.data() + i * classes;
    for (std::size_t k = 0; k < classes; ++k) c[k] = noise(rng);
    c[truth[i] % classes] += gain;
    softmax(c, classes);
  }
  return p;
}

std::vector<Detection> project_objects(const PlaneScene& scene, const PinholeCamera& cam,
                                       const Pose& T_W_C, float score) {
  std::vector<Detection> out;
  const Pose T_C_W = T_W_C.inverse();
  for (const SceneObject& ob : scene.objects) {
    Box2f b{std::numeric_limits<float>::max(), std::numeric_limits<float>::max(),
            std::numeric_limits<float>::lowest(), std::numeric_limits<float>::lowest()};
    bool ok = true;
    for (int c = 0; c < 8 && ok; ++c) {
      const Eigen::Vector3d p_W((c & 1) ? ob.max.x() : ob.min.x(),
                                (c & 2) ? ob.max.y() : ob.min.y(),
                                (c & 4) ? ob.max.z() : ob.min.z());
      Eigen::Vector2d uv = Eigen::Vector2d::Zero();
      ok = cam.project(Eigen::Vector3d(T_C_W * p_W), &uv);
      b.x0 = std::min(b.x0, static_cast<float>(uv.x()));
      b.y0 = std::min(b.y0, static_cast<float>(uv.y()));
      b.x1 = std::max(b.x1, static_cast<float>(uv.x()));
      b.y1 = std::max(b.y1, static_cast<float>(uv.y()));
    }
    if (!ok || b.x1 < 0 || b.y1 < 0 || b.x0 > cam.width() || b.y0 > cam.height()) continue;
    Detection d;
    d.box = b;
    d.label = ob.label;
    d.score = score;
    out.push_back(d);
  }
  return out;
}

}  // namespace semfuse::fusion::testing
