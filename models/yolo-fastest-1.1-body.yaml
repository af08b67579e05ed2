# Yolo-Fastest v1.1 "body": a one-class person detector (Darknet cfg + weights; public domain, see
# the data folder's SOURCE.md). Useful for thermal people. Model files are found under the models
# root: --models-root DIR, else $SEMFUSE_MODELS_ROOT, else ../shared/data next to the repository.
name: yolo-fastest-1.1-body
description: Yolo-Fastest 1.1 person-only ("body") detector, Darknet
task: detection
format: darknet
files:
  model: yolo_fastest_coco/yolo-fastest-1.1_body.weights
  config: yolo_fastest_coco/yolo-fastest-1.1_body.cfg
input:
  width: 640          # pixel budget; the shape follows each image (adapt_input_to_aspect)
  height: 512
  channel_order: rgb
  scale: 0.00392156862745098
  resize: stretch
classes:
  names_file: yolo_fastest_coco/body.names
  mapping:
    name: yolo-fastest-body
    native_classes: [body]
    mapping: {body: person}
detector:
  head: yolo_darknet
  score_threshold: 0.25
  nms_iou_threshold: 0.45
  adapt_input_to_aspect: true
