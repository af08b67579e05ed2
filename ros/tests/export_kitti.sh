#!/usr/bin/env bash
# semfuse export-bag on real KITTI data (ctest -L ros): the KITTI object samples and a SemanticKITTI
# scan from ../shared/data become bags that rosbag reads back with the topics a user expects —
# one PointCloud2 per scan on /lidar/points with x y z intensity (and `label` for SemanticKITTI,
# the dataset's labels mapped into the taxonomy), images with camera info, and /tf.
# Skips (exit 77) when ../shared/data is absent. Usage: export_kitti.sh SEMFUSE WORK_DIR
set -euo pipefail
SEMFUSE=$1
WORK=$2
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
DATA=$ROOT/../shared/data
if [ ! -d "$DATA/kitti_object_samples" ] || [ ! -d "$DATA/mmdet3d_testdata_tiny/semantickitti" ]; then
  echo "SKIP: $DATA (kitti_object_samples, mmdet3d_testdata_tiny) is absent"
  exit 77
fi
rm -rf "$WORK" && mkdir -p "$WORK"
"$SEMFUSE" export-bag "$DATA/kitti_object_samples" "$WORK/object.bag" --format kitti-object
"$SEMFUSE" export-bag "$DATA/mmdet3d_testdata_tiny/semantickitti/sequences/00" "$WORK/semkitti.bag" \
  --format semantic-kitti --semantic-kitti-yaml "$DATA/semantickitti_config/semantic-kitti.yaml"
/usr/bin/python3 - "$WORK" "$DATA" <<'PY'
import glob, os, sys
import rosbag

work, data = sys.argv[1], sys.argv[2]

def read(path):
    clouds, images, infos, tf = [], 0, 0, 0
    with rosbag.Bag(path) as bag:
        for topic, msg, _ in bag.read_messages():
            kind = msg._type
            if topic == "/lidar/points":
                assert kind == "sensor_msgs/PointCloud2", kind
                clouds.append(msg)
            elif kind == "sensor_msgs/Image":
                images += 1
            elif kind == "sensor_msgs/CameraInfo":
                infos += 1
            elif kind == "tf2_msgs/TFMessage":
                tf += 1
    return clouds, images, infos, tf

clouds, images, infos, tf = read(os.path.join(work, "object.bag"))
scans = sorted(glob.glob(os.path.join(data, "kitti_object_samples/velodyne/*.bin")))
assert len(clouds) == len(scans), (len(clouds), len(scans))
for c, path in zip(clouds, scans):
    names = [f.name for f in c.fields]
    for f in ("x", "y", "z", "intensity"):
        assert f in names, (f, names)
    points = os.path.getsize(path) // 16  # KITTI: 4 float32 per point
    assert c.width * c.height <= points and c.width * c.height > points * 0.5, (c.width, points)
assert images >= len(scans) and infos >= len(scans), (images, infos)
assert tf > 0
print(f"kitti-object: {len(clouds)} clouds, {images} images, {infos} camera infos, {tf} tf")

clouds, _, _, _ = read(os.path.join(work, "semkitti.bag"))
assert len(clouds) == 1, len(clouds)
names = [f.name for f in clouds[0].fields]
assert "label" in names, names
print(f"semantic-kitti: 1 cloud with fields {names}")
PY
echo "PASS"
