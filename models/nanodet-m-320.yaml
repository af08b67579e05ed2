# NanoDet-m, COCO-80, ONNX export by hpc203 of RangiLyu/nanodet (Apache-2.0 upstream; the export
# repository has no licence file: see SOURCE.md).
# Model files are found under the models root: --models-root DIR, else $SEMFUSE_MODELS_ROOT, else
# ../shared/data next to the repository.
name: nanodet-m-320
description: NanoDet-m COCO-80 detector (GFL heads, strides 8/16/32), ONNX, fixed 320x320 input
task: detection
format: onnx
files:
  model: nanodet_m_onnx/nanodet_m_320.onnx
input:
  width: 320          # fixed by the exported graph
  height: 320
  channel_order: bgr
  scale: 1.0
  mean: [103.53, 116.28, 123.675]
  std: [57.375, 57.12, 58.395]
  resize: stretch
classes:
  mapping: ../configs/mappings/coco80.yaml
  names_file: nanodet_m_onnx/coco.names
detector:
  head: nanodet
  strides: [8, 16, 32]
  reg_max: 7
  score_threshold: 0.3
  nms_iou_threshold: 0.5
