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

COMMANDS="taxonomy detect segment segment-scan lidar-stats run eval sim demo bench map"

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
  map_info_export_query)
    expect 0 "$SEMFUSE" demo --seconds 1.5 --out d --no-progress
    M=d/map.semfuse-map
    expect 0 "$SEMFUSE" map info "$M"
    grep -q "^voxels *[1-9]" out.txt || fail "info shows no voxels: $(cat out.txt)"
    grep -q "^resolution *0.25 m" out.txt || fail "info shows no resolution: $(cat out.txt)"
    grep -q "^bounds (m)" out.txt || fail "info shows no bounds: $(cat out.txt)"
    # The histogram counts every non-empty voxel once.
    voxels=$(sed -n 's/^voxels *[0-9]* stored, \([0-9]*\) non-empty.*/\1/p' out.txt)
    sum=$(awk '/^classes/{on=1; next} on{s+=$3} END{print s}' out.txt)
    [ "$voxels" = "$sum" ] || fail "histogram sums to $sum, not $voxels voxels"
    expect 0 "$SEMFUSE" map export "$M" --out m.ply --probabilities
    need_file m.ply
    head -c 3000 m.ply | grep -aq "element vertex $voxels" || fail "PLY does not hold $voxels voxels"
    head -c 3000 m.ply | grep -aq "property float prob_person" || fail "no probabilities in PLY"
    ls .m.ply.tmp-* >/dev/null 2>&1 && fail "export left a temporary file"
    # Query the first exported voxel: its class must be the one the PLY says.
    read -r x y z label < <(/usr/bin/python3 - m.ply <<'PY'
import struct, sys
data = open(sys.argv[1], 'rb').read()
head, body = data.split(b'end_header\n', 1)
props = [l.split()[1:] for l in head.decode().splitlines() if l.startswith('property')]
fmt = '<' + ''.join({'float': 'f', 'uchar': 'B', 'ushort': 'H'}[t] for t, _ in props)
row = struct.unpack_from(fmt, body, 0)
names = [n for _, n in props]
print(*(row[names.index(k)] for k in ('x', 'y', 'z', 'label')))
PY
)
    expect 0 "$SEMFUSE" map query "$M" --at "$x,$y,$z"
    grep -q "class $label " out.txt || fail "query at $x,$y,$z does not give class $label: $(cat out.txt)"
    [ "$(grep -c '^  ' out.txt)" -eq 15 ] || fail "query does not list 15 class probabilities"
    expect 0 "$SEMFUSE" map query "$M" --at 1e5,1e5,1e5
    grep -q "no voxel" out.txt || fail "empty space gave: $(cat out.txt)"
    expect 2 "$SEMFUSE" map query "$M" --at 1,2
    # Damaged files: exit 1 and one line naming the file.
    size=$(stat -c %s "$M")
    head -c $((size / 2)) "$M" >truncated.semfuse-map
    /usr/bin/python3 -c "import sys; b=bytearray(open(sys.argv[1],'rb').read()); b[len(b)//3]^=0x55
open(sys.argv[2],'wb').write(b)" "$M" corrupt.semfuse-map
    printf 'not a map' >junk.semfuse-map
    for bad in truncated corrupt junk missing; do
      for sub in info "export --out x.ply" "query --at 0,0,0"; do
        # shellcheck disable=SC2086
        expect 1 "$SEMFUSE" map $sub "$bad.semfuse-map"
        [ "$(wc -l <err.txt)" -eq 1 ] || fail "map $sub $bad: not one line: $(cat err.txt)"
        grep -q "$bad.semfuse-map" err.txt || fail "map $sub $bad: file not named: $(cat err.txt)"
      done
    done
    [ ! -e x.ply ] || fail "a failed export wrote x.ply"
    ;;
  *)
    fail "unknown case"
    ;;
esac
echo "ok ($CASE)"
