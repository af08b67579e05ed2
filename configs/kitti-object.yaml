# KITTI object layout (velodyne/*.bin, image_2/*.png, calib/*.txt): paint each scan with the RGB
# segmentation (ENet, Cityscapes) and the detector's boxes (Yolo-Fastest 1.1 at 832x256), the
# PointPainting-style use. No LiDAR network is needed. Models come from ../shared/data (or
# --models-root / $SEMFUSE_MODELS_ROOT).
#   semfuse run --config configs/kitti-object.yaml --data KITTI/training --out OUT
format: kitti-object
perception: models
models:
  image_segmenter: models/enet-cityscapes.yaml
  rgb_detector: models/yolo-fastest-1.1.yaml
modules:
  lidar_segmentation: false
  image_segmentation: true
  rgb_detection: true
  thermal_detection: false
  cloud_fusion: true
  image_fusion: false   # single frames: no temporal smoothing
  map: false            # frames are independent (identity trajectory)
runtime:
  image_tolerance_s: 0.1
cloud_fusion:
  w_img: 1.0            # no LiDAR probabilities: the image decides
  fuse_detections: true
  foreground_clustering: true
  depth_gap_m: 0.5      # measured on KITTI cars: 0.5 m separates foreground better than 1.0 m
  ground_test: true     # false car on the road continuous with the wheels
  occlusion: true
  occlusion_cell_px: 4  # HDL-64 in a 1242x375 image: beams are ~3-4 px apart
output:
  clouds: true
  images: true
  map: false
eval:
  enabled: false
