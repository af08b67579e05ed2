#!/usr/bin/python3
"""Writes the small hand-made seed inputs of the fuzz targets into fuzz/seeds/<target>/, and
the inputs that crashed (or were silently accepted) before the fixes of issue #13 into
fuzz/regress/<target>/ (crashers found by scripts/fuzz.sh are copied there as they are).

Binary formats (scan, GT voxel map, map file, KITTI bin, .label) are generated here so that each
seed is a few hundred bytes (files from real runs are megabytes: slow to mutate). The checksums
are left zero: the fuzz targets repair them. scripts/fuzz.sh adds more seeds at run time from
configs/, models/ and ../shared/data (never copied into the tree).

Usage: fuzz/make_seeds.py   (rewrites fuzz/seeds/)
"""
import pathlib
import struct

ROOT = pathlib.Path(__file__).resolve().parent / "seeds"
REGRESS = pathlib.Path(__file__).resolve().parent / "regress"


def put(target, name, data, root=ROOT):
    d = root / target
    d.mkdir(parents=True, exist_ok=True)
    (d / name).write_bytes(data if isinstance(data, bytes) else data.encode())


def scan(n, labels):
    b = b"SFSCAN01" + struct.pack("<IIQq", 1, 1 if labels else 0, n, 1000)
    for axis in range(3):
        b += struct.pack(f"<{n}f", *[0.5 * i + axis for i in range(n)])
    b += struct.pack(f"<{n}f", *[0.1] * n)                    # intensity
    b += struct.pack(f"<{n}i", *[1000 * i for i in range(n)])  # time offsets
    b += struct.pack(f"<{n}H", *[i % 3 for i in range(n)])     # rings
    b += struct.pack(f"<{n}H", *[i for i in range(n)])         # columns
    if labels:
        b += bytes([i % 15 for i in range(n)])
    return b + b"\0" * 8


def gt_voxels(n):
    b = b"SFVOXEL1" + struct.pack("<IIdQ", 1, 0, 0.25, n)
    for i in range(n):
        b += struct.pack("<iiiBI", i, -i, 2 * i, i % 15, 10 + i)
    return b + b"\0" * 8


def map_file(mode, window, window_seconds=0.0, expiry_blocks=1):
    """A map with one block of two voxels (15 classes), in the layout of map_store.hpp."""
    classes = 15
    has_window = mode != 0
    has_base = mode != 1
    off = 12 if has_window else 10
    if has_base:
        off += 2 * classes
    if has_window:
        off = (off + 3) & ~3
        off += 4 + 2 * window + window * classes
    stride = (off + 3) & ~3
    body = struct.pack("<IfBBBBIdfI", classes, 0.25, mode, 0, 0, 0, window, window_seconds, 1e-3,
                       stride)
    body += struct.pack("<q", 200)                               # latest stamp
    body += struct.pack("<Q", 2) + struct.pack("<Qq", 7, 100) + struct.pack("<Qq", 8, 200)
    if has_window:
        body += struct.pack("<Q", 1) + struct.pack("<IqQ", 1, 200, expiry_blocks)
        body += struct.pack("<Q", 5) * expiry_blocks
    else:
        body += struct.pack("<Q", 0)
    body += struct.pack("<Q", 1) + struct.pack("<QQ", 5, 0b11)  # one block, voxels 0 and 1
    for v in range(2):
        rec = bytearray(stride)
        struct.pack_into("<IHHH", rec, 0, 3 + v, 100, 200, 300)
        if has_window:
            rec[10], rec[11] = 0, 1  # ring head, size
        if has_base:
            for k in range(classes):
                struct.pack_into("<H", rec, (12 if has_window else 10) + 2 * k, 300 + 10 * k)
        body += bytes(rec)
    head = b"SEMFMAP\n" + struct.pack("<II", 1, 0)
    total = len(head) + 16 + len(body) + 8
    return head + struct.pack("<QQ", total, 0) + body + b"\0" * 8


def regress():
    """Inputs that crashed the readers (or the process) before their fix."""
    # 2^62 + 3 points: 32 + n·24 + 8 wrapped to the file size, resize() threw length_error.
    b = bytearray(scan(3, False))
    struct.pack_into("<Q", b, 16, (1 << 62) + 3)
    put("seq_scan", "wrapped_point_count", bytes(b), REGRESS)
    # n·17 ≡ 20 (mod 2^64): the GT voxel map's size check wrapped the same way.
    inv17 = pow(17, -1, 1 << 64)
    b = bytearray(gt_voxels(0))
    struct.pack_into("<Q", b, 24, (20 * inv17) % (1 << 64))
    put("seq_gt_map", "wrapped_voxel_count", bytes(b[:-8]) + b"\0" * 20 + b"\0" * 8, REGRESS)
    head = ("ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty float x\n"
            "property float y\nproperty float z\nend_header\n")
    # std::bad_alloc without a file name; 30 M vertices in 2.8 KB took 2.4 GB first.
    put("ply", "vertex_count_2p64", head.format(18446744073709551615) + "x" * 64, REGRESS)
    put("ply", "vertex_count_30M", head.format(30000000) + "x" * 2800, REGRESS)
    put("ply", "vertex_count_abc", head.format("abc"), REGRESS)
    # window_seconds 1e300: latest_stamp − from_seconds(1e300) overflowed on the next scan.
    put("map_file", "window_seconds_1e300", map_file(1, 3, window_seconds=1e300), REGRESS)
    # An empty expiry list: memcpy(nullptr, p, 0) on load (UBSan: null argument).
    put("map_file", "empty_expiry_list", map_file(2, 3, expiry_blocks=0), REGRESS)
    # A 300-byte path component: std::filesystem::filesystem_error escaped config resolution.
    put("pipeline_config", "long_path_component",
        "models:\n  lidar_segmenter: models/" + "m" * 300 + ".yaml\n", REGRESS)
    put("model_manifest", "long_path_component",
        "name: l\ntask: detection\nformat: onnx\nfiles: {model: " + "x" * 300 + "}\n", REGRESS)
    # Learning class 2^31 − 1: the class-name list was allocated from it (signed overflow, then
    # std::length_error).
    put("skitti_mapping", "huge_learning_class",
        "labels: {0: unlabeled}\nlearning_map: {0: 2147483647}\nlearning_map_inv: {0: 0}\n",
        REGRESS)
    # A list as a map key: yaml-cpp's TypedBadConversion escaped check_keys.
    put("taxonomy", "list_as_key", "? [name, classes]\n: 1\n", REGRESS)
    put("label_mapping", "list_as_key", "? [a]\n: 1\nnative_classes: [a]\nmapping: {a: car}\n",
        REGRESS)


def main():
    put("seq_scan", "three_points_labels", scan(3, True))
    put("seq_scan", "five_points", scan(5, False))
    put("seq_scan", "empty", scan(0, False))
    put("seq_gt_map", "four_voxels", gt_voxels(4))
    put("seq_gt_map", "empty", gt_voxels(0))
    for mode, window in ((0, 0), (1, 3), (2, 3)):
        put("map_file", f"mode{mode}", map_file(mode, window))
    put("seq_stamps", "three", "index,stamp_ns\n0,100\n1,200\n2,350\n")
    put("seq_poses", "two", "stamp_ns,tx,ty,tz,qx,qy,qz,qw\n0,0,0,1,0,0,0,1\n"
        "100000000,1.5,0.2,1,0,0,0.0998,0.995\n")
    put("seq_boxes", "rows", "frame,stamp_ns,instance_id,label,x0,y0,x1,y1,visible_pixels\n"
        "0,50,3,7,10.5,20,40,60,900\n2,150,4,6,0,0,5,5,12\n")
    put("seq_calibration", "one_camera",
        "lidar:\n  model: os0\n  columns: 64\n  rate_hz: 10\n  min_range_m: 0.5\n"
        "  max_range_m: 50\n  beam_elevation_rad: [0.1, 0.0, -0.1]\n"
        "  T_B_S: {translation: [0, 0, 0.1], quaternion_xyzw: [0, 0, 0, 1]}\n"
        "cameras:\n  - name: rgb0\n    kind: rgb\n    has_depth: true\n    width: 64\n"
        "    height: 48\n    fx: 50\n    fy: 50\n    cx: 32\n    cy: 24\n"
        "    distortion_k1_k2_p1_p2_k3: [0.01, 0, 0, 0, 0]\n    rate_hz: 20\n"
        "    depth_max_m: 20\n"
        "    T_B_S: {translation: [0.1, 0, 0], quaternion_xyzw: [0.5, -0.5, 0.5, -0.5]}\n"
        "  - name: thermal\n    kind: thermal\n    width: 32\n    height: 24\n    fx: 30\n"
        "    fy: 30\n    cx: 16\n    cy: 12\n"
        "    T_B_S: {translation: [0, 0, 0], quaternion_xyzw: [0, 0, 0, 1]}\n")
    put("seq_metadata", "complete",
        "format: semfuse-sequence\nversion: 1\nname: \"fuzz\"\nsource: \"hand\"\nseed: 3\n"
        "duration_s: 0.3\ntaxonomy: \"uav15\"\nclasses: [\"unlabeled\", \"building\"]\n"
        "lidar: {scans: 2}\ncameras:\n  - {name: rgb0, frames: 1}\n"
        "gt: {poses: true, voxel_map: false}\n")
    put("kitti_calib", "object",
        "P0: 707 0 604 0 0 707 180 0 0 0 1 0\nP2: 707 0 604 45 0 707 180 -0.3 0 0 1 0.004\n"
        "R0_rect: 0.9999 0.0098 -0.0074 -0.0098 0.9999 -0.0043 0.0074 0.0044 0.9999\n"
        "Tr_velo_to_cam: 0.0004 -0.9999 -0.0081 -0.0120 0.0102 0.0081 -0.9999 -0.0540 "
        "0.9999 0.0005 0.0102 -0.2921\n")
    put("kitti_calib", "odometry",
        "P2: 718 0 607 45 0 718 185 -0.1 0 0 1 0.003\n"
        "Tr: 0.0004 -0.9999 -0.0081 -0.0120 0.0102 0.0081 -0.9999 -0.0540 "
        "0.9999 0.0005 0.0102 -0.2921\n")
    put("kitti_label", "two",
        "Car 0.00 0 -1.58 587.0 173.3 614.1 200.1 1.65 1.67 3.64 -0.65 1.71 46.70 -1.59\n"
        "Pedestrian 0.00 1 0.21 423.2 173.7 433.4 224.0 1.60 0.38 0.30 -5.88 1.58 26.15 0.00\n")
    put("kitti_poses", "two", "1 0 0 0 0 1 0 0 0 0 1 0\n"
        "0.999 0.0 0.0447 0.5 0 1 0 0.01 -0.0447 0 0.999 1.2\n")
    put("kitti_times", "three", "0.000000e+00\n1.037359e-01\n2.073381e-01\n")
    put("kitti_bin", "four_points", struct.pack("<16f", *[0.5 * i for i in range(16)]))
    put("skitti_label", "eight", struct.pack("<8I", 0, 10, 40, 0x20000 | 10, 252, 44, 48, 70))
    put("ply", "binary",
        b"ply\nformat binary_little_endian 1.0\ncomment class 0 unlabeled\nelement vertex 2\n"
        b"property float x\nproperty float y\nproperty float z\nproperty uchar label\n"
        b"property ushort sources\nend_header\n" +
        struct.pack("<fffBH", 1, 2, 3, 4, 5) + struct.pack("<fffBH", 6, 7, 8, 9, 10))
    put("ply", "ascii", "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\n"
        "property float y\nproperty double z\nproperty int label\nend_header\n1 2 3 4\n5 6 7 8\n")
    put("taxonomy", "small", "name: t\nclasses:\n  - {name: unlabeled, color: [0, 0, 0], "
        "ignore_in_eval: true}\n  - {name: car, color: [0, 0, 255], smoothing_alpha: 0.3, "
        "dynamic: true}\n")
    put("label_mapping", "small", "name: m\nnative_classes: [person, car, tree]\n"
        "mapping: {person: person, car: car, tree: null}\n")
    put("skitti_mapping", "small", "labels: {0: unlabeled, 10: car, 40: road}\n"
        "learning_map: {0: 0, 10: 1, 40: 2}\nlearning_map_inv: {0: 0, 1: 10, 2: 40}\n")
    put("model_manifest", "detector",
        "name: d\ntask: detection\nformat: darknet\nfiles: {model: model.onnx, config: model.cfg}\n"
        "input: {width: 64, height: 64, mean: [0, 0, 0], std: [1, 1, 1]}\n"
        "classes: {mapping: {native_classes: [person, car], mapping: {person: person, car: car}},"
        " names_file: names.txt}\n"
        "detector: {head: yolo_darknet, anchors: [{stride: 16, sizes_px: [[10, 14], [23, 27]]}]}\n")
    put("model_manifest", "lidar",
        "name: l\ntask: lidar_segmentation\nformat: onnx\nfiles: {model: model.onnx}\n"
        "input: {height: 32, width: 512, mean: [1, 2, 3, 4, 5], std: [1, 1, 1, 1, 1]}\n"
        "projection: {row_mode: beam_table, lidar: os0-128, ring_stride: 2}\n"
        "classes: {mapping: {native_classes: [car], mapping: {car: car}}}\n"
        "segmenter: {outputs: logits, back_projection: knn, knn_k: 5, knn_window: 5}\n")
    put("pipeline_config", "small", "taxonomy: \"\"\nmodules: {map: true}\n"
        "runtime: {threads: 1}\nmap: {mode: both, window_scans: 5, window_seconds: 2.5}\n"
        "models: {lidar_segmenter: models/x.yaml}\n")
    put("sim_config", "small", "seed: 3\n")


if __name__ == "__main__":
    main()
    regress()
