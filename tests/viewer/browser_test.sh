#!/usr/bin/env bash
# Browser tests of the viewer (ctest -L web): a short simulated run served by semfuse, loaded by
# headless Chromium; checks from the page's own drawn state (the DOM it dumps) that the map has
# the voxels per class of the saved map (`semfuse map info`) and of the server, that an overlay
# image loaded, and that the screenshot is not blank.
#   browser_test.sh SEMFUSE CASE WORKDIR     CASE: demo_live | view_data
# Exit 77 (skipped) when Chromium is not installed.
set -euo pipefail
SEMFUSE=$1
CASE=$2
WORK=$3/$CASE
PY=/usr/bin/python3
HERE=$(cd "$(dirname "$0")" && pwd)

CHROMIUM=$(command -v chromium || command -v chromium-browser || command -v google-chrome || true)
if [ -z "$CHROMIUM" ]; then
  echo "SKIP: no Chromium (apt install chromium; scripts/install-deps.sh installs it)"
  exit 77
fi
rm -rf "$WORK"
mkdir -p "$WORK"
PORT=$($PY -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
URL="http://127.0.0.1:$PORT/"
SERVER=""
cleanup() { if [ -n "$SERVER" ]; then kill "$SERVER" 2>/dev/null || true; wait "$SERVER" 2>/dev/null || true; fi; }
trap cleanup EXIT

case "$CASE" in
  demo_live)  # the viewer serves while the pipeline runs and after it
    "$SEMFUSE" demo --seconds 3 --out "$WORK/run" --no-progress --view \
      --bind "127.0.0.1:$PORT" --view-seconds 300 > "$WORK/semfuse.log" 2>&1 &
    SERVER=$!
    ;;
  view_data)  # a finished run's folder
    "$SEMFUSE" demo --seconds 2 --out "$WORK/run" --no-progress > "$WORK/demo.log" 2>&1
    "$SEMFUSE" view --data "$WORK/run" --bind "127.0.0.1:$PORT" --view-seconds 300 \
      > "$WORK/semfuse.log" 2>&1 &
    SERVER=$!
    ;;
  *) echo "unknown case $CASE"; exit 2 ;;
esac

# Wait until the run has ended and its map is saved (the page then draws the final map).
$PY "$HERE/browser_check.py" wait "$URL" "$WORK/run/map.semfuse-map" 400 || {
  echo "--- semfuse log"; cat "$WORK/semfuse.log"; exit 1; }
"$SEMFUSE" map info "$WORK/run/map.semfuse-map" > "$WORK/map_info.txt"

# One Chromium run dumps the DOM after 10 s of (virtual) time, another takes the screenshot.
FLAGS=(--headless=new --no-sandbox --disable-dev-shm-usage --use-angle=swiftshader
       --enable-unsafe-swiftshader --window-size=1280,800 --virtual-time-budget=10000
       --user-data-dir="$WORK/profile")
timeout 180 "$CHROMIUM" "${FLAGS[@]}" --dump-dom "$URL" > "$WORK/dom.html" 2> "$WORK/chromium.log"
timeout 180 "$CHROMIUM" "${FLAGS[@]}" --screenshot="$WORK/viewer.png" "$URL" \
  >> "$WORK/chromium.log" 2>&1
$PY "$HERE/browser_check.py" check "$URL" "$WORK/dom.html" "$WORK/map_info.txt" "$WORK/viewer.png"
