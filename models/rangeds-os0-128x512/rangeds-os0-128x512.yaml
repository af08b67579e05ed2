# Range-image segmenter for the Ouster OS0-128, 128x512, trained on the semfuse simulator (RangeDSNet)
# Trained on simulated data only (tools/train, semfuse sim seeds 1 10 12 13 14 15 16 17 18 19 2 21 22 23 24 25 26 3 4 5 6 7 8 9); see MODEL_CARD.md next to
# this file for data, command, held-out accuracy and speed. Licence: same as the semfuse repository (trained from scratch here on simulated data, no third-party data or weights).
# The model file sits beside this manifest (files are looked up beside the manifest first, then
# under the models root).
name: rangeds-os0-128x512
description: Range-image segmenter for the Ouster OS0-128, 128x512, trained on the semfuse simulator (RangeDSNet)
task: lidar_segmentation
format: onnx
license: same as the semfuse repository (trained from scratch here on simulated data, no third-party data or weights)
files:
  model: rangeds-os0-128x512.onnx
input:
  height: 128
  width: 512
  # Statistics of the training scans (filled pixels): range, x, y, z, intensity.
  mean: [21.2016, -0.2995, -1.0066, -7.2203, 0.1964]
  std: [10.0939, 16.0444, 14.4959, 5.5342, 0.1102]
  intensity_scale: 1.0     # simulator / Ouster remission 0..1
projection:                # Ouster OS0-128, one row per beam, full turn (column 0 behind the sensor)
  row_mode: beam_table
  lidar: os0-128
  ring_stride: 1
  min_range_m: 0.3
  max_range_m: 50.0
segmenter:
  outputs: logits
  back_projection: knn
  knn_k: 3
  knn_window: 3
  knn_cutoff_m: 1.0
classes:
  mapping:
    name: rangeds-os0-128x512-classes
    native_classes: [building, road, sidewalk, terrain, vegetation, person, bicycle, car, truck, barrier, pole, traffic-sign, object]
    mapping:
      building: building
      road: road
      sidewalk: sidewalk
      terrain: terrain
      vegetation: vegetation
      person: person
      bicycle: bicycle
      car: car
      truck: truck
      barrier: barrier
      pole: pole
      traffic-sign: traffic-sign
      object: object
