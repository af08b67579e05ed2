# ESPNet (Mehta et al., ECCV 2018), p=2 q=3, trained on Cityscapes (19 classes + background),
# ONNX export of the authors' decoder weights at 512x256 for OpenCV 4.6 (see the data folder's
# SOURCE.md). Code MIT (sacmehta/ESPNet); trained on Cityscapes: non-commercial research use only.
# It was trained at 1024x512; 512x256 is 4x fewer pixels (faster, coarser).
# Model files are found under the models root: --models-root DIR, else $SEMFUSE_MODELS_ROOT, else
# ../shared/data next to the repository.
name: espnet-p2q3-512x256
description: ESPNet p=2 q=3 Cityscapes (19 classes + background), ONNX, 512x256 input
task: image_segmentation
format: onnx
files:
  model: espnet_cityscapes_onnx/espnet_p2q3_512x256_opset11.onnx
input:
  width: 512          # fixed by the exported graph
  height: 256
  # As trained (test/VisualizeResults.py): BGR 0..255, per channel (x - mean) / std with the
  # Cityscapes statistics (BGR order), THEN divided by 255 again. Here value = (x * scale - mean) /
  # std, so scale 1, the same means, and std = std * 255:
  #   mean [72.3923, 82.9089, 73.1584], std [45.3192, 46.1529, 44.9148] * 255
  channel_order: bgr
  scale: 1.0
  mean: [72.3923111, 82.90893555, 73.15840149]
  std: [11556.40148, 11768.98773, 11453.28243]
  resize: stretch     # measured on KITTI (docs/perception.md): stretch beats letterbox here
segmenter:
  outputs: logits
classes:
  mapping: ../configs/mappings/cityscapes19-background.yaml
