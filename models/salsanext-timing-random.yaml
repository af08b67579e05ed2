# SalsaNext architecture (SemanticKITTI contract) with RANDOM weights, for timing and for
# exercising `semfuse segment-scan` only: its labels are meaningless. No trained LiDAR model is in
# ../shared/data; put a trained SalsaNext / RangeNet++ ONNX export (input 1x5x64xW: range, x, y,
# z, intensity; output 1x20x64xW) in place of files.model to get real labels.
# Generate the file with: /usr/bin/python3 scripts/make_timing_models.py build/timing-models
# and run with --models-root build (files are relative to the models root).
name: salsanext-timing-random
description: SalsaNext 64x512, random weights (timing only, NOT a trained model)
task: lidar_segmentation
format: onnx
files:
  model: timing-models/salsanext_64x512.onnx
input:
  height: 64
  width: 512
  # SemanticKITTI training statistics (RangeNet++ / SalsaNext arch_cfg): range, x, y, z, remission.
  # For another sensor measure z and intensity on your own scans: `semfuse lidar-stats`.
  mean: [12.12, 10.88, 0.23, -1.04, 0.21]
  std: [12.32, 11.47, 6.91, 0.86, 0.16]
  intensity_scale: 1.0     # KITTI reflectance is 0..1 already; 8-bit sensors: 0.00392
# No 'projection': the sensor given to segment-scan decides (HDL-64: one row per beam; OS0-128:
# two beams per row, as the paper subsamples to 64x512).
segmenter:
  outputs: probabilities   # the export ends in a softmax
  back_projection: knn     # RangeNet++ post-processing: vote of the 5 nearest in range, 5x5 window
  knn_k: 5
  knn_window: 5
  knn_cutoff_m: 1.0
classes:
  mapping:
    name: semantickitti20
    native_classes: [unlabeled, car, bicycle, motorcycle, truck, other-vehicle, person, bicyclist,
                     motorcyclist, road, parking, sidewalk, other-ground, building, fence,
                     vegetation, trunk, terrain, pole, traffic-sign]
    mapping:
      unlabeled: unlabeled
      car: car
      bicycle: bicycle
      motorcycle: bicycle
      truck: truck
      other-vehicle: truck
      person: person
      bicyclist: person      # the rider, as Cityscapes' rider
      motorcyclist: person
      road: road
      parking: road
      sidewalk: sidewalk
      other-ground: terrain
      building: building
      fence: barrier
      vegetation: vegetation
      trunk: vegetation
      terrain: terrain
      pole: pole
      traffic-sign: traffic-sign
