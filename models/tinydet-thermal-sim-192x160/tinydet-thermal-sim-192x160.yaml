# Tiny thermal detector (person, bicycle, car, truck), 192x160 input, NanoDet-style GFL heads at strides 8/16, trained on the semfuse simulator
# Trained on simulated frames only (tools/train, semfuse sim seeds 1 10 12 13 14 15 16 17 18 19 2 21 22 23 24 25 26 3 4 5 6 7 8 9); see
# MODEL_CARD.md next to this file for data, command, held-out accuracy and speed. Licence: same as the semfuse repository (trained from scratch here on simulated data, no third-party data or weights).
# The model file sits beside this manifest (files are looked up beside the manifest first, then
# under the models root).
name: tinydet-thermal-sim-192x160
description: Tiny thermal detector (person, bicycle, car, truck), 192x160 input, NanoDet-style GFL heads at strides 8/16, trained on the semfuse simulator
task: detection
format: onnx
license: same as the semfuse repository (trained from scratch here on simulated data, no third-party data or weights)
files:
  model: tinydet-thermal-sim-192x160.onnx
input:
  width: 192
  height: 160
  channel_order: bgr
  scale: 0.00392156862745098
  mean: [0.6022, 0.6022, 0.6022]     # B, G, R of the training frames (0..1)
  std: [0.2964, 0.2964, 0.2964]
  resize: stretch
classes:
  mapping:
    name: tinydet-thermal-sim-192x160-classes
    native_classes: [person, bicycle, car, truck]
    mapping:
      person: person
      bicycle: bicycle
      car: car
      truck: truck
detector:
  head: nanodet
  strides: [8, 16]
  reg_max: 7
  score_threshold: 0.3
  nms_iou_threshold: 0.5
  tile_wide_images: false
