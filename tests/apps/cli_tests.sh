#!/usr/bin/env bash
# CLI tests of the `semfuse` command (ctest label `cli`): exit codes 0 / 1 / 2, --help of every
# command, and the outputs of sim, run, demo, detect and eval.
# Usage: cli_tests.sh SEMFUSE_BINARY CASE WORK_DIR   (exit 77 = skipped: shared data absent)
set -uo pipefail
SEMFUSE=$1
CASE=$2
WORK=$3/$CASE
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
SHARED=$ROOT/../shared/data
rm -rf "$WORK" && mkdir -p "$WORK"
cd "$WORK" || exit 1

fail() { echo "FAIL ($CASE): $*" >&2; exit 1; }
# expect CODE CMD...: runs CMD, checks its exit code, keeps stdout/stderr in out.txt / err.txt.
expect() {
  local want=$1; shift
  "$@" >out.txt 2>err.txt
  local got=$?
  [ "$got" -eq "$want" ] || { cat out.txt err.txt >&2; fail "'$*' exited $got, expected $want"; }
}
need_file() { [ -s "$1" ] || fail "missing or empty output $1"; }
need_shared() { [ -d "$SHARED/$1" ] || { echo "SKIP: $SHARED/$1 is absent"; exit 77; }; }
json_has() {  # json_has FILE KEY.PATH
  /usr/bin/python3 -c "import json,sys; d=json.load(open(sys.argv[1]));
for k in sys.argv[2].split('.'): d=d[k]" "$1" "$2" || fail "$1 has no key $2"
}

COMMANDS="taxonomy detect segment segment-scan lidar-stats run eval sim demo bench import map"
# nuscenes_fixture DIR: a synthetic nuScenes v1.0 root (tests/data/make_nuscenes_fixture.py).
nuscenes_fixture() {
  /usr/bin/python3 "$ROOT/tests/data/make_nuscenes_fixture.py" "$1" >/dev/null ||
    fail "the nuScenes fixture generator failed"
}
# ply_sources FILE...: the union of the 'sources' bits of semantic PLY clouds.
ply_sources() {
  /usr/bin/python3 - "$@" <<'PY'
import sys, numpy as np
bits = 0
for f in sys.argv[1:]:
    data = open(f, "rb").read()
    head, body = data.split(b"end_header\n", 1)
    props = [l.split() for l in head.decode().splitlines() if l.startswith("property")]
    size = {"float": 4, "uchar": 1, "ushort": 2, "uint": 4, "int": 4, "double": 8}
    dt = np.dtype([(p[2], {"float": "<f4", "uchar": "u1", "ushort": "<u2", "uint": "<u4",
                           "int": "<i4", "double": "<f8"}[p[1]]) for p in props])
    n = len(body) // dt.itemsize
    bits |= int(np.bitwise_or.reduce(np.frombuffer(body[: n * dt.itemsize], dt)["sources"]))
print(bits)
PY
}

case "$CASE" in
  help)
    expect 0 "$SEMFUSE" --help
    for c in $COMMANDS; do grep -q "$c" out.txt || fail "--help does not list $c"; done
    expect 0 "$SEMFUSE" --version
    grep -q "^semfuse " out.txt || fail "--version printed '$(cat out.txt)'"
    ;;
  help_commands)
    for c in $COMMANDS; do
      expect 0 "$SEMFUSE" "$c" --help
      grep -q "Usage: semfuse $c" out.txt || fail "$c --help has no usage line"
    done
    ;;
  unknown_command)
    expect 2 "$SEMFUSE" no-such-command
    grep -q "unknown command 'no-such-command'" err.txt || fail "message: $(cat err.txt)"
    [ "$(wc -l <err.txt)" -eq 1 ] || fail "error is not one line"
    ;;
  bad_usage)
    expect 2 "$SEMFUSE" run --out x             # --data missing
    expect 2 "$SEMFUSE" sim --seconds -1 --out x
    expect 2 "$SEMFUSE" demo --seconds 0 --out x
    expect 2 "$SEMFUSE" run --data . --out x --modules lidar,warp
    grep -q "warp" err.txt || fail "unknown module not named: $(cat err.txt)"
    expect 2 "$SEMFUSE" eval --kitti .
    ;;
  bench_outputs)
    expect 0 "$SEMFUSE" bench --out b --seconds 1 --combinations "lidar;lidar,cloud,map" \
      --threads 1 --model-repeats 2 --no-real-models
    need_file b/bench.md
    json_has b/bench.json combinations.lidar.threads.1.rate_hz
    json_has b/bench.json combinations.lidar,cloud,map.threads.1.stages
    json_has b/bench.json models.simulated-lidar-segmenter.ms_median
    json_has b/bench.json scene.scans
    grep -q "enet-cityscapes was not timed" b/bench.md ||
      fail "bench.md does not say that the ENet comparison is missing: $(tail -3 b/bench.md)"
    # The combinations run what demo and run use by default: configs/default.yaml's networks.
    grep -q "perception: real networks (lidar: rangeds-os0-128x512" b/bench.md ||
      fail "bench.md does not name the default networks: $(head -3 b/bench.md)"
    json_has b/bench.json combinations.lidar.threads.1.stages.lidar_segmentation.processed
    expect 0 "$SEMFUSE" bench --out s --seconds 1 --combinations "lidar" --threads 1 \
      --model-repeats 1 --no-real-models --perception simulated
    grep -q "perception: SIMULATED perception .* an ablation" s/bench.md ||
      fail "a simulated bench is not labelled as such: $(head -3 s/bench.md)"
    expect 2 "$SEMFUSE" bench --out s2 --perception sim --no-real-models
    grep -q "perception" err.txt || fail "a bad --perception is not named: $(cat err.txt)"
    expect 2 "$SEMFUSE" bench --out c --seconds 1 --combinations "lidar,warp" --no-real-models
    grep -q "warp" err.txt || fail "unknown module not named: $(cat err.txt)"
    [ ! -e c/bench.json ] || fail "a failed bench wrote c/bench.json"
    ;;
  runtime_failure)
    mkdir empty
    expect 1 "$SEMFUSE" run --data empty --out o
    grep -q "empty" err.txt || fail "the folder is not named: $(cat err.txt)"
    for what in sequence.yaml "velodyne/ + calib/" "labels/" "v1.0-\*/sample_data.json" rig.yaml; do
      grep -q "$what" err.txt || fail "the layouts looked for do not include $what: $(cat err.txt)"
    done
    printf 'runtime:\n  threads: many\n' >bad.yaml
    expect 2 "$SEMFUSE" run --config bad.yaml --data empty --out o  # a bad value: usage
    grep -q "bad.yaml" err.txt || fail "the config file is not named: $(cat err.txt)"
    ;;
  sim_writes_sequence)
    expect 0 "$SEMFUSE" sim --seed 3 --seconds 1 --out seq --no-progress
    need_file seq/calibration.yaml
    need_file seq/gt/voxel_map.bin
    ls seq/lidar/*.scan >/dev/null 2>&1 || fail "no scans written"
    ;;
  run_on_sequence)
    expect 0 "$SEMFUSE" sim --seed 4 --seconds 1 --out seq --no-progress
    expect 0 "$SEMFUSE" run --data seq --out r --no-progress
    grep -q "data layout: semfuse (detected from the folder)" err.txt ||
      fail "the detected layout is not said: $(cat err.txt)"
    grep -q "perception: models (the data is from the simulator; no --config, so the networks of .*configs/default.yaml" err.txt ||
      fail "the perception choice is not said: $(cat err.txt)"
    need_file r/metrics.json
    need_file r/report.md
    json_has r/metrics.json cloud.fused_fov.miou
    json_has r/metrics.json map.infinite.miou
    ls r/clouds/*.ply >/dev/null 2>&1 || fail "no clouds written"
    expect 0 "$SEMFUSE" eval --metrics r/metrics.json
    grep -q "cloud fused_fov" out.txt || fail "eval --metrics printed no table"
    ;;
  out_folder)
    # --out tells the truth: checked before anything runs, never mixing two runs, complete only
    # without INCOMPLETE, temporary files of killed writes removed.
    expect 0 "$SEMFUSE" sim --seed 4 --seconds 0.5 --out seq --no-progress
    : >afile
    expect 2 "$SEMFUSE" run --data seq --out afile --no-progress
    grep -q "^semfuse: error: --out 'afile' exists and is not a folder" err.txt ||
      fail "--out on a file: $(cat err.txt)"
    ! grep -q "data layout" err.txt || fail "the data was opened before --out was checked"
    expect 2 "$SEMFUSE" demo --seconds 1 --out afile --no-progress
    grep -q "^semfuse: error: --out 'afile' exists and is not a folder" err.txt ||
      fail "demo --out on a file: $(cat err.txt)"
    ! grep -q "simulating" err.txt || fail "the demo built its scene before --out was checked"
    expect 0 "$SEMFUSE" run --data seq --out r --no-progress
    [ ! -e r/INCOMPLETE ] || fail "a finished run left r/INCOMPLETE"
    need_file r/metrics.json
    before=$(md5sum r/metrics.json)
    expect 2 "$SEMFUSE" run --data seq --out r --no-progress
    grep -q "^semfuse: error: --out 'r' holds the outputs of an earlier run (.*metrics.json.*): --overwrite replaces them" err.txt ||
      fail "a second run into r: $(cat err.txt)"
    [ "$(md5sum r/metrics.json)" = "$before" ] || fail "the refused run touched r/metrics.json"
    # An earlier run's stale cloud and a killed write's temporary files are gone after --overwrite.
    cp "$(ls r/clouds/*.ply | head -1)" r/clouds/999999.ply
    printf 'partial' >r/.metrics.json.tmp-123-00000000deadbeef
    printf 'partial' >r/clouds/.000001.ply.tmp-123-00000000deadbeef
    expect 0 "$SEMFUSE" run --data seq --out r --overwrite --no-progress
    [ ! -e r/clouds/999999.ply ] || fail "a stale cloud of an earlier run survived --overwrite"
    [ -z "$(find r -name '.*.tmp-*')" ] || fail "temporary files left: $(find r -name '.*.tmp-*')"
    grep -q "removed 2 temporary file(s) of interrupted writes" err.txt || fail "not said: $(cat err.txt)"
    [ ! -e r/INCOMPLETE ] || fail "r/INCOMPLETE after the run"
    # Files no run writes are never deleted: refused even with --overwrite.
    printf 'my notes' >r/notes.txt
    expect 2 "$SEMFUSE" run --data seq --out r --overwrite --no-progress
    grep -q "holds files that no semfuse run writes (notes.txt)" err.txt || fail "foreign file: $(cat err.txt)"
    [ -f r/notes.txt ] || fail "notes.txt was deleted"
    # A run that fails leaves its folder marked INCOMPLETE.
    mkdir empty
    expect 1 "$SEMFUSE" run --data empty --out failed --no-progress
    [ -f failed/INCOMPLETE ] || fail "a failed run's folder is not marked INCOMPLETE"
    grep -q "semfuse run (pid [0-9]*) started writing this folder" failed/INCOMPLETE ||
      fail "INCOMPLETE says: $(cat failed/INCOMPLETE)"
    ;;
  input_messages)
    # Messages a new user met (issue #13): each names the file or key, in one line.
    /usr/bin/python3 - <<'PY'
import os, struct, zlib
os.makedirs("ko/velodyne", exist_ok=True)
os.makedirs("ko/image_2", exist_ok=True)
for i in range(2):  # a ring of points 10 m around the sensor
    pts = b"".join(struct.pack("<4f", 10 * (k % 7 - 3), 10, 0.1 * (k % 5), 0.5) for k in range(300))
    open(f"ko/velodyne/{i:06d}.bin", "wb").write(pts)
raw = b"".join(b"\0" + b"\x80" * (64 * 3) for _ in range(32))
chunk = lambda t, d: struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d))
png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 64, 32, 8, 2, 0, 0, 0))
       + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))
for i in range(2):
    open(f"ko/image_2/{i:06d}.png", "wb").write(png)
PY
    run_ko() { "$SEMFUSE" run --data ko --out "$1" --format kitti-odometry --modules cloud,map \
      --perception models --no-progress >out.txt 2>err.txt; }
    # A KITTI odometry folder without calib.txt: its images cannot be used; said, naming the file.
    run_ko o1 || fail "no calib.txt: exit $?: $(cat err.txt)"
    grep -q "no ko/calib.txt (camera intrinsics P2 and Tr), so its images are not used" err.txt ||
      fail "calib.txt not named: $(cat err.txt)"
    # times.txt / poses.txt that do not cover every scan.
    printf '0.0\n' >ko/times.txt
    run_ko o2 && fail "a short times.txt was accepted"
    grep -q "^semfuse: error: ko/times.txt: 1 time(s), but velodyne/ has scans up to 000001.bin" err.txt ||
      fail "short times.txt: $(cat err.txt)"
    printf '0.0\n0.1\n' >ko/times.txt
    printf '1 0 0 0 0 1 0 0 0 0 1 0\n' >ko/poses.txt
    run_ko o3 && fail "a short poses.txt was accepted"
    grep -q "^semfuse: error: ko/poses.txt: 1 pose(s), but velodyne/ has scans up to 000001.bin" err.txt ||
      fail "short poses.txt: $(cat err.txt)"
    # A camera name given as a list, in a pipeline config and in a plain folder's rig.yaml.
    printf 'runtime:\n  cameras: [[rgb0, rgb1]]\n' >cams.yaml
    expect 2 "$SEMFUSE" run --config cams.yaml --data ko --out o4
    grep -q "^semfuse: error: cams.yaml:2: field 'cameras' must be a camera name, got a list" err.txt ||
      fail "camera list in a config: $(cat err.txt)"
    mkdir -p pf/lidar && cp ko/velodyne/000000.bin pf/lidar/
    printf 'lidar:\n  preset: velodyne-hdl64\n  fields: [x, y, z, intensity]\n  types: [float32]\ncameras:\n  - name: [front]\n    width: 64\n    height: 32\n    fx: 50\n    fy: 50\n    cx: 31.5\n    cy: 15.5\n' >pf/rig.yaml
    expect 1 "$SEMFUSE" run --data pf --out o5 --no-progress
    grep -q "pf/rig.yaml:6: field 'name' must be a string, got a list" err.txt ||
      fail "camera list in rig.yaml: $(cat err.txt)"
    # A manifest input size the network cannot take: one line naming the manifest's fields (not
    # OpenCV's six lines of layer shapes).
    m=$ROOT/models/imageds-sim-224x128
    sed "s/width: 224/width: 833/; s|model: imageds-sim-224x128.onnx|model: $m/imageds-sim-224x128.onnx|" \
      "$m/imageds-sim-224x128.yaml" >w833.yaml
    cp ko/image_2/000000.png img.png
    expect 1 "$SEMFUSE" segment --model w833.yaml --image img.png
    [ "$(grep -c . err.txt)" -eq 1 ] || fail "not one line: $(cat err.txt)"
    grep -q "forward pass on a 1x3x128x833 input failed.*input.width x input.height" err.txt ||
      fail "width 833: $(cat err.txt)"
    ;;
  demo_outputs)
    # The simulated-perception ablation writes every output too, labelled as such.
    expect 0 "$SEMFUSE" demo --perception simulated --seconds 1.5 --out d --no-progress
    for f in metrics.json report.md timing.png map_topdown.png map.ply map.semfuse-map; do
      need_file "d/$f"
    done
    ls d/clouds/*.ply >/dev/null 2>&1 || fail "no clouds"
    ls d/images/rgb0/*_labels.png >/dev/null 2>&1 || fail "no label images"
    json_has d/metrics.json timing.stages.cloud_fusion.latency_ms_median
    grep -q "SIMULATED" d/metrics.json || fail "simulated perception is not labelled"
    grep -q "Perception in this run is simulated" d/report.md || fail "report does not say simulated"
    ;;
  demo_networks)
    # The default: the project's own networks (models/NAME/, no shared data needed) on the
    # built-in scene, those of configs/default.yaml.
    expect 0 "$SEMFUSE" demo --seconds 1.5 --out d --no-progress
    for f in metrics.json report.md timing.png map_topdown.png map.ply map.semfuse-map; do
      need_file "d/$f"
    done
    grep -q "rangeds-os0-128x512" d/metrics.json || fail "the LiDAR network did not run"
    grep -q "imageds-sim-384x224" d/metrics.json || fail "the RGB network did not run"
    json_has d/metrics.json cloud.lidar_only.miou
    json_has d/metrics.json cloud.fused_fov.miou
    /usr/bin/python3 -c "import json,sys; p=json.load(open('d/metrics.json'))['perception']
sys.exit('SIMULATED' in p)" || fail "network perception is labelled simulated"
    ;;
  detect_outputs)
    need_shared yolo_fastest_coco
    need_shared kitti_object_samples
    expect 0 "$SEMFUSE" detect --model "$ROOT/models/yolo-fastest-1.1.yaml" \
      --image "$SHARED/kitti_object_samples/image_2/000002.png" --json det.json --overlay det.png
    need_file det.json
    need_file det.png
    grep -q '"car"' det.json || fail "no car detected in KITTI 000002"
    expect 1 "$SEMFUSE" detect --model "$ROOT/models/yolo-fastest-1.1.yaml" --image det.json
    ;;
  eval_kitti)
    need_shared kitti_object_samples
    expect 0 "$SEMFUSE" run --config "$ROOT/configs/kitti-object.yaml" \
      --data "$SHARED/kitti_object_samples" --out k --no-progress
    expect 0 "$SEMFUSE" eval --kitti "$SHARED/kitti_object_samples" --clouds k/clouds --json k.json
    grep -q "^all" out.txt || fail "no summary row"
    json_has k.json in_car_box_car_percent
    json_has k.json away_car_percent
    ;;
  import_nuscenes)
    nuscenes_fixture nu
    expect 0 "$SEMFUSE" import nuscenes --root nu --out seq
    grep -q "scene-0001 (the first of 2 scenes" out.txt || fail "scene choice not said: $(cat out.txt)"
    grep -q "2 LiDAR key frames, 12 images of 6 cameras, 6 annotations" out.txt ||
      fail "import summary: $(cat out.txt)"
    for c in CAM_FRONT CAM_FRONT_RIGHT CAM_BACK_RIGHT CAM_BACK CAM_BACK_LEFT CAM_FRONT_LEFT; do
      grep -q "name: $c" seq/calibration.yaml || fail "camera $c missing from calibration.yaml"
      [ "$(ls seq/$c/image/*.png | wc -l)" -eq 2 ] || fail "camera $c: not 2 images"
    done
    grep -q "model: velodyne-hdl32e" seq/calibration.yaml || fail "LiDAR is not the HDL-32E"
    [ "$(ls seq/lidar/*.scan | wc -l)" -eq 2 ] || fail "not 2 scans"
    [ "$(wc -l <seq/nuscenes_samples.csv)" -eq 3 ] || fail "nuscenes_samples.csv rows"
    expect 0 "$SEMFUSE" import nuscenes --root nu --scene scene-0002 --out seq2
    [ "$(ls seq2/lidar/*.scan | wc -l)" -eq 1 ] || fail "scene-0002 has one key frame"
    expect 1 "$SEMFUSE" import nuscenes --root nu --scene scene-9 --out seq3
    grep -q "scene-0001, scene-0002" err.txt || fail "unknown scene does not list them: $(cat err.txt)"
    # A nuScenes scan through the KITTI reader is refused, not misread.
    scan=$(ls nu/samples/LIDAR_TOP/*.pcd.bin | head -1)
    # (lidar-stats reads the scan with the KITTI reader and needs no network: no shared data)
    expect 1 "$SEMFUSE" lidar-stats --scan "$scan" --lidar velodyne-hdl64
    grep -q "not KITTI (size fits 5 floats per point: nuScenes? use import nuscenes)" err.txt ||
      fail "KITTI reader on a .pcd.bin: $(cat err.txt)"
    grep -q "$(basename "$scan")" err.txt || fail "the scan file is not named: $(cat err.txt)"
    # A sequence without poses is a static sensor, not an error.
    cp -r seq2 nopose && rm nopose/poses_gt.csv && sed -i 's/poses: true/poses: false/' nopose/sequence.yaml
    expect 0 "$SEMFUSE" run --data nopose --out onp --modules cloud,map --perception models \
      --no-progress
    grep -q "not from the simulator; no --config, so the networks of .*real-networks.yaml" err.txt ||
      fail "default networks not named: $(cat err.txt)"
    grep -q "no poses (poses_gt.csv): a static sensor is assumed" err.txt ||
      fail "no poses: $(cat err.txt)"
    need_file onp/clouds/000000.ply
    expect 2 "$SEMFUSE" run --data seq --out o --perception simulated
    grep -q "simulated perception needs the simulator's ground truth" err.txt ||
      fail "simulated perception on real data: $(cat err.txt)"
    ;;
  run_nuscenes)
    need_shared enet_cityscapes_torch
    need_shared yolo_fastest_coco
    nuscenes_fixture nu
    expect 0 "$SEMFUSE" import nuscenes --root nu --out seq
    expect 0 "$SEMFUSE" run --data seq --out o --no-progress
    grep -q "perception: models" err.txt || fail "the choice of perception is not said"
    grep -q "the networks of .*real-networks.yaml" err.txt || fail "the default networks are not named"
    [ "$(ls o/clouds/*.ply | wc -l)" -eq 2 ] || fail "not one cloud per LiDAR key frame"
    bits=$(ply_sources o/clouds/*.ply) || fail "clouds unreadable"
    [ $((bits & 126)) -eq 126 ] || fail "not all six cameras contributed (sources bits $bits)"
    expect 0 "$SEMFUSE" eval --nuscenes nu --clouds o/clouds --json e.json
    grep -q "^all" out.txt || fail "no summary row"
    grep -q "false car" out.txt || fail "no false-car rate"
    # A run on the root itself imports the first scene into OUT/sequence and says so.
    expect 0 "$SEMFUSE" run --data nu --out o2 --no-progress
    grep -q "data layout: nuScenes root" err.txt || fail "run on the root: $(cat err.txt)"
    [ "$(ls o2/clouds/*.ply | wc -l)" -eq 2 ] || fail "run on the root: not 2 clouds"
    cmp -s o/clouds/000001.ply o2/clouds/000001.ply || fail "run on the root differs from the import"
    # Another scene: eval finds it in the run's metrics.json and refuses a contradicting --scene.
    expect 0 "$SEMFUSE" import nuscenes --root nu --scene scene-0002 --out seq2
    expect 0 "$SEMFUSE" run --data seq2 --out o3 --no-progress
    expect 0 "$SEMFUSE" eval --nuscenes nu --clouds o3/clouds/
    grep -q "nuScenes scene-0002 against" out.txt || fail "eval took another scene: $(cat out.txt)"
    [ "$(grep -c '^00000' out.txt)" -eq 1 ] || fail "scene-0002 has one key frame: $(cat out.txt)"
    expect 1 "$SEMFUSE" eval --nuscenes nu --clouds o3/clouds --scene scene-0001
    grep -q "are of scene-0002" err.txt || fail "contradicting --scene: $(cat err.txt)"
    # The in-box point counts equal the fixture's own (independent) count: frames, quaternions,
    # the LiDAR axes and the camera views are all on the path.
    /usr/bin/python3 - e.json nu/expected.json <<'PY' || fail "in-box counts differ from the fixture"
import json, sys
e, x = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
for i, f in enumerate(x["frames"]):
    got = e["frames"][f"{i:06d}"]
    assert got["in_car_box_points"] == f["in_car_box"], (i, got, f)
    assert got["in_pedestrian_box_points"] == f["in_pedestrian_box"], (i, got, f)
    assert got["away_points"] > 1000, got
PY
    ;;
  own_data_doc)
    # docs/own-data.md's worked example, as written: its files, then its commands.
    /usr/bin/python3 - "$ROOT/docs/own-data.md" <<'PY' || fail "cannot extract the worked example"
import os, re, sys
text = open(sys.argv[1]).read()
blocks = re.findall(r"^```(\w+) (\S+)\n(.*?)^```", text, re.S | re.M)
assert any(k == "sh" for k, _, _ in blocks), "no sh example block"
for kind, name, body in blocks:
    target = "example.sh" if kind == "sh" else name
    os.makedirs(os.path.dirname(target) or ".", exist_ok=True)
    open(target, "w").write(body)
PY
    need_file mydata/rig.yaml
    mkdir -p bin && ln -sf "$SEMFUSE" bin/semfuse
    PATH="$PWD/bin:$PATH" expect 0 bash -e example.sh
    grep -q "000000.ply" out.txt && grep -q "000001.ply" out.txt || fail "no clouds: $(cat out.txt)"
    grep -q "data layout: plain folder" err.txt || fail "layout not said: $(cat err.txt)"
    grep -q "2 scans, 1 cameras, poses: none, static sensor" err.txt ||
      fail "plain folder not described: $(cat err.txt)"
    # Every point of the 19-byte layout reaches the semantic cloud.
    n=$(/usr/bin/python3 -c "import os; print(os.path.getsize('mydata/lidar/000000.bin') // 19)")
    [ "$n" -gt 1000 ] || fail "the example wrote $n points"
    grep -aq "^element vertex $n\$" out/clouds/000000.ply || fail "cloud 000000 lacks points of $n"
    # The wrong layout the document shows is refused with file and layout named.
    sed -i 's/  types: \[float32, float32, float32, uint8, uint16, float32\]/  types: [float32]/' \
      mydata/rig.yaml
    # (The exit code of a run whose every scan is damaged is not this test's business.)
    "$SEMFUSE" run --data mydata --out out2 --modules cloud,map --no-progress >out.txt 2>err.txt
    grep -q "000000.bin': 93100 bytes is not a whole number of 24-byte points" err.txt ||
      fail "wrong layout: $(cat err.txt)"
    grep -q "x:float32, y:float32, z:float32, intensity:float32, ring:float32" err.txt ||
      fail "the declared layout is not named: $(cat err.txt)"
    ;;
  taxonomy)
    expect 0 "$SEMFUSE" taxonomy
    grep -q "person" out.txt || fail "default taxonomy does not list person"
    printf 'name: t\nclasses:\n  - {name: a, color: [1,2]}\n' >bad.yaml
    expect 1 "$SEMFUSE" taxonomy --file bad.yaml
    grep -q "bad.yaml" err.txt || fail "file not named: $(cat err.txt)"
    ;;
  map_info_export_query)
    expect 0 "$SEMFUSE" demo --seconds 1.5 --out d --no-progress
    M=d/map.semfuse-map
    expect 0 "$SEMFUSE" map info "$M"
    grep -q "^voxels *[1-9]" out.txt || fail "info shows no voxels: $(cat out.txt)"
    grep -q "^resolution *0.25 m" out.txt || fail "info shows no resolution: $(cat out.txt)"
    grep -q "^bounds (m)" out.txt || fail "info shows no bounds: $(cat out.txt)"
    # The histogram counts every non-empty voxel once.
    voxels=$(sed -n 's/^voxels *[0-9]* stored, \([0-9]*\) non-empty.*/\1/p' out.txt)
    sum=$(awk '/^classes/{on=1; next} on{s+=$3} END{print s}' out.txt)
    [ "$voxels" = "$sum" ] || fail "histogram sums to $sum, not $voxels voxels"
    expect 0 "$SEMFUSE" map export "$M" --out m.ply --probabilities
    need_file m.ply
    head -c 3000 m.ply | grep -aq "element vertex $voxels" || fail "PLY does not hold $voxels voxels"
    head -c 3000 m.ply | grep -aq "property float prob_person" || fail "no probabilities in PLY"
    ls .m.ply.tmp-* >/dev/null 2>&1 && fail "export left a temporary file"
    # Query the first exported voxel: its class must be the one the PLY says.
    read -r x y z label < <(/usr/bin/python3 - m.ply <<'PY'
import struct, sys
data = open(sys.argv[1], 'rb').read()
head, body = data.split(b'end_header\n', 1)
props = [l.split()[1:] for l in head.decode().splitlines() if l.startswith('property')]
fmt = '<' + ''.join({'float': 'f', 'uchar': 'B', 'ushort': 'H'}[t] for t, _ in props)
row = struct.unpack_from(fmt, body, 0)
names = [n for _, n in props]
print(*(row[names.index(k)] for k in ('x', 'y', 'z', 'label')))
PY
)
    expect 0 "$SEMFUSE" map query "$M" --at "$x,$y,$z"
    grep -q "class $label " out.txt || fail "query at $x,$y,$z does not give class $label: $(cat out.txt)"
    [ "$(grep -c '^  ' out.txt)" -eq 15 ] || fail "query does not list 15 class probabilities"
    expect 0 "$SEMFUSE" map query "$M" --at 1e5,1e5,1e5
    grep -q "no voxel" out.txt || fail "empty space gave: $(cat out.txt)"
    expect 2 "$SEMFUSE" map query "$M" --at 1,2
    # Damaged files: exit 1 and one line naming the file.
    size=$(stat -c %s "$M")
    head -c $((size / 2)) "$M" >truncated.semfuse-map
    /usr/bin/python3 -c "import sys; b=bytearray(open(sys.argv[1],'rb').read()); b[len(b)//3]^=0x55
open(sys.argv[2],'wb').write(b)" "$M" corrupt.semfuse-map
    printf 'not a map' >junk.semfuse-map
    for bad in truncated corrupt junk missing; do
      for sub in info "export --out x.ply" "query --at 0,0,0"; do
        # shellcheck disable=SC2086
        expect 1 "$SEMFUSE" map $sub "$bad.semfuse-map"
        [ "$(wc -l <err.txt)" -eq 1 ] || fail "map $sub $bad: not one line: $(cat err.txt)"
        grep -q "$bad.semfuse-map" err.txt || fail "map $sub $bad: file not named: $(cat err.txt)"
      done
    done
    [ ! -e x.ply ] || fail "a failed export wrote x.ply"
    ;;
  export_bag_without_ros)
    # A semfuse without semfuse-export-bag beside it (a build without ROS) says so in one line.
    expect 0 "$SEMFUSE" --help
    grep -q "export-bag" out.txt || fail "--help does not list export-bag"
    mkdir -p alone && cp "$SEMFUSE" alone/semfuse
    expect 1 alone/semfuse export-bag seq out.bag
    [ "$(wc -l <err.txt)" -eq 1 ] || fail "not one line: $(cat err.txt)"
    grep -q "built without ROS" err.txt || fail "no 'built without ROS': $(cat err.txt)"
    [ ! -e out.bag ] || fail "a bag was written"
    ;;
  *)
    fail "unknown case"
    ;;
esac
echo "ok ($CASE)"
