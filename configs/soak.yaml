# The soak test's pipeline config (scripts/soak.sh, docs/soak.md): what a UAV runs for hours.
# Fields not given here keep the defaults of configs/default.yaml.
perception: models      # the networks of configs/default.yaml, what a flight runs (the soak
                        # replays a simulator recording; `simulated` = the error-model ablation)
models:
  lidar_segmenter: models/rangeds-os0-128x512/rangeds-os0-128x512.yaml
  image_segmenter: models/imageds-sim-384x224/imageds-sim-384x224.yaml
  rgb_detector: models/tinydet-sim-224x128/tinydet-sim-224x128.yaml
  thermal_detector: ""  # "" = the RGB detector also runs on thermal images

runtime:
  realtime: true        # paced by the stamps; a stage that falls behind drops its oldest input

map:
  mode: window          # window only: the map's memory is bounded by the last window_scans scans
  window_scans: 10

output:
  clouds: false         # an hour of clouds is ~36000 files: the monitor CSV is the output
  images: false
  map: true             # the final window map, map.semfuse-map (loadable with `semfuse map info`)
  report: true

eval:
  enabled: false        # a flight has no ground truth; the evaluator's tables are not the soak's
