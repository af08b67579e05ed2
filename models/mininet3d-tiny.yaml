# 3D-MiniNet-tiny (Alonso et al., RA-L 2020), trained on SemanticKITTI (20 classes), the full turn:
# 64x2048 spherical projection of an HDL-64 scan, ONNX prepared for OpenCV 4.6 (see the data
# folder's SOURCE.md). Code MIT (lidar-bonnetal / 3D-MiniNet); the weights are trained on
# SemanticKITTI (CC BY-NC-SA): non-commercial use only.
# Model files are found under the models root: --models-root DIR, else $SEMFUSE_MODELS_ROOT, else
# ../shared/data next to the repository.
# The cameras' field of view only, at a quarter of the cost: models/mininet3d-tiny-fov.yaml.
name: mininet3d-tiny
description: 3D-MiniNet-tiny SemanticKITTI LiDAR segmenter, 64x2048 full turn, 11-channel window input
task: lidar_segmentation
format: onnx
files:
  model: mininet3d_tiny_semantickitti/3dmininet_tiny_64x2048_opset11.onnx
input:
  height: 64
  width: 2048
  # 'proj' [1,11,64,2048] + 'points' [1,11,16,8192]: (range, x, y, z, remission) normalised with
  # the training statistics below (arch_cfg.yaml img_means / img_stds), the same relative to the
  # mean of each 4x4 window, and |xyz relative| (src/semfuse/perception/mininet_input.hpp).
  encoding: mininet11
  mean: [12.12, 10.88, 0.23, -1.04, 0.21]   # range, x, y, z, remission
  std: [12.32, 11.47, 6.91, 0.86, 0.16]
  intensity_scale: 1.0     # KITTI reflectance is 0..1 as in training
projection:                # exactly as trained (lidar-bonnetal laserscan.py, arch_cfg.yaml)
  row_mode: uniform_elevation
  fov_up_deg: 3.0
  fov_down_deg: -25.0
  azimuth_left_deg: 180.0  # column 0 behind the sensor, clockwise: the full turn
  azimuth_right_deg: -180.0
  min_range_m: 0.01        # the parser keeps every point
  max_range_m: 500.0
  trained_lidar: velodyne-hdl64   # other sensors are refused (src/semfuse/perception/lidar_geometry.hpp)
segmenter:
  outputs: probabilities   # the export ends in a softmax ('prob')
  back_projection: knn     # RangeNet++-style clean-up for points that lost their pixel (measured
  knn_k: 5                 # in docs/perception.md)
  knn_window: 5
  knn_cutoff_m: 1.0
classes:
  mapping: ../configs/mappings/semantickitti20.yaml
