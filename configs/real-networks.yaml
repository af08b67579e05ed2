# Networks for real data from other sensors (KITTI-like cameras, own recordings): ENet
# (Cityscapes) for RGB segmentation, Yolo-Fastest 1.1 (COCO) for boxes in RGB images and
# Yolo-Fastest 1.1-XL with the thermal settings for boxes in 8-bit thermal images (on held-out
# RoadScene frames it finds 16 of 22 people, Yolo-Fastest 1.1 12: tools/train/evaluate_thermal.py,
# test RealModels.ThermalManifestFindsMostPeopleInHeldOutRoadSceneFrames); no LiDAR network
# (range-image networks are tied to one sensor geometry: see configs/kitti-object.yaml and
# configs/semantickitti.yaml for KITTI's HDL-64).
# `semfuse run` without --config uses this file for data that is not from the simulator (the
# simulator's own sensors get configs/default.yaml). Model files come from the models root
# (../shared/data, --models-root or $SEMFUSE_MODELS_ROOT). Every other field keeps its default.
perception: models
models:
  image_segmenter: models/enet-cityscapes.yaml
  rgb_detector: models/yolo-fastest-1.1.yaml
  thermal_detector: models/yolo-fastest-1.1-xl-thermal.yaml
