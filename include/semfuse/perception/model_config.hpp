#pragma once
/// Plain configuration structs of the perception stages. They hold no behaviour: front-ends (io's
/// model manifests, the CLI) fill them, the stages validate them when they are constructed.

#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include "semfuse/core/taxonomy.hpp"

namespace semfuse::perception {

/// File format of a network.
enum class ModelFormat {
  kOnnx,     ///< .onnx (cv::dnn::readNetFromONNX)
  kDarknet,  ///< .cfg + .weights (cv::dnn::readNetFromDarknet)
  kTorch7,   ///< Torch7 .net / .t7 (cv::dnn::readNetFromTorch)
};

/// Where a network comes from; `manifest` names the file that declared it, for error messages.
struct ModelFiles {
  ModelFormat format = ModelFormat::kOnnx;
  std::filesystem::path model;   ///< .onnx / .weights / .net
  std::filesystem::path config;  ///< Darknet .cfg (empty otherwise)
  std::string manifest;          ///< manifest path (or "<code>") named in errors
  std::string name;              ///< model name for messages and reports
};

/// Order of the colour channels a network expects.
enum class ChannelOrder { kRgb, kBgr };

/// How an image is brought to the network input size.
enum class ResizeMode {
  kStretch,    ///< scale x and y independently (Darknet, ENet)
  kLetterbox,  ///< keep the aspect ratio, pad right / bottom with `pad_value`
};

/// Image preprocessing: value = (pixel · scale − mean[c]) / std[c], in the network's channel
/// order, NCHW float32.
struct ImageInputSpec {
  int width = 320;   ///< network input width (px)
  int height = 320;  ///< network input height (px)
  ChannelOrder channel_order = ChannelOrder::kRgb;
  double scale = 1.0 / 255.0;
  std::array<float, 3> mean{0.f, 0.f, 0.f};  ///< per channel, network order, after `scale`
  std::array<float, 3> std{1.f, 1.f, 1.f};   ///< per channel, network order, after `scale`
  ResizeMode resize = ResizeMode::kStretch;
  float pad_value = 114.f;  ///< letterbox padding (pixel value before normalisation)
};

/// Decoder for a detector's raw outputs.
enum class DetectorHead {
  kYoloDarknet,    ///< OpenCV's Darknet [yolo]/[region] rows: cx, cy, w, h (0..1), obj, C scores
  kYoloFastestV2,  ///< one (cells, 3·(4+1) + C) tensor, anchors per stride (Yolo-FastestV2)
  kNanoDet,        ///< per stride: (N, C) sigmoid scores and (N, 4·(reg_max+1)) GFL distances
  kSsd,            ///< (1, 1, N, 7) rows [image, class, score, x0, y0, x1, y1] (0..1)
  kBoxesScores,    ///< SSD-style decoded (N, 4) boxes x0 y0 x1 y1 (0..1) + (N, C) scores
};

/// Anchors of one output stride (Yolo-FastestV2), in network-input pixels.
struct AnchorLevel {
  int stride = 16;
  std::vector<std::array<float, 2>> anchors_px;  ///< (w, h) per anchor
};

/// Everything a Detector needs.
struct DetectorConfig {
  ModelFiles files;
  ImageInputSpec input;
  DetectorHead head = DetectorHead::kYoloDarknet;
  std::vector<std::string> native_names;  ///< class names in the model's output order
  LabelMapping mapping;                   ///< native → taxonomy; unmapped classes are dropped
  float score_threshold = 0.3f;           ///< minimum final score (obj · class)
  float nms_iou_threshold = 0.45f;        ///< class-aware NMS overlap
  int max_detections = 200;
  float min_box_side_px = 2.f;  ///< boxes narrower or lower than this (input pixels) are dropped
  std::vector<AnchorLevel> anchor_levels;  ///< kYoloFastestV2
  std::vector<int> strides{8, 16, 32};     ///< kNanoDet
  int reg_max = 7;                         ///< kNanoDet: GFL bins per side − 1
  int background_class = -1;  ///< kBoxesScores / kSsd: score column of "background" (−1: none)
  bool check_on_load = true;  ///< run one forward pass at start-up to check output shapes
  /// Fully convolutional heads (Darknet YOLO): per image, pick the input size with about the same
  /// pixel count as input.width × input.height but the image's aspect ratio (multiples of 32), so a
  /// 3.3:1 KITTI frame and a 5:4 thermal frame are both seen undistorted.
  bool adapt_input_to_aspect = false;
  /// Fixed-size heads: cover an image whose aspect ratio differs from the input's by more than
  /// `tile_min_aspect_ratio` with overlapping tiles of the input's aspect ratio, detect in each
  /// and merge with NMS (stretching a 3.3:1 KITTI frame to a square makes cars look like people).
  bool tile_wide_images = true;
  float tile_min_aspect_ratio = 1.5f;
  float tile_overlap = 0.2f;  ///< fraction of a tile shared with its neighbour
  int max_tiles = 4;
};

/// Per-channel colour statistics (RGB order, 0..255) of an image set.
struct ColorStatistics {
  std::array<float, 3> mean_rgb{0.f, 0.f, 0.f};
  std::array<float, 3> std_rgb{1.f, 1.f, 1.f};
};

/// Everything an ImageSegmenter needs.
struct ImageSegmenterConfig {
  ModelFiles files;
  ImageInputSpec input;
  std::vector<std::string> native_names;   ///< output channels in order
  LabelMapping mapping;                    ///< native → taxonomy
  bool outputs_are_probabilities = false;  ///< false: logits (softmax applied here)
  /// Output resolution: 0 = the camera image's; otherwise the width of a declared lower resolution
  /// (height follows the image's aspect ratio). Fusion samples either correctly.
  int output_width_px = 0;
  /// Match the image's per-channel mean / std to these statistics before the network (colour
  /// transfer towards the training set; ENet on KITTI: ≈ 69 % → ≈ 88 % of in-box car points "car").
  bool match_color_statistics = false;
  ColorStatistics target_statistics;
  bool check_on_load = true;
};

/// How range-image rows are found.
enum class RangeRowMode {
  kUniformElevation,  ///< rows equally spaced in elevation between fov_up and fov_down (RangeNet++)
  kBeamTable,         ///< nearest beam of `beam_elevation_rad`, then ring / ring_stride
  kRingField,         ///< the cloud's per-point `ring`, then ring / ring_stride
};

/// Spherical projection of a scan to an H×W range image.
struct RangeProjectionConfig {
  int height = 64;
  int width = 2048;
  RangeRowMode row_mode = RangeRowMode::kUniformElevation;
  double fov_up_rad = 0.05235987755982988;    ///< +3° (SemanticKITTI / RangeNet++)
  double fov_down_rad = -0.4363323129985824;  ///< −25°
  std::vector<double> beam_elevation_rad;     ///< kBeamTable (ring 0 = top, decreasing)
  int ring_stride = 1;                        ///< rows = rings / ring_stride (2 for OS0-128 → 64)
  /// Horizontal window, azimuth = atan2(y, x): column 0 starts at azimuth_left_rad and columns run
  /// clockwise to azimuth_right_rad. Defaults: the full turn, column 0 behind the sensor.
  double azimuth_left_rad = 3.141592653589793;
  double azimuth_right_rad = -3.141592653589793;
  double min_range_m = 0.5;
  double max_range_m = 200.0;
};

/// How points without their own pixel get probabilities.
enum class BackProjection {
  kNearestPixel,  ///< the probabilities of the pixel the point falls in
  kKnnVote,       ///< RangeNet++ post-processing: vote of the k nearest in range in a window
};

/// What a LiDAR network takes as input (see mininet_input.hpp for the 11-channel one).
enum class LidarInputEncoding {
  kRange5,     ///< one 1×5×H×W tensor: range, x, y, z, intensity (SalsaNext / RangeNet++)
  kMiniNet11,  ///< 'proj' [1,11,H,W] + 'points' [1,11,16,H·W/16] (3D-MiniNet)
};

/// Everything a LidarSegmenter needs (SalsaNext / RangeNet++ contract: input 1×5×H×W with
/// channels range, x, y, z, intensity normalised as (v − mean) / std; empty pixels are 0).
struct LidarSegmenterConfig {
  ModelFiles files;
  LidarInputEncoding input_encoding = LidarInputEncoding::kRange5;
  /// LidarModel preset the network was trained on ("" = not declared); see lidar_geometry.hpp.
  std::string trained_lidar;
  RangeProjectionConfig projection;
  std::array<float, 5> mean{12.12f, 10.88f, 0.23f, -1.04f, 0.21f};  ///< SemanticKITTI
  std::array<float, 5> std{12.32f, 11.47f, 6.91f, 0.86f, 0.16f};
  float intensity_scale = 1.f;  ///< multiplies raw intensity before normalising (e.g. 1/255)
  std::vector<std::string> native_names;
  LabelMapping mapping;
  bool outputs_are_probabilities = false;
  BackProjection back_projection = BackProjection::kKnnVote;
  int knn_k = 5;              ///< neighbours that vote
  int knn_window = 5;         ///< search window side (odd, pixels)
  float knn_cutoff_m = 1.0f;  ///< neighbours farther in range than this do not vote
  bool check_on_load = true;
};

}  // namespace semfuse::perception
