# semfuse simulator: the built-in default scene, flight and sensor rig (`semfuse sim`).
# Every field is optional; the values below are the built-in defaults (src/semfuse/sim/config.hpp).
# Units are in the names. The seed drives the town, the flight and all sensor noise; the same seed
# gives byte-identical output. See docs/simulator.md.
seed: 7
seconds: 20                      # --seconds overrides
start_stamp_ns: 1600000000000000000
scene:
  blocks_x: 4                    # grid of blocks, streets between and around them
  blocks_y: 3
  block_size_m: 34               # lot size inside the sidewalks
  road_width_m: 10               # 2 driving lanes + parking lanes
  sidewalk_width_m: 3
  park_fraction: 0.25            # share of blocks that are parks
  building_height_min_m: 6
  building_height_max_m: 24
  street_tree_spacing_m: 14
  street_pole_spacing_m: 25
  people_standing: 14
  people_walking: 16
  cars_parked: 22
  cars_driving: 6
  trucks: 3                      # half parked, half driving
  bicycles_parked: 6
  bicycles_riding: 4             # cyclists: bicycle + rider
  traffic_signs: 14
  small_objects: 30              # bins, benches, crates (class "object")
  daylight: 1.0                  # 0 = night: dark RGB, the thermal camera is unaffected
  sun_elevation_deg: 50
  sun_azimuth_deg: 135
  ambient_temperature_c: 18
  sky_temperature_c: -25
trajectory:                      # the UAV follows the streets
  altitude_min_m: 4
  altitude_max_m: 15
  speed_min_mps: 1.5
  speed_max_mps: 5
  lateral_max_m: 2
  yaw_sway_deg: 35
  lateral_accel_max_mps2: 1.5
  pose_rate_hz: 200              # GT poses
  vibration_deg: 0.15
lidar:
  preset: os0-128                # os0-128 | velodyne-hdl64
  mount_xyz_m: [0, 0, 0.12]      # T_B_L translation (no rotation)
  range_noise_sigma_m: 0.015
  dropout_probability: 0.01
  grazing_dropout_cos: 0.08
  intensity_noise_sigma: 0.02
  dynamic_updates_per_sweep: 16  # moving objects updated 16× per sweep (platform pose per column)
  time_offset_s: 0
cameras:                         # a camera named like a default one starts from its values
  - name: rgb0                   # upper RealSense D455
    kind: rgb
    depth: true
    width: 848
    height: 480
    horizontal_fov_deg: 90       # square pixels: 59° vertical
    distortion: [-0.05, 0.03, 0, 0, 0]   # k1 k2 p1 p2 k3 (plumb bob)
    mount_xyz_m: [0.12, 0, -0.05]
    mount_yaw_deg: 0
    mount_pitch_deg: 15          # down
    rate_hz: 15
    time_offset_s: 0.003
    stamp_jitter_s: 0.0005
    rgb_noise_sigma: 2.5
    depth_noise_coeff: 0.0025    # sigma_z = coeff * z^2
    depth_max_m: 20
    depth_hole_probability: 0.01
    depth_edge_threshold: 0.06
  - name: rgb1                   # lower D455, stacked below, tilted down
    kind: rgb
    depth: true
    width: 848
    height: 480
    horizontal_fov_deg: 90
    distortion: [-0.05, 0.03, 0, 0, 0]
    mount_xyz_m: [0.12, 0, -0.10]
    mount_pitch_deg: 70
    rate_hz: 15
    time_offset_s: 0.0365
  - name: thermal                # FLIR ADK
    kind: thermal
    width: 640
    height: 512
    horizontal_fov_deg: 50
    distortion: [-0.12, 0.06, 0, 0, 0]
    mount_xyz_m: [0.14, 0.04, -0.02]
    mount_pitch_deg: 25
    rate_hz: 8.7
    time_offset_s: 0.021
    thermal_noise_sigma_k: 0.06  # NETD
    agc_low_percentile: 0.5      # automatic gain control: these percentiles map to 0 / 255
    agc_high_percentile: 99.5
    agc_equalization: 0.5        # blend with plateau histogram equalisation (FLIR-like AGC)
gt:
  voxel_size_m: 0.25
  box_classes: [person, bicycle, car, truck]
  min_box_pixels: 25
