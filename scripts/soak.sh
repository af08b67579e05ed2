#!/usr/bin/env bash
# Soak test (docs/soak.md): a simulated flight recorded once, replayed in real time pass after
# pass (stamps continuing forward) with window-only mapping and no per-scan files, monitored:
# OUT/soak.csv gets one row per interval (scan-to-cloud latency p50/p99, scan rate, drops, RSS,
# CPU, load), rewritten atomically while it runs; OUT/soak.svg is the chart, OUT/soak.txt the
# figures (RSS after warm-up and at the end, latency first vs last part).
#
# Usage: scripts/soak.sh [--short] OUT [SECONDS]
#   SECONDS  data time to run (default 3600); --short: a 6 s run of a 2 s recording with 1 s rows
#            (the ctest `soak_short` runs it, so the machinery is tested in CI)
# Env: SEMFUSE (default build/release/semfuse), SOAK_SEQ (a recorded sequence folder to replay;
#      default OUT/sequence, recorded with `semfuse sim --seed 7 --seconds 60`),
#      SOAK_INTERVAL (seconds per row, default 60), SOAK_WALL_S (stop the run after this much
#      wall time, for a machine where the replay cannot keep real time: the run is killed, its CSV
#      is complete up to the last row, and the figures are drawn from it).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
short=0
if [ "${1:-}" = "--short" ]; then short=1; shift; fi
[ $# -ge 1 ] || { sed -n 2,15p "$0" >&2; exit 2; }
out=$1
seconds=${2:-3600}
record_s=60
interval=${SOAK_INTERVAL:-60}
if [ "$short" = 1 ]; then seconds=${2:-6}; record_s=2; interval=${SOAK_INTERVAL:-1}; fi
semfuse=${SEMFUSE:-$here/build/release/semfuse}
seq=${SOAK_SEQ:-$out/sequence}
mkdir -p "$out"

if [ ! -f "$seq/sequence.yaml" ]; then  # written last: a complete recording
  echo "soak: recording $record_s s of simulated flight into $seq" >&2
  "$semfuse" sim --seed 7 --seconds "$record_s" --out "$seq" --no-progress
fi
echo "soak: $seconds s of data in real time from $seq, a row every $interval s into $out/soak.csv" >&2
start=$(date -u +%FT%TZ)
limit=()
[ -n "${SOAK_WALL_S:-}" ] && limit=(timeout --signal=KILL "$SOAK_WALL_S")
rc=0
"${limit[@]}" "$semfuse" run --config "$here/configs/soak.yaml" --data "$seq" --out "$out/run" \
  --duration "$seconds" --monitor "$out/soak.csv" --monitor-interval "$interval" --no-progress \
  --overwrite >"$out/soak.log" 2>&1 || rc=$?
tail -n 40 "$out/soak.log"
if [ "$rc" = 137 ] && [ -n "${SOAK_WALL_S:-}" ]; then
  echo "soak: stopped after SOAK_WALL_S=$SOAK_WALL_S s of wall time" >&2
elif [ "$rc" != 0 ]; then
  echo "soak: semfuse run exited $rc (see $out/soak.log)" >&2
  exit "$rc"
fi
echo "soak: started $start, ended $(date -u +%FT%TZ)" >&2
/usr/bin/python3 "$here/scripts/soak_chart.py" "$out/soak.csv" "$out/soak.svg" | tee "$out/soak.txt"
