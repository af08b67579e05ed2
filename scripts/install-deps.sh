#!/usr/bin/env bash
# Installs every Debian package semfuse needs to build, test, run the demo and the benchmarks.
# Idempotent: does nothing (and needs no network) when all packages are present.
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build pkg-config clang-format
  libeigen3-dev libfmt-dev libspdlog-dev libyaml-cpp-dev libcli11-dev
  libopencv-dev libtbb-dev libembree-dev libabsl-dev liboctomap-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  python3 python3-torch python3-onnx python3-opencv  # check-layering.py, CLI tests, export_mininet3d.py
  # ROS 1 (ros/: semfuse_node, semfuse-export-bag; docs/ros.md): Debian 12's own packages.
  ros-core rosbash python3-rosbag catkin
  libroscpp-dev librosbag-dev librosbag-storage-dev libtf2-ros-dev libcv-bridge-dev
  libsensor-msgs-dev libnav-msgs-dev libvisualization-msgs-dev libdiagnostic-msgs-dev
  ros-std-msgs ros-geometry-msgs ros-sensor-msgs                 # .msg files (rosbag play, rostopic)
  python3-sensor-msgs python3-geometry-msgs python3-tf2-msgs     # rostopic in the ROS tests
  python3-nav-msgs python3-visualization-msgs python3-diagnostic-msgs
  python3-yaml rviz xvfb  # the ROS tests load ros/rviz/semfuse.rviz in RViz on an Xvfb display
  libcpp-httplib-dev  # the browser viewer's HTTP server (web/server; cmake SEMFUSE_VIEWER)
  libjs-three         # three.js for the viewer page, served from /usr/share/javascript/three
  chromium            # headless browser of the viewer's browser tests (ctest -L web)
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi

echo "install-deps: installing ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
