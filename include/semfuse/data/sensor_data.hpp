#pragma once
/// Frame data of a recorded or simulated sequence, shared by the simulator (sim::Simulator, which
/// renders them in-process), the on-disk format (io::SequenceWriter / io::SequenceReader) and the
/// pipeline. Plain structs only: no behaviour that would tie io to the simulator.
///
/// Frames: W world, B base (body), L LiDAR, C camera (each camera has its own, e.g. C_rgb0).

#include <opencv2/core.hpp>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "semfuse/core/camera.hpp"
#include "semfuse/core/detection.hpp"
#include "semfuse/core/lidar_model.hpp"
#include "semfuse/core/point_cloud.hpp"
#include "semfuse/core/pose.hpp"
#include "semfuse/core/probabilities.hpp"
#include "semfuse/core/stamp.hpp"

namespace semfuse::data {

/// Calibration of one camera: intrinsics, distortion, size, extrinsic and nominal rate.
struct CameraCalibration {
  std::string name;                    ///< e.g. "rgb0", "rgb1", "thermal"
  SensorKind kind = SensorKind::kRgb;  ///< kRgb (colour, maybe with aligned depth) or kThermal
  bool has_depth = false;              ///< an aligned depth image exists for every frame
  PinholeCamera camera;                ///< intrinsics + plumb-bob distortion + image size
  Pose T_B_C;                          ///< camera frame C (x right, y down, z forward) in base B
  double rate_hz = 0.0;                ///< nominal frame rate
  double depth_max_m = 0.0;            ///< depth beyond this is reported as 0 (invalid)
};

/// Static calibration of a sensor rig: the LiDAR model and extrinsic, and the cameras.
struct RigCalibration {
  LidarModel lidar;
  Pose T_B_L;  ///< LiDAR frame L (x forward, y left, z up) in base B
  std::vector<CameraCalibration> cameras;

  /// Index of the camera with this name, if any.
  [[nodiscard]] std::optional<std::size_t> find_camera(const std::string& name) const {
    for (std::size_t i = 0; i < cameras.size(); ++i) {
      if (cameras[i].name == name) return i;
    }
    return std::nullopt;
  }
};

/// One LiDAR sweep. `cloud` holds the returns in the LiDAR frame at each point's own capture
/// time (stamp + time_offset_ns: the raw, motion-distorted scan, as a real sensor delivers it),
/// with intensity (remission in [0, 1]), ring and column. Points without a return are absent.
struct LidarScan {
  std::size_t index = 0;
  PointCloud cloud;
  std::vector<Label> gt_labels;  ///< ground-truth class per point (empty when unknown)
};

/// A ground-truth 2D box: the visible extent of one object instance of one class in one image.
struct GtBox {
  Box2f box;                         ///< pixels, [x0, x1) × [y0, y1)
  Label label = 0;                   ///< taxonomy class
  std::uint32_t instance_id = 0;     ///< object instance (stable over the sequence)
  std::uint32_t visible_pixels = 0;  ///< number of pixels of the instance in this image
};

/// One camera frame. Which images are filled depends on the camera kind and what was loaded:
/// rgb cameras: `image` (CV_8UC3, BGR) and, with depth, `depth_mm` (CV_16UC1, 0 = invalid);
/// thermal: `image` (CV_8UC1 after automatic gain control) and `thermal_raw` (CV_16UC1,
/// centi-Kelvin, i.e. T[K] = raw / 100 as FLIR's "TLinear" mode). `gt_labels` is CV_8UC1
/// taxonomy labels per pixel.
struct CameraFrame {
  std::size_t index = 0;
  std::string camera;
  Stamp stamp = 0;  ///< exposure time (mid-exposure; rolling shutter is not simulated)
  cv::Mat image;
  cv::Mat depth_mm;
  cv::Mat thermal_raw;
  cv::Mat gt_labels;
  std::vector<GtBox> gt_boxes;
};

/// One voxel of a ground-truth voxel map.
struct GtVoxel {
  std::int32_t ix = 0, iy = 0, iz = 0;  ///< integer voxel coordinates: floor(p_W / voxel_size)
  Label label = 0;                      ///< majority ground-truth class of the points inside
  std::uint32_t points = 0;             ///< number of LiDAR returns that fell into the voxel
};

/// A labelled voxel grid in the world frame, sorted by (ix, iy, iz).
struct GtVoxelMap {
  double voxel_size_m = 0.25;
  std::vector<GtVoxel> voxels;
};

}  // namespace semfuse::data
