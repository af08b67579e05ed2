# Yolo-Fastest v1.1, COCO-80 (Darknet cfg + weights; public domain, see the data folder's SOURCE.md).
# Model files are found under the models root: --models-root DIR, else $SEMFUSE_MODELS_ROOT, else
# ../shared/data next to the repository.
name: yolo-fastest-1.1
description: Yolo-Fastest 1.1 COCO-80 detector (dog-qiuqiu/Yolo-Fastest), Darknet, 0.25 BFLOPs at 320x320
task: detection
format: darknet
files:
  model: yolo_fastest_coco/yolo-fastest-1.1.weights
  config: yolo_fastest_coco/yolo-fastest-1.1.cfg
input:
  # Fully convolutional: any multiple of 32. With detector.adapt_input_to_aspect the input keeps
  # this pixel budget (832x256 = 213k px) but takes each image's aspect ratio: 832x256 for KITTI's
  # 3.3:1 frames (finds every moderate car that 608x608 finds at a third of the time), 512x416 for
  # a 640x512 thermal frame. --input-size WxH fixes it instead.
  width: 832
  height: 256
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
