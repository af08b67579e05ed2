#!/usr/bin/env bash
# CLI tests of the `semfuse` command (ctest label `cli`): exit codes 0 / 1 / 2, --help of every
# command, and the outputs of sim, run, demo, detect and eval.
# Usage: cli_tests.sh SEMFUSE_BINARY CASE WORK_DIR   (exit 77 = skipped: shared data absent)
set -uo pipefail
SEMFUSE=$1
CASE=$2
WORK=$3/$CASE
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
SHARED=$ROOT/../shared/data
rm -rf "$WORK" && mkdir -p "$WORK"
cd "$WORK" || exit 1

fail() { echo "FAIL ($CASE): $*" >&2; exit 1; }
# expect CODE CMD...: runs CMD, checks its exit code, keeps stdout/stderr in out.txt / err.txt.
expect() {
  local want=$1; shift
  "$@" >out.txt 2>err.txt
  local got=$?
  [ "$got" -eq "$want" ] || { cat out.txt err.txt >&2; fail "'$*' exited $got, expected $want"; }
}
need_file() { [ -s "$1" ] || fail "missing or empty output $1"; }
need_shared() { [ -d "$SHARED/$1" ] || { echo "SKIP: $SHARED/$1 is absent"; exit 77; }; }
json_has() {  # json_has FILE KEY.PATH
  /usr/bin/python3 -c "import json,sys; d=json.load(open(sys.argv[1]));
for k in sys.argv[2].split('.'): d=d[k]" "$1" "$2" || fail "$1 has no key $2"
}

COMMANDS="taxonomy detect segment segment-scan lidar-stats run eval sim demo bench"

case "$CASE" in
  help)
    expect 0 "$SEMFUSE" --help
    for c in $COMMANDS; do grep -q "$c" out.txt || fail "--help does not list $c"; done
    expect 0 "$SEMFUSE" --version
    grep -q "^semfuse " out.txt || fail "--version printed '$(cat out.txt)'"
    ;;
  help_commands)
    for c in $COMMANDS; do
      expect 0 "$SEMFUSE" "$c" --help
      grep -q "Usage: semfuse $c" out.txt || fail "$c --help has no usage line"
    done
    ;;
  unknown_command)
    expect 2 "$SEMFUSE" no-such-command
    grep -q "unknown command 'no-such-command'" err.txt || fail "message: $(cat err.txt)"
    [ "$(wc -l <err.txt)" -eq 1 ] || fail "error is not one line"
    ;;
  bad_usage)
    expect 2 "$SEMFUSE" run --out x             # --data missing
    expect 2 "$SEMFUSE" sim --seconds -1 --out x
    expect 2 "$SEMFUSE" demo --seconds 0 --out x
    expect 2 "$SEMFUSE" run --data . --out x --modules lidar,warp
    grep -q "warp" err.txt || fail "unknown module not named: $(cat err.txt)"
    expect 2 "$SEMFUSE" eval --kitti .
    ;;
  bench_outputs)
    expect 0 "$SEMFUSE" bench --out b --seconds 1 --combinations "lidar;lidar,cloud,map" \
      --threads 1 --model-repeats 2 --no-real-models
    need_file b/bench.md
    json_has b/bench.json combinations.lidar.threads.1.rate_hz
    json_has b/bench.json combinations.lidar,cloud,map.threads.1.stages
    json_has b/bench.json models.simulated-lidar-segmenter.ms_median
    json_has b/bench.json scene.scans
    expect 2 "$SEMFUSE" bench --out c --seconds 1 --combinations "lidar,warp" --no-real-models
    grep -q "warp" err.txt || fail "unknown module not named: $(cat err.txt)"
    [ ! -e c/bench.json ] || fail "a failed bench wrote c/bench.json"
    ;;
  runtime_failure)
    mkdir empty
    expect 1 "$SEMFUSE" run --data empty --out o
    grep -q "empty" err.txt || fail "the folder is not named: $(cat err.txt)"
    printf 'runtime:\n  threads: many\n' >bad.yaml
    expect 1 "$SEMFUSE" run --config bad.yaml --data empty --out o
    grep -q "bad.yaml" err.txt || fail "the config file is not named: $(cat err.txt)"
    ;;
  sim_writes_sequence)
    expect 0 "$SEMFUSE" sim --seed 3 --seconds 1 --out seq --no-progress
    need_file seq/calibration.yaml
    need_file seq/gt/voxel_map.bin
    ls seq/lidar/*.scan >/dev/null 2>&1 || fail "no scans written"
    ;;
  run_on_sequence)
    expect 0 "$SEMFUSE" sim --seed 4 --seconds 1 --out seq --no-progress
    expect 0 "$SEMFUSE" run --data seq --out r --no-progress
    need_file r/metrics.json
    need_file r/report.md
    json_has r/metrics.json cloud.fused_fov.miou
    json_has r/metrics.json map.infinite.miou
    ls r/clouds/*.ply >/dev/null 2>&1 || fail "no clouds written"
    expect 0 "$SEMFUSE" eval --metrics r/metrics.json
    grep -q "cloud fused_fov" out.txt || fail "eval --metrics printed no table"
    ;;
  demo_outputs)
    expect 0 "$SEMFUSE" demo --seconds 1.5 --out d --no-progress
    for f in metrics.json report.md timing.png map_topdown.png map.ply map.semfuse-map; do
      need_file "d/$f"
    done
    ls d/clouds/*.ply >/dev/null 2>&1 || fail "no clouds"
    ls d/images/rgb0/*_labels.png >/dev/null 2>&1 || fail "no label images"
    json_has d/metrics.json timing.stages.cloud_fusion.latency_ms_median
    grep -q "SIMULATED" d/metrics.json || fail "simulated perception is not labelled"
    ;;
  demo_networks)
    # The project's own networks (models/NAME/, no shared data needed) on the built-in scene.
    expect 0 "$SEMFUSE" demo --perception models --seconds 1.5 --out d --no-progress
    grep -q "rangeds-os0-128" d/metrics.json || fail "the LiDAR network did not run"
    grep -q "imageds-sim-224x128" d/metrics.json || fail "the RGB network did not run"
    json_has d/metrics.json cloud.lidar_only.miou
    json_has d/metrics.json cloud.fused_fov.miou
    /usr/bin/python3 -c "import json,sys; p=json.load(open('d/metrics.json'))['perception']
sys.exit('SIMULATED' in p)" || fail "network perception is labelled simulated"
    ;;
  detect_outputs)
    need_shared yolo_fastest_coco
    need_shared kitti_object_samples
    expect 0 "$SEMFUSE" detect --model "$ROOT/models/yolo-fastest-1.1.yaml" \
      --image "$SHARED/kitti_object_samples/image_2/000002.png" --json det.json --overlay det.png
    need_file det.json
    need_file det.png
    grep -q '"car"' det.json || fail "no car detected in KITTI 000002"
    expect 1 "$SEMFUSE" detect --model "$ROOT/models/yolo-fastest-1.1.yaml" --image det.json
    ;;
  eval_kitti)
    need_shared kitti_object_samples
    expect 0 "$SEMFUSE" run --config "$ROOT/configs/kitti-object.yaml" \
      --data "$SHARED/kitti_object_samples" --out k --no-progress
    expect 0 "$SEMFUSE" eval --kitti "$SHARED/kitti_object_samples" --clouds k/clouds --json k.json
    grep -q "^all" out.txt || fail "no summary row"
    json_has k.json in_car_box_car_percent
    json_has k.json away_car_percent
    ;;
  taxonomy)
    expect 0 "$SEMFUSE" taxonomy
    grep -q "person" out.txt || fail "default taxonomy does not list person"
    printf 'name: t\nclasses:\n  - {name: a, color: [1,2]}\n' >bad.yaml
    expect 1 "$SEMFUSE" taxonomy --file bad.yaml
    grep -q "bad.yaml" err.txt || fail "file not named: $(cat err.txt)"
    ;;
  *)
    fail "unknown case"
    ;;
esac
echo "ok ($CASE)"
