# 3D-MiniNet-tiny (SemanticKITTI, 20 classes) on the columns KITTI's front cameras see: the same
# trained weights exported at 64x512 and fed the 90 deg in front of the sensor (azimuth +45..-45,
# the 2048-columns-per-turn resolution it was trained at), a quarter of the full pass's cost.
# KITTI's colour camera 2 covers about +-41 deg. Points outside the window get no LiDAR label
# (uniform probabilities: the cameras decide there, or they stay unknown).
# The ONNX is generated from the PyTorch state dicts in ../shared/data by
#   /usr/bin/python3 scripts/export_mininet3d.py --width 512
# which the build runs (target mininet3d_fov_export) when python3-torch, python3-onnx and
# python3-opencv are installed; it checks the rebuilt network against the shipped 64x2048 ONNX and
# the export in OpenCV against torch, and writes build/models/ (the generated-models root).
# Licence: as models/mininet3d-tiny.yaml (weights trained on SemanticKITTI: non-commercial).
name: mininet3d-tiny-fov
description: 3D-MiniNet-tiny SemanticKITTI LiDAR segmenter, front 90 deg (64x512 of the 64x2048 turn)
task: lidar_segmentation
format: onnx
files:
  model: mininet3d_tiny_semantickitti/3dmininet_tiny_64x512_opset11.onnx
input:
  height: 64
  width: 512
  encoding: mininet11
  mean: [12.12, 10.88, 0.23, -1.04, 0.21]   # range, x, y, z, remission
  std: [12.32, 11.47, 6.91, 0.86, 0.16]
  intensity_scale: 1.0
projection:
  row_mode: uniform_elevation
  fov_up_deg: 3.0
  fov_down_deg: -25.0
  azimuth_left_deg: 45.0   # 512 columns over 90 deg = 2048 over 360 deg, window-aligned with the
  azimuth_right_deg: -45.0 # full pass (its column 768 is this one's column 0)
  min_range_m: 0.01
  max_range_m: 500.0
  trained_lidar: velodyne-hdl64
segmenter:
  outputs: logits          # this export ends at the head; the softmax runs in C++
  back_projection: knn
  knn_k: 5
  knn_window: 5
  knn_cutoff_m: 1.0
classes:
  mapping: ../configs/mappings/semantickitti20.yaml
