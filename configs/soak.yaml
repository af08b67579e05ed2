# The soak test's pipeline config (scripts/soak.sh, docs/soak.md): what a UAV runs for hours.
base: default.yaml      # what `semfuse run` runs on simulator data (its networks and fusion);
                        # the fields below go on top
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
