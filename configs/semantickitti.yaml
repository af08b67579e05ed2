# KITTI odometry / SemanticKITTI sequences (velodyne/*.bin [+ labels/*.label, image_2/, calib.txt,
# times.txt, poses.txt]): the LiDAR network (3D-MiniNet-tiny, trained on SemanticKITTI) on every
# scan, fused with the colour camera's segmentation and detector boxes where a sequence ships
# image_2/ and calib.txt; against the .label files the report gives lidar_only (the network
# alone) and fused (after the cameras) per class. Without images the fused cloud is the LiDAR
# network's. Models come from ../shared/data (or --models-root / $SEMFUSE_MODELS_ROOT).
#   semfuse run --config configs/semantickitti.yaml --data SEQUENCES/08 --out OUT
# Licences: KITTI and SemanticKITTI are CC BY-NC-SA, Cityscapes non-commercial (the networks'
# training data): research use only.
perception: models
models:
  lidar_segmenter: models/mininet3d-tiny.yaml   # full turn: the labels cover 360 deg
  image_segmenter: models/espnet-p2q8-512x256.yaml
  rgb_detector: models/yolo-fastest-1.1.yaml
modules:
  lidar_segmentation: true
  image_segmentation: true
  rgb_detection: true
  thermal_detection: false
  cloud_fusion: true
  image_fusion: false   # frames fused one by one
  map: true             # poses.txt gives the trajectory (identity without it)
runtime:
  image_tolerance_s: 0.1
  threads: 2
cloud_fusion:
  w_img: 0.5            # eq. 2: LiDAR network and camera weighted equally
  fuse_detections: true
  foreground_clustering: true
  depth_gap_m: 0.5
  ground_test: true
  occlusion: true
  occlusion_cell_px: 4
output:
  clouds: true
  images: true
  map: true
eval:
  enabled: true
