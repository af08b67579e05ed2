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

expect 0 "$SEMFUSE" sim --seed 5 --seconds 1 --out seq --no-progress
scans=$(ls seq/lidar/*.scan | wc -l)
[ "$scans" -ge 5 ] || fail "the simulated sequence has only $scans scans"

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
  *)
    fail "unknown case"
    ;;
esac
echo "ok ($CASE)"
