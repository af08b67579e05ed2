# Yolo-FastestV2, COCO-80, ONNX export by hpc203 (licence unstated upstream: see SOURCE.md).
# Model files are found under the models root: --models-root DIR, else $SEMFUSE_MODELS_ROOT, else
# ../shared/data next to the repository.
name: yolo-fastestv2
description: Yolo-FastestV2 COCO-80 detector (dog-qiuqiu/Yolo-FastestV2), ONNX, fixed 352x352 input
task: detection
format: onnx
files:
  model: yolo_fastestv2_onnx/yolo-fastestv2-352.onnx
input:
  width: 352          # fixed by the exported graph (605 = 22*22 + 11*11 cells)
  height: 352
  channel_order: bgr  # hpc203's export: BGR, 1/255, no mean
  scale: 0.00392156862745098
  resize: stretch
classes:
  mapping: ../configs/mappings/coco80.yaml
  names_file: yolo_fastestv2_onnx/coco.names
detector:
  head: yolo_fastestv2
  score_threshold: 0.25
  nms_iou_threshold: 0.45
  anchors:            # pixels at the 352x352 input
    - {stride: 16, sizes_px: [[12.64, 19.39], [37.88, 51.48], [55.71, 138.31]]}
    - {stride: 32, sizes_px: [[126.91, 78.23], [131.57, 214.55], [279.92, 258.87]]}
