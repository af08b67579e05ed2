#!/usr/bin/env bash
# kill -9 test (ctest kill9, label faults): processes killed with SIGKILL at random points must
# never leave a damaged or half-written output where a complete one is expected.
#  1. map saves (40 trials): tests/map/map_save_loop grows a map and saves it over one file after
#     every scan, as `semfuse run` does; after each kill the file loads (`semfuse map info` exits
#     0) and holds the last map reported saved, or the next one if the kill came after its rename.
#  2. runs (12 trials): `semfuse run --overwrite` into one folder, killed anywhere between start
#     and end: every cloud in clouds/ parses with its full size, a map there loads, the folder is
#     marked INCOMPLETE unless the run ended (then metrics.json is there), and the next run
#     removes the temporary files the killed one left.
# Kill points come from bash's RANDOM seeded with KILL9_SEED (default 4242): reproducible.
# Usage: kill9_test.sh SEMFUSE_BINARY MAP_SAVE_LOOP_BINARY WORK_DIR
set -uo pipefail
SEMFUSE=$1
SAVER=$2
WORK=$3
rm -rf "$WORK" && mkdir -p "$WORK"
cd "$WORK" || exit 1
RANDOM=${KILL9_SEED:-4242}
fail() { echo "FAIL (kill9, trial ${trial:-setup}): $*" >&2; exit 1; }
ms_sleep() { sleep "$(printf '%d.%03d' $(($1 / 1000)) $(($1 % 1000)))"; }
now_ms() { date +%s%3N; }

# --- 1. map saves
"$SAVER" m.semfuse-map 1 >/dev/null || fail "map_save_loop does not run"
prev=1 left_tmp=0
for trial in $(seq 1 40); do
  "$SAVER" m.semfuse-map 80 >saves.txt &
  pid=$!
  ms_sleep $((20 + RANDOM % 600))
  kill -9 $pid 2>/dev/null
  wait $pid 2>/dev/null
  "$SEMFUSE" map info m.semfuse-map >info.txt 2>err.txt ||
    fail "the map does not load after the kill: $(cat err.txt)"
  scans=$(awk '$1 == "scans" {print $2}' info.txt)
  last=$(tail -1 saves.txt | awk '{print $2}')
  if [ -z "$last" ]; then  # killed before its first save was reported
    [ "$scans" -eq "$prev" ] || [ "$scans" -eq 1 ] || fail "map of $scans scans, expected $prev or 1"
  else
    [ "$scans" -eq "$last" ] || [ "$scans" -eq $((last + 1)) ] ||
      fail "map of $scans scans after 'saved $last'"
  fi
  prev=$scans
  n=$(find . -maxdepth 1 -name '.m.semfuse-map.tmp-*' | wc -l)
  left_tmp=$((left_tmp + n))
  find . -maxdepth 1 -name '.m.semfuse-map.tmp-*' -delete
done
echo "map saves: 40 kills, the map loaded after each ($left_tmp left a temporary file)"

# --- 2. runs
"$SEMFUSE" sim --seed 5 --seconds 0.6 --out seq --no-progress >/dev/null 2>&1 || fail "sim failed"
# LiDAR, cloud fusion and the map: the outputs a kill can damage (clouds, map, metrics), fast.
RUN=("$SEMFUSE" run --data seq --modules lidar,cloud,map --no-progress)
t0=$(now_ms)
"${RUN[@]}" --out r >/dev/null 2>err.txt || fail "run: $(cat err.txt)"
full_ms=$(($(now_ms) - t0))
[ ! -e r/INCOMPLETE ] || fail "a finished run left r/INCOMPLETE"
check_clouds() {
  /usr/bin/python3 - r/clouds <<'PY'
import os, sys
SIZES = {"char": 1, "uchar": 1, "int8": 1, "uint8": 1, "short": 2, "ushort": 2, "int16": 2,
         "uint16": 2, "int": 4, "uint": 4, "int32": 4, "uint32": 4, "float": 4, "float32": 4,
         "double": 8, "float64": 8}
d = sys.argv[1]
for name in sorted(os.listdir(d) if os.path.isdir(d) else []):
    if name.startswith("."):
        continue  # a killed write's temporary file: not an output
    data = open(os.path.join(d, name), "rb").read()
    end = data.find(b"end_header\n")
    assert data.startswith(b"ply\n") and end > 0, f"{name}: no PLY header"
    n, row = 0, 0
    for line in data[:end].decode().splitlines():
        w = line.split()
        if w[:2] == ["element", "vertex"]:
            n = int(w[2])
        elif w and w[0] == "property":
            row += SIZES[w[1]]
    assert n > 0, f"{name}: no points"
    assert len(data) - end - len("end_header\n") == n * row, f"{name}: truncated"
PY
}
check_clouds || fail "a cloud of the finished run does not parse"
completed=0
for trial in $(seq 41 52); do
  "${RUN[@]}" --out r --overwrite >/dev/null 2>err.txt &
  pid=$!
  ms_sleep $((RANDOM % (full_ms + full_ms / 4)))
  kill -9 $pid 2>/dev/null
  wait $pid 2>/dev/null
  check_clouds || fail "a completed cloud does not parse"
  if [ -e r/map.semfuse-map ]; then
    "$SEMFUSE" map info r/map.semfuse-map >/dev/null 2>&1 || fail "r/map.semfuse-map does not load"
  fi
  if [ ! -e r/INCOMPLETE ]; then
    completed=$((completed + 1))
    [ -s r/metrics.json ] || fail "no INCOMPLETE marker and no metrics.json"
  fi
done
"${RUN[@]}" --out r --overwrite >/dev/null 2>&1 || fail "last run"
[ -z "$(find r -name '.*.tmp-*')" ] || fail "temporary files left after a finished run"
[ ! -e r/INCOMPLETE ] || fail "the last run left INCOMPLETE"
echo "runs: 12 trials, $((12 - completed)) killed before the end, $completed ended first (a full run: $full_ms ms)"
echo "ok (kill9: 52 trials)"
