#!/usr/bin/env bash
# Fault suite (ctest label `faults`): a simulated sequence damaged one way per case, then
# `semfuse run` on it. Each run must not abort, name the damaged file (and field) in one line,
# count what it skipped in metrics.json, and exit 1 only when nothing usable was left.
# Usage: faults_tests.sh SEMFUSE_BINARY CASE WORK_DIR
set -uo pipefail
SEMFUSE=$1
CASE=$2
WORK=$3/$CASE
rm -rf "$WORK" && mkdir -p "$WORK"
cd "$WORK" || exit 1

fail() { echo "FAIL ($CASE): $*" >&2; exit 1; }
expect() {
  local want=$1; shift
  "$@" >out.txt 2>err.txt
  local got=$?
  [ "$got" -eq "$want" ] || { tail -20 out.txt err.txt >&2; fail "'$*' exited $got, expected $want"; }
}
count() {  # count KEY: counts.KEY of r/metrics.json
  /usr/bin/python3 -c "import json,sys; print(json.load(open('r/metrics.json'))['counts'][sys.argv[1]])" "$1"
}
# A line of stderr naming every one of the words given.
warned() {
  local line
  line=$(grep -F -- "$1" err.txt | grep -F -- "$2" | head -1)
  [ -n "$line" ] || { cat err.txt >&2; fail "no message naming '$1' and '$2'"; }
}
# scan_edit FILE PY: rewrites a scan file with PY applied to its arrays (x, y, z, stamp) and a
# fresh checksum, as a recorder with a bug would write it.
scan_edit() {
  /usr/bin/python3 - "$1" "$2" <<'PY'
import struct, sys, math
path, code = sys.argv[1], sys.argv[2]
b = bytearray(open(path, 'rb').read())
n = struct.unpack_from('<Q', b, 16)[0]
x = 32
env = {'b': b, 'n': n, 'X': x, 'Y': x + 4 * n, 'Z': x + 8 * n, 'struct': struct, 'math': math}
exec(code, env)
M = (1 << 64) - 1
def checksum(d):
    h = 0x243f6a8885a308d3 ^ len(d)
    i = 0
    while i + 8 <= len(d):
        w = int.from_bytes(d[i:i + 8], 'little')
        h = ((((h << 29) | (h >> 35)) & M) ^ w) * 0x9e3779b97f4a7c15 & M
        i += 8
    tail = int.from_bytes(bytes(d[i:]) + b'\0' * (8 - (len(d) - i)), 'little')
    h = ((((h << 29) | (h >> 35)) & M) ^ tail) * 0x9e3779b97f4a7c15 & M
    return h ^ (h >> 32)
struct.pack_into('<Q', b, len(b) - 8, checksum(b[:-8]))
open(path, 'wb').write(b)
PY
}

# silence CAMERA FROM_S TO_S: the camera sends nothing between those times (from the first
# scan): its frames there are removed and the rest renumbered, as a recorder would have written
# a camera that stopped and came back.
silence() {
  /usr/bin/python3 - seq "$1" "$2" "$3" <<'PY'
import os, re, sys
seq, cam, t0, t1 = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
first = int(open(f"{seq}/lidar/stamps.csv").read().splitlines()[1].split(",")[1])
rows = [r.split(",") for r in open(f"{seq}/{cam}/stamps.csv").read().splitlines()[1:]]
keep = [(int(i), int(t)) for i, t in rows if not t0 <= (int(t) - first) * 1e-9 < t1]
subs = [d for d in ("image", "depth", "labels", "raw") if os.path.isdir(f"{seq}/{cam}/{d}")]
for d in subs:
    for f in os.listdir(f"{seq}/{cam}/{d}"):
        os.rename(f"{seq}/{cam}/{d}/{f}", f"{seq}/{cam}/{d}/old-{f}")
for new, (old, _) in enumerate(keep):
    for d in subs:
        os.rename(f"{seq}/{cam}/{d}/old-{old:06d}.png", f"{seq}/{cam}/{d}/{new:06d}.png")
for d in subs:
    for f in os.listdir(f"{seq}/{cam}/{d}"):
        if f.startswith("old-"):
            os.remove(f"{seq}/{cam}/{d}/{f}")
with open(f"{seq}/{cam}/stamps.csv", "w") as f:
    f.write("index,stamp_ns\n" + "".join(f"{k},{t}\n" for k, (_, t) in enumerate(keep)))
old_index = {old: new for new, (old, _) in enumerate(keep)}
boxes = f"{seq}/{cam}/boxes_gt.csv"
if os.path.exists(boxes):
    lines = open(boxes).read().splitlines()
    out = [lines[0]]
    for line in lines[1:]:
        i = int(line.split(",")[0])
        if i in old_index:
            out.append(",".join([str(old_index[i])] + line.split(",")[1:]))
    open(boxes, "w").write("\n".join(out) + "\n")
meta = open(f"{seq}/sequence.yaml").read()
meta = re.sub(r"(name: %s, frames: )\d+" % re.escape(cam), lambda m: m.group(1) + str(len(keep)), meta)
open(f"{seq}/sequence.yaml", "w").write(meta)
print(len(rows) - len(keep))
PY
}

case "$CASE" in
  config_fields | truncated_weights | lidar_stats_empty) ;;  # no sequence needed
  camera_silent_5s)
    # 7 s of flight with small cameras (the LiDAR is the sim's): rgb0 is silent for 5 s of it.
    printf 'cameras:\n  - {name: rgb0, width: 212, height: 120}\n  - {name: rgb1, width: 212, height: 120}\n  - {name: thermal, width: 160, height: 128}\n' >small.yaml
    expect 0 "$SEMFUSE" sim --config small.yaml --seed 5 --seconds 7 --out seq --no-progress
    ;;
  *)
    expect 0 "$SEMFUSE" sim --seed 5 --seconds 1 --out seq --no-progress
    ;;
esac
if [ -d seq ]; then
  scans=$(ls seq/lidar/*.scan | wc -l)
  [ "$scans" -ge 5 ] || fail "the simulated sequence has only $scans scans"
fi
images() {  # counts.images of r/metrics.json
  count images
}

case "$CASE" in
  truncated_scan)
    # A scan cut in the middle of the sequence costs that scan only.
    f=seq/lidar/000003.scan
    head -c $(($(stat -c %s $f) / 2)) $f >t && mv t $f
    expect 0 "$SEMFUSE" run --data seq --out r --no-progress
    warned 000003.scan "field '"
    [ "$(count skipped_inputs)" -eq 1 ] || fail "skipped_inputs = $(count skipped_inputs)"
    [ "$(count scans)" -eq $((scans - 1)) ] || fail "scans = $(count scans), expected $((scans - 1))"
    ;;
  nan_points)
    # NaN / Inf coordinates in a scan (a sensor's missing returns): kept, skipped by the map,
    # counted, and named once.
    scan_edit seq/lidar/000002.scan "
for i in range(0, n, 7):
    struct.pack_into('<f', b, X + 4 * i, float('nan'))
for i in range(3, n, 11):
    struct.pack_into('<f', b, Z + 4 * i, float('inf'))"
    expect 0 "$SEMFUSE" run --data seq --out r --no-progress
    warned 000002.scan "field 'x, y, z'"
    [ "$(count points_skipped)" -gt 0 ] || fail "points_skipped = $(count points_skipped)"
    [ "$(count scans)" -eq "$scans" ] || fail "scans = $(count scans), expected $scans"
    ;;
  missing_camera_files)
    # A missing and a corrupt PNG cost their frames only.
    rm seq/rgb0/image/000002.png
    printf 'not a png' >seq/thermal/image/000001.png
    expect 0 "$SEMFUSE" run --data seq --out r --no-progress
    warned "rgb0/image/000002.png" "skipping"
    warned "thermal/image/000001.png" "skipping"
    [ "$(count skipped_inputs)" -eq 2 ] || fail "skipped_inputs = $(count skipped_inputs)"
    ;;
  time_backwards)
    # A scan whose own stamp goes back in time (disagreeing with lidar/stamps.csv) is skipped.
    scan_edit seq/lidar/000004.scan "struct.pack_into('<q', b, 24, struct.unpack_from('<q', b, 24)[0] - 10**9)"
    expect 0 "$SEMFUSE" run --data seq --out r --no-progress
    warned 000004.scan "stamp"
    [ "$(count skipped_inputs)" -eq 1 ] || fail "skipped_inputs = $(count skipped_inputs)"
    # A stamp list going backwards breaks the index of the sequence: exit 1, one line naming it.
    /usr/bin/python3 - seq/lidar/stamps.csv <<'PY'
import sys
p = sys.argv[1]
rows = open(p).read().splitlines()
i, t = rows[3].split(',')
rows[3] = f"{i},{int(t) - 10**9}"
open(p, 'w').write('\n'.join(rows) + '\n')
PY
    expect 1 "$SEMFUSE" run --data seq --out r2 --no-progress
    # One error line (info lines of the log, such as the detected layout, aside).
    [ "$(grep -c -v '\] \[info\] ' err.txt)" -eq 1 ] || fail "not one error line: $(cat err.txt)"
    grep -q "^semfuse: error: .*stamps.csv" err.txt || fail "the file is not named: $(cat err.txt)"
    grep -q "lidar/stamps.csv: data row 3" err.txt || fail "file and row not named: $(cat err.txt)"
    ;;
  nothing_usable)
    # Every scan and every image damaged: the run reports and exits 1.
    for f in seq/lidar/*.scan; do head -c 100 "$f" >t && mv t "$f"; done
    for f in seq/*/image/*.png; do printf 'x' >"$f"; done
    expect 1 "$SEMFUSE" run --data seq --out r --no-progress
    grep -q "nothing usable" err.txt || fail "no 'nothing usable' message: $(tail -3 err.txt)"
    [ "$(grep -c 'semfuse: error' err.txt)" -eq 1 ] || fail "not one error line"
    [ -s r/metrics.json ] || fail "the summary (metrics.json) was not written"
    [ "$(count skipped_inputs)" -gt "$scans" ] || fail "skipped_inputs = $(count skipped_inputs)"
    ;;
  camera_silent_5s)
    # A camera that stops for 5 s and comes back: the scans go on without it (warned once, with
    # how long it was silent), its frames after the gap are used again.
    removed=$(silence rgb0 1.0 6.0)
    [ "$removed" -ge 70 ] || fail "only $removed rgb0 frames removed for 5 s"
    expect 0 "$SEMFUSE" run --data seq --out r --no-progress
    warned "camera 'rgb0' sent nothing" "fusing without it"
    grep -q "camera 'rgb0' is back" err.txt || fail "no line saying rgb0 is back: $(cat err.txt)"
    [ "$(count scans)" -eq "$scans" ] || fail "scans = $(count scans), expected $scans"
    [ "$(count skipped_inputs)" -eq 0 ] || fail "skipped_inputs = $(count skipped_inputs)"
    grep -q "rgb0" r/metrics.json || fail "the dropout is not in metrics.json's warnings"
    ;;
  thermal_never_starts)
    # The thermal camera is in the calibration but sends no frame at all.
    silence thermal 0 1e9 >/dev/null
    [ -z "$(ls seq/thermal/image)" ] || fail "thermal frames left"
    expect 0 "$SEMFUSE" run --data seq --out r --no-progress
    warned "camera 'thermal' sent nothing for the whole run" "no thermal boxes"
    [ "$(count scans)" -eq "$scans" ] || fail "scans = $(count scans), expected $scans"
    [ "$(images)" -gt 0 ] || fail "no RGB image processed"
    ;;
  duplicate_stamps)
    # A camera's stamp list with a stamp twice, or two stamps swapped (out of order): the index
    # of the sequence is broken, so the run stops before anything runs: exit 1, one line naming
    # the file and the row.
    cp seq/rgb1/stamps.csv stamps.orig
    awk -F, 'NR == 4 { $2 = prev } { prev = $2; print }' OFS=, stamps.orig >seq/rgb1/stamps.csv
    expect 1 "$SEMFUSE" run --data seq --out r --no-progress
    [ "$(grep -c -v '\] \[info\] ' err.txt)" -eq 1 ] || fail "not one error line: $(cat err.txt)"
    grep -q "rgb1/stamps.csv: data row 3: stamps must increase" err.txt ||
      fail "duplicate stamp: file and row not named: $(cat err.txt)"
    awk -F, 'NR == 4 { keep = $2; $2 = next_t } NR == 5 { $2 = keep } { print }' OFS=, \
      next_t="$(awk -F, 'NR == 5 { print $2 }' stamps.orig)" stamps.orig >seq/rgb1/stamps.csv
    expect 1 "$SEMFUSE" run --data seq --out r2 --no-progress
    grep -q "rgb1/stamps.csv: data row 4: stamps must increase" err.txt ||
      fail "swapped stamps: file and row not named: $(cat err.txt)"
    # A scan whose own stamp repeats the previous one's (a recorder writing one sweep twice) is
    # skipped with its name; the rest is processed.
    cp stamps.orig seq/rgb1/stamps.csv
    prev=$(awk -F, 'NR == 3 { print $2 }' seq/lidar/stamps.csv)
    scan_edit seq/lidar/000002.scan "struct.pack_into('<q', b, 24, $prev)"
    expect 0 "$SEMFUSE" run --data seq --out r --overwrite --no-progress  # r: the failed run's
    warned 000002.scan "stamp"
    [ "$(count scans)" -eq $((scans - 1)) ] || fail "scans = $(count scans), expected $((scans - 1))"
    ;;
  config_fields)
    # Every field of configs/default.yaml set to a wrong type, and out of its range or set of
    # values, in turn: exit 2, one line naming the file and the key, never an abort.
    /usr/bin/python3 "$(dirname "$0")/config_fields.py" "$SEMFUSE" \
      "$(dirname "$0")/../../configs/default.yaml" . >report.txt 2>&1 || { cat report.txt >&2; fail "wrong configs accepted or badly reported"; }
    head -1 report.txt
    ;;
  truncated_weights)
    # Model weights cut to 2 KB are refused, naming the file: ONNX (the repository's simulator
    # network) and Darknet (Yolo-Fastest from ../shared/data, when there).
    m=$(cd "$(dirname "$0")/../../models/imageds-sim-224x128" && pwd)
    head -c 2048 "$m/imageds-sim-224x128.onnx" >cut.onnx
    sed "s|model: imageds-sim-224x128.onnx|model: $PWD/cut.onnx|" "$m/imageds-sim-224x128.yaml" >cut.yaml
    printf 'P6\n8 8\n255\n' >img.ppm && head -c 192 /dev/zero >>img.ppm
    expect 1 "$SEMFUSE" segment --model cut.yaml --image img.ppm
    [ "$(grep -c . err.txt)" -eq 1 ] || fail "not one line: $(cat err.txt)"
    grep -q "cut.onnx" err.txt || fail "the truncated file is not named: $(cat err.txt)"
    y=$(cd "$(dirname "$0")/../.." && pwd)/../shared/data/yolo_fastest_coco
    if [ -f "$y/yolo-fastest-1.1.weights" ]; then
      head -c 2048 "$y/yolo-fastest-1.1.weights" >cut.weights
      repo=$(cd "$(dirname "$0")/../.." && pwd)
      sed "s|model: yolo_fastest_coco/yolo-fastest-1.1.weights|model: $PWD/cut.weights|;
           s|\.\./configs/mappings|$repo/configs/mappings|" "$repo/models/yolo-fastest-1.1.yaml" >ycut.yaml
      expect 1 "$SEMFUSE" detect --model ycut.yaml --image img.ppm --models-root "$y/.."
      grep -q "cut.weights' has 2048 bytes" err.txt || fail "truncated weights: $(cat err.txt)"
      grep -q "truncated" err.txt || fail "not called truncated: $(cat err.txt)"
    else
      echo "(Darknet part skipped: no ../shared/data/yolo_fastest_coco)"
    fi
    ;;
  lidar_stats_empty)
    # Statistics of nothing are refused (a manifest divides by them), not printed as zeros.
    : >empty.bin
    expect 1 "$SEMFUSE" lidar-stats --scan empty.bin --lidar velodyne-hdl64
    grep -q "0 finite point" err.txt || fail "empty scan: $(cat err.txt)"
    grep -q "std: \[0" out.txt && fail "zeros printed for an empty scan"
    /usr/bin/python3 -c "
import struct; open('nan.bin', 'wb').write(struct.pack('<4f', float('nan'), 1, 2, 0.5) * 500)"
    expect 1 "$SEMFUSE" lidar-stats --scan nan.bin --lidar velodyne-hdl64
    grep -q "empty or all-NaN" err.txt || fail "all-NaN scan: $(cat err.txt)"
    grep -q "nan.bin: no finite point" err.txt || fail "the scan is not named: $(cat err.txt)"
    ;;
  *)
    fail "unknown case"
    ;;
esac
echo "ok ($CASE)"
