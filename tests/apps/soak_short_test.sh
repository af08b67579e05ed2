#!/usr/bin/env bash
# ctest soak_short: scripts/soak.sh --short (a 2 s recording replayed for 6 s of data in real
# time, 3 passes, a monitor row a second). Checks the machinery of the 1-h soak: the CSV rows
# and their figures, the chart, the figures' summary, a complete run folder with a loadable map.
# Usage: soak_short_test.sh SEMFUSE_BINARY SOURCE_DIR WORK_DIR
set -uo pipefail
SEMFUSE=$1
SRC=$2
WORK=$3
rm -rf "$WORK"
fail() { echo "FAIL (soak_short): $*" >&2; exit 1; }
SEMFUSE=$SEMFUSE bash "$SRC/scripts/soak.sh" --short "$WORK" >"$WORK.out" 2>&1 ||
  { tail -30 "$WORK.out" >&2; fail "scripts/soak.sh --short exited $?"; }
csv=$WORK/soak.csv
[ -f "$csv" ] || fail "no $csv"
/usr/bin/python3 - "$csv" <<'PY' || fail "the monitor CSV is not what a soak needs"
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
assert len(rows) >= 4, f"{len(rows)} rows for 6 s at 1 s a row"
assert float(rows[-1]["data_s"]) >= 5.0, rows[-1]["data_s"]      # past the first two passes
assert sum(int(r["scans"]) for r in rows) >= 20, "too few scans delivered"
assert all(float(r["rss_mib"]) > 10 for r in rows)
assert all(float(r["latency_p99_ms"]) >= float(r["latency_p50_ms"]) for r in rows)
assert any(float(r["latency_p50_ms"]) > 0 for r in rows)
walls = [float(r["wall_s"]) for r in rows]
assert walls == sorted(walls) and walls[-1] >= 5.0, walls         # real time: 6 s of data
PY
grep -q "looped (6 s, stamps continuing" "$WORK/soak.log" || fail "the run did not loop the data"
grep -q "perception: real networks" "$WORK/soak.log" ||
  fail "the soak does not run the networks (configs/soak.yaml): $(grep -m1 perception "$WORK/soak.log")"
grep -q "^RSS after warm-up" "$WORK/soak.txt" || fail "no RSS figure in soak.txt"
grep -q "^latency first" "$WORK/soak.txt" || fail "no latency figure in soak.txt"
grep -q "<polyline" "$WORK/soak.svg" || fail "the chart has no lines"
[ ! -e "$WORK/run/INCOMPLETE" ] || fail "the run folder is still marked INCOMPLETE"
"$SEMFUSE" map info "$WORK/run/map.semfuse-map" >/dev/null || fail "the soak's map does not load"
echo "soak_short: ok"
