# Yolo-Fastest v1.1-XL, COCO-80, settings for 8-bit thermal images (gray or 3 equal channels): the
# COCO model fires on LWIR people (checked on RoadScene / FLIR ADAS frames); a larger pixel budget
# (640x448 = 287k px: 608x480 for 5:4 frames, 608x448 for 4:3) and a lower threshold find the small, low-contrast
# ones. (Darknet cfg + weights; public domain, see the data folder's SOURCE.md).
# Model files are found under the models root: --models-root DIR, else $SEMFUSE_MODELS_ROOT, else
# ../shared/data next to the repository.
name: yolo-fastest-1.1-xl-thermal
description: Yolo-Fastest 1.1-XL COCO-80 tuned for 8-bit thermal (LWIR) images - larger input, lower threshold
task: detection
format: darknet
files:
  model: yolo_fastest_coco/yolo-fastest-1.1-xl.weights
  config: yolo_fastest_coco/yolo-fastest-1.1-xl.cfg
input:
  # Pixel budget 640x448; the shape follows each image (adapt_input_to_aspect): 608x480 for a
  # 640x512 frame, 608x448 for 4:3. --input-size WxH fixes it instead.
  width: 640
  height: 448
  channel_order: rgb
  scale: 0.00392156862745098   # 1/255, no mean / std
  resize: stretch              # Darknet trains with stretched (not letterboxed) inputs
classes:
  mapping: ../configs/mappings/coco80.yaml   # relative to this manifest
  names_file: yolo_fastest_coco/coco.names   # checked against the mapping's native_classes
detector:
  head: yolo_darknet
  score_threshold: 0.2
  nms_iou_threshold: 0.45
  adapt_input_to_aspect: true
