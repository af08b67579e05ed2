#pragma once
/// Configuration of CloudFusion (configs/default.yaml, section cloud_fusion).

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace semfuse::fusion {

/// How the image probabilities of several cameras that see one point are combined (eq. 2).
enum class CameraCombination {
  kMean,        ///< c_img = mean over the cameras; then eq. 2 once (order-independent)
  kSequential,  ///< eq. 2 applied camera after camera, in the order given (later ones weigh more)
};

/// How eq. 2 pools the LiDAR and the image probabilities of a point.
enum class Pooling {
  kLinear,     ///< the paper's eq. 2: (1 − w_img)·c_lidar + w_img·c_img
  kLogLinear,  ///< c ∝ c_lidar^(1 − w_img) · c_img^w_img, normalised (a weighted product: a class
               ///< both sources find likely wins over one that only one of them backs)
};

/// Parameters of CloudFusion.
struct CloudFusionConfig {
  /// Eq. 2 image weight. 0.5 trusts LiDAR and image segmentation alike, as the paper's linear
  /// combination does without a learnt weight.
  float w_img = 0.5f;
  /// Per-class eq. 2 image weights (not in the paper), by taxonomy class name: a class the image
  /// network knows better than the LiDAR network (small, colourful: people) gets more weight, one
  /// the LiDAR sees better (thin, geometric: poles) less. Classes not named keep w_img. The
  /// pipeline resolves the names into w_img_per_class with its taxonomy.
  std::vector<std::pair<std::string, float>> class_w_img;
  /// w_img per taxonomy class (empty: w_img for every class); set from class_w_img.
  std::vector<float> w_img_per_class;
  /// Eq. 2's pooling (not in the paper: log-linear). Linear by default, as the paper.
  Pooling pooling = Pooling::kLinear;
  CameraCombination camera_combination = CameraCombination::kMean;

  /// Eq. 3: fuse detection boxes into the points that project into them.
  bool fuse_detections = true;
  /// Only the foreground depth cluster of a box receives the detection (Fig. 7); off = plain
  /// box projection (every in-box point).
  bool foreground_clustering = true;
  /// Depth quantile whose cluster is the foreground (the paper's 25 %).
  float foreground_quantile = 0.25f;
  /// Clusters split where consecutive camera-frame depths differ by more than this. 0.5 m kept
  /// ≈ all true in-box points on KITTI cars and cut more false ones than 1.0 m.
  float depth_gap_m = 0.5f;
  /// Optional ground test before clustering: drop in-box points lower than the lowest in-box
  /// point + ground_margin_m (world-frame z). Cuts ground that is continuous in depth with the
  /// object, at the cost of the object's lowest part.
  bool ground_test = false;
  float ground_margin_m = 0.2f;

  /// Occlusion test (not in the paper): a point behind closer scan points in a camera's view
  /// takes nothing from that camera. Z-buffer of the scan's own points on a grid of cells.
  bool occlusion = true;
  /// Z-buffer cell size in camera pixels; must exceed the LiDAR's beam spacing in the image
  /// (OS0-128 in a D455: ≈ 7 px vertically) so that a foreground surface leaves no holes.
  int occlusion_cell_px = 8;
  /// A point is occluded when its depth exceeds the cell's nearest depth by more than
  /// occlusion_tolerance_m + occlusion_tolerance_fraction · nearest depth.
  float occlusion_tolerance_m = 0.3f;
  float occlusion_tolerance_fraction = 0.02f;

  /// Points closer / farther than this to the LiDAR are not projected (0.3 m drops the
  /// zero-range "no return" points of organised clouds).
  float min_range_m = 0.3f;
  float max_range_m = 200.f;
  /// Smallest camera-frame depth a point must have to project.
  float min_depth_m = 0.1f;

  /// Eq. 1 motion compensation between each point's capture time and the image time.
  bool motion_compensation = true;
  /// Time bins per scan: points are grouped by capture time and each bin gets one pose (at the
  /// mean time of its points). 1024 = one per column of a 1024-column LiDAR.
  int time_bins_per_scan = 1024;

  /// Worker threads (1 = run on the calling thread).
  int threads = 1;
  /// Label of points no source informed (no LiDAR probabilities, no camera); −1 = arg-max of
  /// the uniform row they get (class 0).
  int unobserved_label = -1;
  /// Check every LiDAR row (throws) and image pixel (camera skipped) for valid probabilities.
  /// Off by default: it reads every probability image completely, which costs more than fusion.
  bool validate_probabilities = false;
};

}  // namespace semfuse::fusion
