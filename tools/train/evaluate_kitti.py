#!/usr/bin/env python3
"""Sim-to-real check of a LiDAR segmenter trained on the simulated HDL-64E: the real C++ stage
(build/time_stage: RangeProjection + LidarSegmenter with the shipped manifest and ONNX) on real
KITTI scans from ../shared/data, scored against their labels.

  /usr/bin/python3 tools/train/evaluate_kitti.py --manifest models/NAME/NAME.yaml \
      --out tools/train/runs/hdl64/eval_kitti.json

1. SqueezeSeg samples (KITTI raw 2011_09_26_drive_0001, 4 scans as 64x512 front-90-degree range
   images with per-pixel car / pedestrian / cyclist labels): `semfuse eval --squeezeseg --model`
   (car IoU: network car vs SqueezeSeg car; car+truck IoU: network car or truck).
2. KITTI object frames (3 full 360-degree scans with 3D boxes): per labelled box (Car, Van, Truck,
   Pedestrian, Cyclist) the share of the points inside the box (above its bottom 10 cm: no road)
   that the network gives the box's class (`semfuse eval --kitti` scores car boxes only).
"""
import argparse
import glob
import json
import os
import subprocess
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, HERE)
import semfuse_data as sd  # noqa: E402

BOX_CLASS = {"Car": "car", "Van": "car", "Truck": "truck", "Pedestrian": "person",
             "Person_sitting": "person", "Cyclist": "bicycle"}


def run_stage(manifest, models, bins, tmp):
    """Labels (taxonomy indices) per point of each .bin from the real C++ stage."""
    out = subprocess.run([os.path.join(ROOT, "build", "time_stage"), manifest, models, "1"] + bins
                         + ["--labels-out", tmp], capture_output=True, text=True, check=True)
    return [np.fromfile(os.path.join(tmp, os.path.basename(b) + ".labels"), np.uint8)
            for b in bins], out.stdout.strip()


def read_calib(path):
    c = {}
    for line in open(path):
        if ":" in line:
            k, v = line.split(":", 1)
            c[k.strip()] = np.array([float(x) for x in v.split()])
    tr = np.vstack([c["Tr_velo_to_cam"].reshape(3, 4), [0, 0, 0, 1]])
    r0 = np.eye(4)
    r0[:3, :3] = c["R0_rect"].reshape(3, 3)
    return r0 @ tr


def in_box(p_rect, h, w, l, x, y, z, ry):
    d = p_rect - np.array([x, y, z])
    c, s = np.cos(ry), np.sin(ry)
    lx = c * d[:, 0] - s * d[:, 2]          # R(ry)^T (p - loc), R about the camera's y axis
    lz = s * d[:, 0] + c * d[:, 2]
    return (np.abs(lx) <= l / 2) & (np.abs(lz) <= w / 2) & (d[:, 1] >= -h) & (d[:, 1] <= -0.1)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--manifest", required=True)
    ap.add_argument("--models", default=os.path.join(ROOT, "models"))
    shared = os.path.join(ROOT, "..", "shared", "data")
    ap.add_argument("--squeezeseg", default=os.path.join(shared, "squeezeseg_kitti_range_samples"))
    ap.add_argument("--kitti-object", default=os.path.join(shared, "kitti_object_samples"))
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    tmp = "/tmp/semfuse-eval-kitti"
    os.makedirs(tmp, exist_ok=True)
    res = {"manifest": os.path.relpath(args.manifest, ROOT)}

    sq = os.path.join(tmp, "squeezeseg.json")
    out = subprocess.run([os.path.join(ROOT, "build", "release", "semfuse"), "eval", "--squeezeseg",
                          args.squeezeseg, "--model", args.manifest, "--models-root", args.models,
                          "--json", sq], capture_output=True, text=True, check=True)
    print(out.stdout.strip())
    res["squeezeseg"] = json.load(open(sq))
    kdir = args.kitti_object
    frames = sorted(os.path.basename(f)[:-4] for f in glob.glob(os.path.join(kdir, "velodyne", "*.bin")))
    if frames:
        bins = [os.path.join(kdir, "velodyne", fr + ".bin") for fr in frames]
        labs, _ = run_stage(args.manifest, args.models, bins, tmp)
        boxes = []
        for fr, b, lab in zip(frames, bins, labs):
            p = np.fromfile(b, "<f4").reshape(-1, 4)
            T = read_calib(os.path.join(kdir, "calib", fr + ".txt"))
            pr = (np.c_[p[:, :3], np.ones(len(p))] @ T.T)[:, :3]
            for line in open(os.path.join(kdir, "label_2", fr + ".txt")):
                t = line.split()
                if t[0] not in BOX_CLASS:
                    continue
                h, w, l, x, y, z, ry = map(float, t[8:15])
                m = in_box(pr, h, w, l, x, y, z, ry)
                want = sd.CLASSES.index(BOX_CLASS[t[0]])
                got = lab[m]
                names, counts = np.unique(got, return_counts=True)
                boxes.append({"frame": fr, "type": t[0], "distance_m": round(float(np.hypot(x, z)), 1),
                              "points": int(m.sum()),
                              "share_as_class": round(float(np.mean(got == want)) * 100, 1)
                              if m.any() else None,
                              "labels": {sd.CLASSES[k]: int(n) for k, n in zip(names, counts)}})
                print(f"  KITTI {fr} {t[0]:<10} at {boxes[-1]['distance_m']:5.1f} m: "
                      f"{m.sum():4d} points, {boxes[-1]['share_as_class']} % as "
                      f"{BOX_CLASS[t[0]]}; {boxes[-1]['labels']}")
        res["kitti_object_boxes"] = boxes
    with open(args.out, "w") as fh:
        json.dump(res, fh, indent=1)
    print("wrote", args.out)


if __name__ == "__main__":
    main()
