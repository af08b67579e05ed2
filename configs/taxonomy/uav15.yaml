# semfuse default taxonomy: 15 classes covering the paper's (Bultmann et al. 2021, Fig. 5e).
# Order defines the label index. Fields per class:
#   name             unique class name
#   color            [r, g, b] 0-255, used for overlays, PLY colours and map renders
#   smoothing_alpha  per-class weight alpha of paper eq. 4 in [0, 1]: large = follow the current
#                    frame (dynamic classes), small = smooth strongly (static structure)
#   dynamic          potentially moving object (optional, default false)
#   ignore_in_eval   excluded from IoU / mIoU (optional, default false)
name: uav15
classes:
  - {name: building,      color: [70, 70, 70],    smoothing_alpha: 0.3}
  - {name: road,          color: [128, 64, 128],  smoothing_alpha: 0.3}
  - {name: sidewalk,      color: [244, 35, 232],  smoothing_alpha: 0.3}
  - {name: terrain,       color: [152, 251, 152], smoothing_alpha: 0.3}
  - {name: vegetation,    color: [107, 142, 35],  smoothing_alpha: 0.35}
  - {name: sky,           color: [70, 130, 180],  smoothing_alpha: 0.3}
  - {name: person,        color: [220, 20, 60],   smoothing_alpha: 0.8, dynamic: true}
  - {name: bicycle,       color: [119, 11, 32],   smoothing_alpha: 0.8, dynamic: true}
  - {name: car,           color: [0, 0, 142],     smoothing_alpha: 0.7, dynamic: true}
  - {name: truck,         color: [0, 60, 100],    smoothing_alpha: 0.7, dynamic: true}
  - {name: barrier,       color: [190, 153, 153], smoothing_alpha: 0.4}
  - {name: pole,          color: [153, 153, 153], smoothing_alpha: 0.4}
  - {name: traffic-sign,  color: [220, 220, 0],   smoothing_alpha: 0.4}
  - {name: object,        color: [255, 128, 0],   smoothing_alpha: 0.5}
  - {name: unlabeled,     color: [0, 0, 0],       smoothing_alpha: 0.5, ignore_in_eval: true}
