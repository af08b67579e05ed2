#!/usr/bin/env bash
# Integration test of semfuse_node (ctest -L ros): a private rosmaster on a free loopback port,
# a 3 s simulated sequence exported as a bag, and two runs of the node on it:
#   1. the whole bag: the semantic clouds have the published fields and the labels of `semfuse run`
#      on the same sequence with the same config for >= 99 % of the points (offline mode);
#   2. the camera topics stop after 1 s: semantic clouds keep coming (LiDAR-only) and the node
#      says which camera it fuses without; then the LiDAR data is played again (a bag loop): the
#      node reports the time jump and its fresh run publishes the clouds again.
# Everything it starts is stopped on exit. Usage: node_integration.sh BUILD_DIR WORK_DIR
set -euo pipefail
BUILD=$(cd "$1" && pwd)
WORK=$2
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
rm -rf "$WORK" && mkdir -p "$WORK"
cd "$WORK"

fail() { echo "FAIL: $*" >&2; exit 1; }
for tool in rosmaster rosbag rostopic; do
  command -v "$tool" >/dev/null || fail "$tool is missing (scripts/install-deps.sh installs ROS)"
done

# ROS keeps its logs and state here, not in ~/.ros; a port nobody uses, never 11311.
export ROS_HOME=$WORK/ros_home ROS_LOG_DIR=$WORK/ros_log ROS_IP=127.0.0.1
PORT=$(/usr/bin/python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
export ROS_MASTER_URI=http://127.0.0.1:$PORT

PIDS=()
cleanup() {
  local pid
  for pid in "${PIDS[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done
  for pid in "${PIDS[@]}"; do wait "$pid" 2>/dev/null || true; done
}
trap cleanup EXIT
# start NAME CMD...: runs CMD in the background with SIGINT restored (a non-interactive shell's
# background jobs ignore it, and rosbag record only closes its bag cleanly on SIGINT).
start() {
  local name=$1; shift
  /usr/bin/python3 -c 'import os, signal, sys
signal.signal(signal.SIGINT, signal.SIG_DFL)
os.execvp(sys.argv[1], sys.argv[1:])' "$@" >"$name.log" 2>&1 &
  PIDS+=($!)
  LAST_PID=$!
}
stop() {  # stop PID SIGNAL
  kill "-$2" "$1" 2>/dev/null || true
  wait "$1" 2>/dev/null || true
}
wait_for() {  # wait_for SECONDS WHAT CMD...
  local deadline=$((SECONDS + $1)) what=$2; shift 2
  until "$@" >/dev/null 2>&1; do
    [ $SECONDS -lt $deadline ] || fail "timed out waiting for $what"
    sleep 0.2
  done
}

start master rosmaster --core -p "$PORT"
MASTER_PID=$LAST_PID

# The data, the offline reference and the bag (while the master starts).
cat >config.yaml <<'EOF'
perception: simulated
modules: {rgb_detection: false, thermal_detection: false}   # no GT boxes travel in a bag
runtime: {threads: 2}
output: {images: false, map: false}
EOF
"$BUILD/semfuse" -q sim --seconds 3 --out seq --no-progress
"$BUILD/semfuse" -q run --config config.yaml --data seq --out offline --no-progress >run.txt
"$BUILD/semfuse" export-bag seq in.bag | tee export.txt
SCANS=$(ls seq/lidar/*.scan | wc -l)
wait_for 20 "rosmaster on port $PORT" rostopic list

# run_node NAME: the node and a recorder of its clouds, once both are connected.
run_node() {
  start "$1" "$BUILD/semfuse_node" "__name:=$1" "_config:=$WORK/config.yaml" \
    "_calibration:=$WORK/seq"
  NODE_PID=$LAST_PID
  start "rec_$1" rosbag record -O "$1.bag" "/$1/semantic_cloud" "__name:=rec_$1"
  REC_PID=$LAST_PID
  wait_for 30 "$1 to subscribe" bash -c "rostopic info /lidar/points | grep -q '/$1 '"
  wait_for 15 "the recorder of $1" bash -c "rostopic info /$1/semantic_cloud | grep -q rec_$1"
}
# end_node NAME: stops the node (it publishes its last clouds), then the recorder.
end_node() {
  sleep 1
  stop "$NODE_PID" TERM
  sleep 0.5
  stop "$REC_PID" INT
  # `rosbag record` is a script whose `record` child closes the bag (NAME.bag.active → NAME.bag)
  # after the script itself has exited: wait for the rename.
  local deadline=$((SECONDS + 20))
  until [ -f "$1.bag" ] && [ ! -f "$1.bag.active" ]; do
    [ $SECONDS -lt $deadline ] || fail "the recorder wrote no $1.bag: $(cat "rec_$1.log")"
    sleep 0.2
  done
  if grep -q "FATAL\|terminate called" "$1.log"; then fail "$1 failed: $(cat "$1.log")"; fi
}

# 1. The whole bag, offline-equivalent: the clouds of `semfuse run`.
run_node full
# At half speed: a loaded machine (CI runs tests in parallel) delays topics by different amounts,
# and the offline-equivalent run needs every message on time.
rosbag play -q -d 1 -r 0.5 in.bag >play_full.log 2>&1
end_node full
"$BUILD/semfuse-ros-check" --bag full.bag --topic /full/semantic_cloud --data seq \
  --offline offline/clouds --min-agreement 0.99 --min-clouds $((SCANS - 2)) ||
  fail "the node's clouds differ from the offline run's (node log: $WORK/full.log)"

# 2. The cameras stop after 1 s: clouds keep coming, and the node says why they are LiDAR-only.
CAMERA_TOPICS=$(rosbag info --yaml --key=topics in.bag | sed -n 's/^ *- topic: *//p' |
  grep -v -e '^/lidar/' -e '^/tf')
run_node degraded
rosbag play -q -d 1 in.bag --topics /lidar/points /tf /tf_static >play_lidar.log 2>&1 &
PLAY_PID=$!
PIDS+=($PLAY_PID)
# shellcheck disable=SC2086
rosbag play -q -d 1 -u 1 in.bag --topics $CAMERA_TOPICS >play_cameras.log 2>&1
wait "$PLAY_PID"
# 3. The same LiDAR data once more, as `rosbag play --loop` does: time jumps back 3.5 s, the
#    node starts a fresh run instead of refusing the older poses.
rosbag play -q in.bag --topics /lidar/points /tf /tf_static >play_again.log 2>&1
end_node degraded
"$BUILD/semfuse-ros-check" --bag degraded.bag --topic /degraded/semantic_cloud --data seq \
  --after-s 2.2 --min-clouds 5 ||
  fail "no semantic clouds after the cameras stopped (node log: $WORK/degraded.log)"
grep -q "fusing without this camera" degraded.log ||
  fail "the node did not warn that it fuses without the cameras: $(cat degraded.log)"
grep -q "time jumped back" degraded.log ||
  fail "the node did not report the time jump of the second play: $(cat degraded.log)"
"$BUILD/semfuse-ros-check" --bag degraded.bag --topic /degraded/semantic_cloud --data seq \
  --min-clouds $((SCANS + SCANS - 4)) ||
  fail "too few semantic clouds after the time jump (node log: $WORK/degraded.log)"

stop "$MASTER_PID" TERM
echo "PASS: node clouds match the offline run; LiDAR-only after the cameras stopped; time jump"
