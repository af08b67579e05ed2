# Range-image segmenter for the Velodyne HDL-64E, 64x1024, trained on the semfuse simulator (RangeDSNet)
# Trained on simulated data only (tools/train, semfuse sim seeds 1 10 12 13 14 15 16 17 18 19 2 21 22 23 24 25 26 3 4 5 6 7 8 9); see MODEL_CARD.md next to
# this file for data, command, held-out accuracy and speed. Licence: same as the semfuse repository (trained from scratch here on simulated data, no third-party data or weights).
# The model file sits beside this manifest (files are looked up beside the manifest first, then
# under the models root).
name: rangeds-hdl64-64x1024
description: Range-image segmenter for the Velodyne HDL-64E, 64x1024, trained on the semfuse simulator (RangeDSNet)
task: lidar_segmentation
format: onnx
license: same as the semfuse repository (trained from scratch here on simulated data, no third-party data or weights)
files:
  model: rangeds-hdl64-64x1024.onnx
input:
  height: 64
  width: 1024
  # Statistics of the training scans (filled pixels): range, x, y, z, intensity.
  mean: [10.9117, 0.4179, -0.1880, -1.3944, 0.0000]
  std: [10.2481, 11.4518, 9.4864, 0.8940, 1.0000]
  intensity_scale: 0.0     # trained without intensity (channel 0): remission differs between sensors
projection:                # Velodyne HDL-64E, one row per beam, full turn (column 0 behind the sensor)
  row_mode: beam_table
  lidar: velodyne-hdl64
  ring_stride: 1
  min_range_m: 0.9
  max_range_m: 120.0
segmenter:
  outputs: logits
  back_projection: nearest
  knn_k: 3
  knn_window: 3
  knn_cutoff_m: 1.0
classes:
  mapping:
    name: rangeds-hdl64-64x1024-classes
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
