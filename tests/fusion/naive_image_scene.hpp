#pragma once
/// Synthetic scenes with known geometry and labels for the image-fusion tests and benchmark:
/// a ground plane, a wall, axis-aligned boxes (people, cars) and sky, ray-cast into a camera.

#include <opencv2/core.hpp>
#include <random>
#include <vector>

#include "semfuse/core/camera.hpp"
#include "semfuse/core/detection.hpp"
#include "semfuse/core/pose.hpp"
#include "semfuse/core/probabilities.hpp"

namespace semfuse::fusion::testing {

/// An axis-aligned box in the world with a class.
struct SceneObject {
  Eigen::Vector3d min, max;
  Label label = 0;
};

/// World frame W: x right, y down, z forward (a camera at identity looks along +z).
struct PlaneScene {
  double ground_y_m = 1.5;     ///< ground plane y = ground_y_m (label ground_label)
  double wall_z_m = 12.0;      ///< wall z = wall_z_m (labels alternate in stripes along x)
  double stripe_m = 1.0;       ///< stripe width on the wall (0: one label)
  double max_range_m = 30.0;   ///< rays travelling further see sky (no depth)
  double wall_top_y_m = -1e9;  ///< the wall ends above this height (y is down): sky above it
  Label ground_label = 1, wall_label = 0, stripe_label = 4, sky_label = 5;
  std::vector<SceneObject> objects;
};

/// Ray-cast image of a scene.
struct SceneView {
  std::vector<Label> labels;  ///< row-major
  cv::Mat depth;              ///< CV_32FC1 metres along z, NaN for sky
};

/// Labels and depth seen by `cam` at pose T_W_C.
[[nodiscard]] SceneView render(const PlaneScene& scene, const PinholeCamera& cam,
                               const Pose& T_W_C);

/// Noisy softmax probabilities: logits = gain·onehot(truth) + N(0, sigma) per class.
[[nodiscard]] ProbabilityImage noisy_probabilities(const std::vector<Label>& truth, int width,
                                                   int height, std::size_t classes, float gain,
                                                   float sigma, std::mt19937& rng);

/// The image-space bounding box of each object seen by `cam` at T_W_C (objects behind the camera
/// or off-image are skipped), as detections with the given score.
[[nodiscard]] std::vector<Detection> project_objects(const PlaneScene& scene,
                                                     const PinholeCamera& cam, const Pose& T_W_C,
                                                     float score);

}  // namespace semfuse::fusion::testing
