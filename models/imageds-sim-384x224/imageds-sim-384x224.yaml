# RGB segmenter trained at 384x224 on the semfuse simulator (ImageDSNet), run at 448x256
# Trained on simulated frames only (tools/train, semfuse sim seeds 1 10 12 13 14 15 16 17 18 19 2 21 22 23 24 25 26 3 4 5 6 7 8 9); see
# MODEL_CARD.md next to this file for data, command, held-out accuracy and speed. Licence: same as the semfuse repository (trained from scratch here on simulated data, no third-party data or weights).
# The model file sits beside this manifest (files are looked up beside the manifest first, then
# under the models root).
name: imageds-sim-384x224
description: RGB segmenter trained at 384x224 on the semfuse simulator (ImageDSNet), run at 448x256
task: image_segmentation
format: onnx
license: same as the semfuse repository (trained from scratch here on simulated data, no third-party data or weights)
files:
  model: imageds-sim-384x224.onnx
input:
  # The network is fully convolutional: trained at 384x224 (crops of 224x128), it runs at
  # 448x256 (people 1.17x larger in its input). On the validation seeds 20 / 27 / 28 (semfuse
  # demo, 20 s, configs/default.yaml) fused-FoV mIoU 79.88 / 74.63 / 80.29 against 79.19 / 72.88
  # / 79.12 at 384x224, person 22.5 / 35.4 / 47.8 against 19.8 / 30.4 / 41.1. 512x288 is better
  # still (80.32 / 75.85 / 81.09) but its stage is 2.0x that of 384x224 (16 ms, time_stage), too
  # close to the 20 ms budget on a loaded 2-core machine; 448x256 is 1.5x (12.4 ms).
  width: 448
  height: 256
  channel_order: bgr
  scale: 0.00392156862745098
  mean: [0.4656, 0.4895, 0.4705]     # B, G, R of the training frames (0..1)
  std: [0.1619, 0.1489, 0.1406]
  resize: stretch
segmenter:
  outputs: logits
  output_width_px: 424   # probabilities at 424x240 (network output 224x128, bilinear)
classes:
  mapping:
    name: imageds-sim-384x224-classes
    native_classes: [building, road, sidewalk, terrain, vegetation, sky, person, bicycle, car, truck, barrier, pole, traffic-sign, object]
    mapping:
      building: building
      road: road
      sidewalk: sidewalk
      terrain: terrain
      vegetation: vegetation
      sky: sky
      person: person
      bicycle: bicycle
      car: car
      truck: truck
      barrier: barrier
      pole: pole
      traffic-sign: traffic-sign
      object: object
