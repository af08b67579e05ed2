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
# shellcheck source=ros_test_lib.sh
source "$(dirname "$0")/ros_test_lib.sh" "$@"  # BUILD_DIR WORK_DIR; now in WORK_DIR
make_bag 3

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
CAMERA_TOPICS=$(bag_topics in.bag | grep -v -e '^/lidar/' -e '^/tf' -e '^/odom')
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
