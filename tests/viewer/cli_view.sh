#!/usr/bin/env bash
# `semfuse view` as a user meets it (ctest -L web): usage errors, a folder that is no run, the
# token rule off loopback, --view-seconds ending the serving on its own, `semfuse run --view`.
#   cli_view.sh SEMFUSE CASE WORKDIR
set -uo pipefail
SEMFUSE=$1
CASE=$2
WORK=$3/$CASE
rm -rf "$WORK" && mkdir -p "$WORK/run" "$WORK/empty"
echo '{"timing": {"stages": {}, "wall_s": 1.0}}' > "$WORK/run/metrics.json"

expect() {  # expect CODE PATTERN -- command...
  local code=$1 pattern=$2
  shift 3
  local out rc
  out=$(timeout 60 "$@" 2>&1)
  rc=$?
  if [ "$rc" -ne "$code" ] || ! grep -q -- "$pattern" <<<"$out"; then
    echo "FAIL: '$*' gave exit $rc (expected $code) and output without '$pattern':"
    echo "$out"
    exit 1
  fi
}

case "$CASE" in
  usage)
    expect 2 "give one of --data DIR and --live" -- "$SEMFUSE" view
    expect 2 "give one of --data DIR and --live" -- "$SEMFUSE" view --live --data "$WORK/run"
    expect 2 "bind" -- "$SEMFUSE" view --data "$WORK/run" --bind 127.0.0.1
    ;;
  not_a_run)
    expect 1 "$WORK/empty.*holds no run output" -- "$SEMFUSE" view --data "$WORK/empty" \
      --bind 127.0.0.1:0
    ;;
  token_off_loopback)
    expect 2 "not a loopback address: give a --token" -- "$SEMFUSE" view --data "$WORK/run" \
      --bind 0.0.0.0:0
    expect 0 "?token=s3cret" -- "$SEMFUSE" view --data "$WORK/run" --bind 0.0.0.0:0 \
      --token s3cret --view-seconds 0.5
    ;;
  view_seconds)
    start=$(date +%s)
    expect 0 "still serving" -- "$SEMFUSE" view --data "$WORK/run" --bind 127.0.0.1:0 \
      --view-seconds 1
    [ $(($(date +%s) - start)) -lt 30 ] || { echo "FAIL: --view-seconds 1 did not stop"; exit 1; }
    ;;
  run_view)  # `semfuse run --view` serves during the run and stops after --view-seconds
    expect 0 "" -- "$SEMFUSE" sim --seed 5 --seconds 0.3 --out "$WORK/seq" --no-progress
    expect 0 "viewer: open http://127.0.0.1:[0-9]*/ in a browser" -- "$SEMFUSE" run \
      --data "$WORK/seq" --out "$WORK/out" --no-progress --view --bind 127.0.0.1:0 \
      --view-seconds 0
    [ -f "$WORK/out/map.semfuse-map" ] || { echo "FAIL: the run wrote no map"; exit 1; }
    ;;
  *) echo "unknown case $CASE"; exit 2 ;;
esac
echo "ok: $CASE"
