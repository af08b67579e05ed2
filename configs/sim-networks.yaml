# The built-in scene's sensors with the compact networks trained on the simulator (tools/train):
# RangeDSNet for the OS0-128, ImageDSNet for the RGB cameras, TinyDet for RGB boxes, and
# Yolo-Fastest-XL (trained on real thermal images, ../shared/data) for thermal boxes.
#   semfuse demo --perception models --config configs/sim-networks.yaml --out DIR
#   semfuse run --config configs/sim-networks.yaml --data SEQ --out DIR
# Every other field keeps its default (configs/default.yaml documents them).
perception: models
models:
  lidar_segmenter: models/rangeds-os0-128/rangeds-os0-128.yaml
  image_segmenter: models/imageds-sim-224x128/imageds-sim-224x128.yaml
  rgb_detector: models/tinydet-sim-224x128/tinydet-sim-224x128.yaml
  thermal_detector: models/yolo-fastest-1.1-xl-thermal.yaml
