# SIMULATED perception: error models that turn ground truth into network-like outputs
# (src/semfuse/sim/perception.hpp; docs/simulator.md). Values below are the built-in defaults.
# `classes` entries override the named classes only; each is
#   <true class>: {accuracy: P(correct), confusions: {<predicted class>: probability, ...}}
# and the remaining probability mass goes evenly to all classes not named.
lidar_segmenter:                 # SalsaNext-like on a 90° OS0-128 scan
  seed: 1
  adapted_normalisation: true    # false: the upper FoV follows upper_fov_unadapted (paper Fig. 6a)
  default_accuracy: 0.85
  classes:
    building: {accuracy: 0.90, confusions: {vegetation: 0.05}}
    road: {accuracy: 0.93, confusions: {sidewalk: 0.05}}
    sidewalk: {accuracy: 0.72, confusions: {road: 0.15, terrain: 0.08}}
    terrain: {accuracy: 0.75, confusions: {vegetation: 0.12, sidewalk: 0.08}}
    vegetation: {accuracy: 0.86, confusions: {terrain: 0.05, building: 0.05}}
    person: {accuracy: 0.06, confusions: {vegetation: 0.48, building: 0.38}}
    bicycle: {accuracy: 0.04, confusions: {vegetation: 0.35, sidewalk: 0.3, building: 0.2}}
    car: {accuracy: 0.62, confusions: {building: 0.15, vegetation: 0.1, truck: 0.08}}
    truck: {accuracy: 0.3, confusions: {car: 0.3, building: 0.3}}
    barrier: {accuracy: 0.2, confusions: {vegetation: 0.4, building: 0.3}}
    pole: {accuracy: 0.15, confusions: {vegetation: 0.45, building: 0.3}}
    traffic-sign: {accuracy: 0.05, confusions: {pole: 0.3, vegetation: 0.45}}
    object: {accuracy: 0.08, confusions: {vegetation: 0.35, terrain: 0.3, building: 0.2}}
  upper_fov_elevation_deg: 3     # SemanticKITTI's HDL-64 sees up to about +3°
  upper_fov_unadapted:
    building: {accuracy: 0.3, confusions: {vegetation: 0.65}}
    vegetation: {accuracy: 0.8, confusions: {building: 0.1}}
  upper_fov_accuracy_factor_adapted: 0.95
  blob_rings: 4                  # errors are correlated in 4 x 16 range-image cells
  blob_columns: 16
  blob_weight: 0.7
  confidence_min: 0.45           # probability of the predicted class
  confidence_max: 0.9
image_segmenter:                 # large structures well, people / bicycles partially
  seed: 2
  output_width: 0                # 0 = input resolution
  output_height: 0
  default_accuracy: 0.93
  classes:
    sidewalk: {accuracy: 0.85, confusions: {road: 0.08, terrain: 0.04}}
    terrain: {accuracy: 0.85, confusions: {vegetation: 0.08, sidewalk: 0.04}}
    person: {accuracy: 0.45, confusions: {sidewalk: 0.2, road: 0.15, building: 0.1, vegetation: 0.08}}
    bicycle: {accuracy: 0.3, confusions: {sidewalk: 0.3, road: 0.2, person: 0.1}}
    truck: {accuracy: 0.7, confusions: {car: 0.2, building: 0.05}}
    barrier: {accuracy: 0.65, confusions: {vegetation: 0.15, terrain: 0.1}}
    pole: {accuracy: 0.55, confusions: {building: 0.2, vegetation: 0.15}}
    traffic-sign: {accuracy: 0.55, confusions: {pole: 0.2, building: 0.15}}
    object: {accuracy: 0.45, confusions: {sidewalk: 0.25, terrain: 0.15}}
  blob_px: 12
  blob_weight: 0.85
  boundary_jitter_px: 1.5
  confidence_min: 0.5
  confidence_max: 0.95
rgb_detector:
  seed: 3
  classes:
    person: {detection_probability: 0.92, score_max: 0.9}
    bicycle: {detection_probability: 0.75, score_max: 0.8}
    car: {detection_probability: 0.95, score_max: 0.92}
    truck: {detection_probability: 0.9, score_max: 0.88}
  size_half_px: 28               # sqrt(area) where recall and score fall to half their maximum
  min_size_px: 6
  min_visible_fraction: 0.15
  box_jitter: 0.06               # sigma of each edge, fraction of the box size
  false_positives_per_image: 0.3
  false_positive_score_max: 0.55
  min_score: 0.3
  lighting: 1.0                  # 1 day, 0 night
  lighting_sensitivity: 1.0      # rgb needs light
thermal_detector:                # warm bodies regardless of light
  seed: 4
  classes:
    person: {detection_probability: 0.95, score_max: 0.92}
    bicycle: {detection_probability: 0.4, score_max: 0.6}
    car: {detection_probability: 0.75, score_max: 0.8}
    truck: {detection_probability: 0.65, score_max: 0.75}
  size_half_px: 20
  min_size_px: 6
  min_visible_fraction: 0.15
  box_jitter: 0.06
  false_positives_per_image: 0.15
  false_positive_score_max: 0.55
  min_score: 0.3
  lighting: 1.0
  lighting_sensitivity: 0.0
