#!/usr/bin/env bash
# Integration test of the node's trajectory inputs and of the files users start it with
# (ctest -L ros): a private rosmaster on a free loopback port, a 3 s simulated sequence exported
# as a bag, then
#   1. the trajectory from nav_msgs/Odometry (~odom_topic:=/odom, /tf not played): the clouds
#      have the labels of `semfuse run` for >= 99 % of the points, and no pose error is logged;
#   2. /tf stops after 1 s: the clouds of the first second arrive, then a throttled error names
#      both frames, a stamp after the last pose and the frames tf does know;
#   3. ros/launch/semfuse.launch started with roslaunch (rviz:=true, on an Xvfb display): the node comes
#      up as /semfuse, publishes clouds from the played bag, and RViz, loading
#      ros/rviz/semfuse.rviz, subscribes to every topic the config names with the message type
#      the node advertises on it, and logs no error;
#   4. the node without ~config on the simulated folder: it runs configs/default.yaml's networks
#      (as `semfuse run` without --config), not the simulated perception of the built-in defaults.
# Everything it starts is stopped on exit. Usage: node_trajectory.sh BUILD_DIR WORK_DIR
set -euo pipefail
# shellcheck source=ros_test_lib.sh
source "$(dirname "$0")/ros_test_lib.sh" "$@"  # BUILD_DIR WORK_DIR; now in WORK_DIR
for tool in roslaunch rviz Xvfb; do
  command -v "$tool" >/dev/null || fail "$tool is missing (scripts/install-deps.sh installs it)"
done
make_bag 3
NO_TF_TOPICS=$(bag_topics in.bag | grep -v '^/tf$')
grep -qx /odom <<<"$NO_TF_TOPICS" || fail "the exported bag has no /odom topic: $(bag_topics in.bag)"
START=$(rosbag info --yaml --key=start in.bag)

# 1. Odometry instead of tf, offline-equivalent (at half speed, as in node_integration.sh).
run_node odo _odom_topic:=/odom
# shellcheck disable=SC2086
rosbag play -q -d 1 -r 0.5 in.bag --topics $NO_TF_TOPICS >play_odo.log 2>&1
end_node odo
"$BUILD/semfuse-ros-check" --bag odo.bag --topic /odo/semantic_cloud --data seq \
  --offline offline/clouds --min-agreement 0.99 --min-clouds $((SCANS - 2)) ||
  fail "the clouds with Odometry poses differ from the offline run's (node log: $WORK/odo.log)"
if grep -q "no transform\|no Odometry" odo.log; then fail "pose errors with /odom: $(cat odo.log)"; fi

# 2. tf stops after 1 s of the bag: the rest waits ~max_wait_s (2 s) for poses, then is dropped.
run_node notf
# shellcheck disable=SC2086
rosbag play -q -d 1 in.bag --topics $NO_TF_TOPICS >play_rest.log 2>&1 &
PLAY_PID=$!
PIDS+=($PLAY_PID)
rosbag play -q -d 1 -u 1 in.bag --topics /tf >play_tf.log 2>&1
wait "$PLAY_PID"
sleep 3
end_node notf
"$BUILD/semfuse-ros-check" --bag notf.bag --topic /notf/semantic_cloud --data seq --min-clouds 3 ||
  fail "no clouds from the first second, while tf was there (node log: $WORK/notf.log)"
ERRORS=$(grep -c "no transform odom -> base_link at" notf.log || true)
[ "$ERRORS" -ge 1 ] || fail "no error names the missing transform odom -> base_link: $(cat notf.log)"
# Throttled: one error per 5 s (the node ran < 15 s after tf stopped).
[ "$ERRORS" -le 3 ] || fail "$ERRORS tf errors: not throttled ($(cat notf.log))"
STAMP=$(sed -n 's/.*no transform odom -> base_link at \([0-9.]*\) s.*/\1/p' notf.log | head -1)
/usr/bin/python3 -c "import sys; d = float(sys.argv[1]) - float(sys.argv[2]); sys.exit(not 0.5 < d < 4.0)" \
  "$STAMP" "$START" || fail "the tf error's stamp $STAMP is not after tf stopped (bag start $START)"
grep -q "tf knows the frames: " notf.log || fail "the tf error does not list tf's frames: $(cat notf.log)"
grep -q "Frame lidar exists with parent base_link" notf.log ||
  fail "the tf error does not list the static frames tf knows: $(cat notf.log)"

# 3. The launch file and the RViz config, as a user starts them (docs/ros.md).
export ROS_PACKAGE_PATH=$BUILD/ros-package${ROS_PACKAGE_PATH:+:$ROS_PACKAGE_PATH}
start xvfb Xvfb -displayfd 1 -nolisten tcp  # prints the free display number it took
wait_for 20 "Xvfb" test -s xvfb.log
export DISPLAY=:$(head -n 1 xvfb.log)
start launch roslaunch semfuse semfuse.launch "calibration:=$WORK/seq" \
  "config:=$WORK/config.yaml" rviz:=true
LAUNCH_PID=$LAST_PID
wait_for 60 "roslaunch to start /semfuse" bash -c "rostopic info /lidar/points | grep -q '/semfuse '"
# The displays of the config: topic and the message type RViz subscribes with.
/usr/bin/python3 - "$ROOT/ros/rviz/semfuse.rviz" >rviz_topics.txt <<'PY'
import sys, yaml
types = {"rviz/PointCloud2": "sensor_msgs/PointCloud2", "rviz/Image": "sensor_msgs/Image",
         "rviz/MarkerArray": "visualization_msgs/MarkerArray"}
config = yaml.safe_load(open(sys.argv[1]))
for d in config["Visualization Manager"]["Displays"]:
    for key in ("Topic", "Image Topic", "Marker Topic"):
        if key in d:
            print(d[key], types[d["Class"]])
PY
[ "$(wc -l <rviz_topics.txt)" -ge 3 ] || fail "the RViz config names too few topics: $(cat rviz_topics.txt)"
while read -r topic type; do
  wait_for 60 "RViz to subscribe to $topic" bash -c "rostopic info $topic | sed -n '/Subscribers/,\$p' | grep -q '/rviz'"
  info=$(rostopic info "$topic")
  grep -q "Type: $type" <<<"$info" || fail "$topic is not $type: $info"
  sed -n '/Publishers/,/Subscribers/p' <<<"$info" | grep -q '/semfuse ' ||
    fail "the node does not publish $topic, which the RViz config shows: $info"
done <rviz_topics.txt
start rec_launch rosbag record -O launch.bag /semfuse/semantic_cloud __name:=rec_launch
REC_PID=$LAST_PID
wait_for 15 "the recorder of /semfuse" bash -c "rostopic info /semfuse/semantic_cloud | grep -q rec_launch"
rosbag play -q -d 1 --clock in.bag >play_launch.log 2>&1
sleep 1
stop "$LAUNCH_PID" INT
stop "$REC_PID" INT
wait_for 20 "the recorder's launch.bag" bash -c "[ -f launch.bag ] && [ ! -f launch.bag.active ]"
"$BUILD/semfuse-ros-check" --bag launch.bag --topic /semfuse/semantic_cloud --data seq \
  --min-clouds $((SCANS / 2)) || fail "too few clouds from the launched node (log: $WORK/launch.log)"
# (Not the node's own tf error: on a loaded machine a scan can wait out ~max_wait_s for its poses,
# the degradation step 2 tests; here the clouds are counted above.)
rviz_errors() {
  grep -rh "ERROR\|failed to load\|datatype/md5sum" launch.log "$ROS_LOG_DIR"/*/rviz*.log 2>/dev/null |
    grep -v "semfuse: no transform" || true
}
[ -z "$(rviz_errors)" ] || fail "errors while RViz loaded the config: $(rviz_errors)"

# 4. No ~config: the data decides, as for `semfuse run` (simulator data: configs/default.yaml).
start noconfig "$BUILD/semfuse_node" __name:=noconfig "_calibration:=$WORK/seq"
NOCONFIG_PID=$LAST_PID
wait_for 60 "the node without ~config to subscribe" bash -c "rostopic info /lidar/points | grep -q '/noconfig '"
stop "$NOCONFIG_PID" TERM
grep -q "no ~config: the networks of .*configs/default.yaml" noconfig.log ||
  fail "without ~config the node did not take configs/default.yaml: $(cat noconfig.log)"
grep -q "perception: real networks (.*rangeds" noconfig.log ||
  fail "without ~config the node does not run the LiDAR network: $(cat noconfig.log)"

stop "$MASTER_PID" TERM
echo "PASS: Odometry poses give the offline clouds; tf error names the frames; launch file + RViz config; no ~config = the networks"
