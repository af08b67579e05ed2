# ENet trained on Cityscapes (e-lab/ENet-training fork by matsuren), Torch7 .net patched to load in
# OpenCV (CudaLong -> Long). Licence: CC BY-NC 4.0, non-commercial (see the data folder's SOURCE.md).
# A smoke-test segmenter: right on Cityscapes-like frames, only fair on KITTI.
# Model files are found under the models root: --models-root DIR, else $SEMFUSE_MODELS_ROOT, else
# ../shared/data next to the repository.
name: enet-cityscapes
description: ENet Cityscapes (20 classes incl. Unlabeled), Torch7, 1024x512 input
task: image_segmentation
format: torch7
files:
  model: enet_cityscapes_torch/model-best.cpu.net
input:
  width: 1024         # the only size that works (at 640x320 every pixel comes out as class 3)
  height: 512
  channel_order: rgb  # BGR input also gives class 3 everywhere
  scale: 0.00392156862745098
  # Letterbox keeps KITTI's 3.3:1 frames undistorted (ENet was trained on 2:1 Cityscapes).
  resize: letterbox
  pad_value: 114
segmenter:
  outputs: logits
  # Per-channel colour transfer to Cityscapes' statistics (mean / std of its training images,
  # RGB, 0..255) before the network. Share of the LiDAR points inside labelled 3D car boxes of
  # KITTI 000000-000002 (66 points) whose pixel comes out "car": stretch 11 %, stretch + matching
  # 88 %, letterbox 79 %, letterbox + matching 98 % (this setting).
  match_color_statistics:
    mean_rgb: [73.16, 82.91, 72.39]
    std_rgb: [44.91, 46.15, 45.32]
classes:
  names_file: enet_cityscapes_torch/enet-classes.txt
  mapping:
    name: enet-cityscapes20
    native_classes: [Unlabeled, Road, Sidewalk, Building, Wall, Fence, Pole, TrafficLight,
                     TrafficSign, Vegetation, Terrain, Sky, Person, Rider, Car, Truck, Bus, Train,
                     Motorcycle, Bicycle]
    mapping:   # as configs/mappings/cityscapes19.yaml, plus Unlabeled
      Unlabeled: unlabeled
      Road: road
      Sidewalk: sidewalk
      Building: building
      Wall: building
      Fence: barrier
      Pole: pole
      TrafficLight: traffic-sign
      TrafficSign: traffic-sign
      Vegetation: vegetation
      Terrain: terrain
      Sky: sky
      Person: person
      Rider: person
      Car: car
      Truck: truck
      Bus: truck
      Train: truck
      Motorcycle: bicycle
      Bicycle: bicycle
