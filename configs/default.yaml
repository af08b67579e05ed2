# semfuse pipeline configuration: every field with its default. `semfuse run --config FILE` reads
# a file like this one; any field may be left out (the default below applies), except that a file
# without `perception` gets `simulated`, one without `models` names no network, and
# cloud_fusion.pooling / fuse_detections default to the paper's linear / true: write them out.
# `semfuse demo` and `semfuse run` without --config on simulator data use this file.
# Unknown keys, wrong types and out-of-range values are errors that name the file, line and key.
# Paths are relative to this file's folder (model manifests also to the repository root).

taxonomy: ""            # taxonomy YAML; "" = built-in configs/taxonomy/uav15.yaml
format: ""              # dataset format: semfuse | kitti-object | kitti-odometry | semantic-kitti;
                        # "" = detected from the folder layout (or --format)
perception: models      # models: the networks below; simulated: the simulator's error models on
                        #   the data's ground truth (an ablation; sequences of `semfuse sim` only)
sim_perception: ""      # YAML with the simulated perception's parameters; "" = simulator defaults

models:                 # the networks (perception: models); "" = that model is not used. These are
                        # the compact networks trained on the simulator for the built-in scene's
                        # sensors (OS0-128, 848x480 RGB, 640x512 thermal; models/NAME/MODEL_CARD.md).
                        # `semfuse run` without --config on data from other sensors uses
                        # configs/real-networks.yaml instead.
  models_root: ""       # where model files live; "" = --models-root, $SEMFUSE_MODELS_ROOT,
                        #   else ../shared/data next to the repository
  lidar_segmenter: models/rangeds-os0-128x512/rangeds-os0-128x512.yaml  # range-image network
  image_segmenter: models/imageds-sim-384x224/imageds-sim-384x224.yaml  # run at 448x256 (224x128: lighter)
  rgb_detector: models/tinydet-sim-224x128/tinydet-sim-224x128.yaml  # boxes on the overlays, ROS
  thermal_detector: models/tinydet-thermal-sim-192x160/tinydet-thermal-sim-192x160.yaml
                        # ("" = the RGB detector also on thermal images: the RGB-trained one found
                        #   0 of 6 people and 0 of 19 cars in 10 thermal frames of seed 11 with 34
                        #   false boxes; this one 5 of 6 and 14 of 19, 2 false: MODEL_CARD.md)
  threads: 1            # inference threads per network (OpenCV DNN), 1..64

modules:                # which stages run (the paper's Table II combinations); --modules overrides
  lidar_segmentation: true
  image_segmentation: true
  rgb_detection: true
  thermal_detection: true
  cloud_fusion: true    # eq. 1-3 per LiDAR scan
  image_fusion: true    # eq. 4-5 per RGB frame
  map: true             # semantic voxel map (eq. 6-13)

runtime:
  realtime: false       # false: offline, every message processed, deterministic results;
                        # true: paced by the data's timestamps, a stage that falls behind drops
                        #   its oldest input (counted as drops)
  realtime_speed: 1.0   # replay speed in real-time mode (0.01..100)
  queue_capacity: 4     # offline queue length in front of each perception stage (1..1024)
  realtime_queue_capacity: 1  # real-time queue length (1 = always the freshest input)
  threads: 2            # 1: all stages in turn on one thread; >= 2: one thread per stage (pipelining)
  stage_threads: 1      # threads inside cloud fusion, image fusion and the map (1..64)
  image_tolerance_s: 0.1   # largest |image stamp - scan mid-time| to fuse an image with a scan
                           # (also thermal boxes with an RGB frame); 0.1 s = one LiDAR sweep
  sensor_timeout_s: 1.0    # a camera silent this long is reported once (fusion goes on without it)
  cameras: []           # camera names to use; [] = all cameras of the data
  max_scans: 0          # stop after this many LiDAR scans (0 = all)

cloud_fusion:           # paper eq. 1-3 (see docs/cloud-fusion.md)
  w_img: 0.5            # eq. 2 image weight (0..1), the paper's (and the built-in default)
  class_w_img: {}       # per-class eq. 2 image weights, e.g. {person: 0.8, object: 0.7, pole: 0.4}
                        #   (others: w_img). Off here: on the validation seeds 20 / 27 / 28 those
                        #   (w_c = IoU_img / (IoU_img + IoU_lidar) there) gave fused-FoV mIoU 79.62 /
                        #   73.12 / 78.56 against 79.19 / 72.88 / 79.12, no gain overall (person
                        #   24.6 / 30.1 / 45.2 against 19.8 / 30.4 / 41.1)
  pooling: log_linear   # eq. 2: linear (the paper's, built-in default) | log_linear:
                        #   c ∝ c_lidar^(1 − w_img)·c_img^w_img. On the validation seed 20 with the
                        #   default networks: fused-FoV mIoU 79.6 against 78.5 linear (w_img 0.5;
                        #   0.3 / 0.7: 77.7 / 79.7 log-linear, 76.5 / 77.9 linear)
  camera_combination: mean   # mean | sequential: several cameras seeing one point
  fuse_detections: false     # eq. 3; built-in default true. Off for the default networks:
                             #   tinydet's boxes cost 9 fused-FoV mIoU on the validation seed 20;
                             #   with the thermal detector trained on thermal frames still 4.5 /
                             #   4.8 / 3.1 on seeds 20 / 27 / 28 (person 18.9 -> 16.2 on 20)
  foreground_clustering: true  # only the foreground depth cluster of a box takes the detection
  foreground_quantile: 0.25    # depth quantile whose cluster is the foreground
  depth_gap_m: 0.5             # depth gap that splits clusters
  ground_test: false           # drop low in-box points (ground) before clustering
  ground_margin_m: 0.2
  occlusion: true              # z-buffer test: hidden points take nothing from that camera
  occlusion_cell_px: 8
  occlusion_tolerance_m: 0.3
  occlusion_tolerance_fraction: 0.02
  min_range_m: 0.3
  max_range_m: 200.0
  min_depth_m: 0.1
  motion_compensation: true    # eq. 1 per time bin
  time_bins_per_scan: 1024
  validate_probabilities: false

image_fusion:           # paper eq. 4-5 (see docs/image-fusion.md)
  temporal_smoothing: true     # eq. 4 with the taxonomy's per-class alpha
  warp: depth                  # none | depth: backward warp of the previous fused image
  max_time_gap_s: 0.5          # a larger gap between frames resets the temporal state
  min_depth_m: 0.3
  max_depth_m: 40.0
  depth_consistency_rel: 0.1
  warp_invalid_depth_at_infinity: true
  detection_fusion: false      # eq. 5 (RGB and thermal boxes); built-in default true. Off for the
                               #   default networks: on the validation seeds 20 / 27 / 28 the fused
                               #   image's mIoU is 70.6 / 70.6 / 75.6 without boxes, 66.9 / 66.0 /
                               #   72.0 with both detectors' boxes (foreground only), 69.7 / 70.4 /
                               #   75.1 with the thermal ones alone: the segmentation already finds
                               #   the cars, the boxes add false positives (label flips 2x as well)
  foreground_clustering: true  # with detection_fusion: a box only on its depth foreground
  foreground_quantile: 0.25    #   (cloud fusion's Fig. 7 on the depth image; +0.2-0.4 mIoU above)
  depth_gap_m: 0.5
  storage: uint8               # uint8 | uint16 | float32: temporal state precision
  output_probabilities: false  # the fused float image in FusedFrame::fused (built-in true): no
                               #   semfuse sink reads it (they take the labels), 6 MB per frame

map:                    # paper eq. 6-13 (see docs/map.md)
  voxel_size_m: 0.25
  mode: both            # infinite | window | both (window, and scans leaving it fold into infinite)
  window_scans: 10      # per-voxel window of the last n scans (1..255)
  window_seconds: 0.0   # > 0: scans older than this also leave the window
  outside_horizon: free # free | report_empty
  clamp: false          # clamp log-probabilities so the map can follow change
  clamp_min_probability: 0.001
  observation_weight:   # tempered Bayes: each point's log-probabilities times w in [min_weight, 1]
    enabled: true
    full_range_m: 10    # w = 1 up to this range, then (full_range_m / range)^range_exponent
    range_exponent: 2
    without_camera: 0.3 # times this where no camera contributed to the point
    min_weight: 0.05

output:                 # what `semfuse run` writes into --out
  clouds: true          # clouds/<frame>.ply (binary LE: x y z, label, red green blue, confidence)
  clouds_every: 1       # every n-th scan
  cloud_probabilities: false  # add prob_<class> float properties
  images: true          # images/<camera>/<frame>_overlay.png and _labels.png
  images_every: 1
  map: true             # map.ply, map.semfuse-map, map_topdown.png
  report: true          # report.md, metrics.json, timing.png

eval:                   # against the data's ground truth (simulated sequences, SemanticKITTI)
  enabled: true
  flip_pixel_stride: 2  # label-flip rate on every n-th pixel (1..64)
  image_every: 1        # evaluate every n-th image
