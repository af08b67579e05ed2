# Shared by the ROS integration tests, sourced with their arguments BUILD_DIR WORK_DIR: sets
# BUILD, WORK (emptied, then the current directory) and ROOT (the source tree); a private
# rosmaster on a free loopback port with ROS_HOME / ROS_LOG_DIR in the test folder, background
# processes that are all stopped on exit, and a node + recorder pair.
BUILD=$(cd "$1" && pwd)
WORK=$2
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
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

# make_bag SECONDS: a simulated sequence (seq/), the offline run of it (offline/, with
# config.yaml) and its bag (in.bag), while the master starts. Sets SCANS.
make_bag() {
  cat >config.yaml <<'YAML'
perception: simulated
modules: {rgb_detection: false, thermal_detection: false}   # no GT boxes travel in a bag
runtime: {threads: 2}
output: {images: false, map: false}
YAML
  "$BUILD/semfuse" -q sim --seconds "$1" --out seq --no-progress
  "$BUILD/semfuse" -q run --config config.yaml --data seq --out offline --no-progress >run.txt
  "$BUILD/semfuse" export-bag seq in.bag | tee export.txt
  SCANS=$(ls seq/lidar/*.scan | wc -l)
  wait_for 20 "rosmaster on port $PORT" rostopic list
}

# run_node NAME [PARAM:=VALUE...]: the node (named NAME, its parameters after the defaults) and
# a recorder of its clouds, once both are connected. Sets NODE_PID and REC_PID.
run_node() {
  local name=$1; shift
  start "$name" "$BUILD/semfuse_node" "__name:=$name" "_config:=$WORK/config.yaml" \
    "_calibration:=$WORK/seq" "$@"
  NODE_PID=$LAST_PID
  start "rec_$name" rosbag record -O "$name.bag" "/$name/semantic_cloud" "__name:=rec_$name"
  REC_PID=$LAST_PID
  wait_for 30 "$name to subscribe" bash -c "rostopic info /lidar/points | grep -q '/$name '"
  wait_for 15 "the recorder of $name" bash -c "rostopic info /$name/semantic_cloud | grep -q rec_$name"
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
# bag_topics BAG: the topics of a bag, one per line.
bag_topics() { rosbag info --yaml --key=topics "$1" | sed -n 's/^ *- topic: *//p'; }
