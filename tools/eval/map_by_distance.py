#!/usr/bin/env python3
"""Map accuracy by distance from the flight: how good the semantic map is near the path and far
from it, per class, with the confusion matrix (rows = GT, columns = prediction).

  semfuse sim --seed 11 --seconds 15 --out S        # the sequence the run used (GT map, poses)
  semfuse run --config configs/default.yaml --data S --out R    # or: semfuse demo --seed 11
  /usr/bin/python3 tools/eval/map_by_distance.py R/map.ply S [--bands 0,10,20,30,60] [--json F]

Scoring as `metrics.json: map.infinite` (docs/evaluation.md): every map voxel (its mean
position -> 0.25 m GT voxel) against the GT voxel map's majority label; classes absent from the
ground truth are not scored, `unlabeled` GT is ignored. A voxel's distance is the smallest
distance from its position to the GT trajectory (poses_gt.csv, every `--pose-stride`-th pose):
its best view. Needs numpy only.
"""
import argparse
import json
import struct
import sys

import numpy as np


def read_ply(path):
    """x, y, z and label of a binary little-endian PLY written by semfuse (any extra properties)."""
    with open(path, "rb") as f:
        data = f.read()
    end = data.find(b"end_header\n")
    if not data.startswith(b"ply\n") or end < 0:
        raise SystemExit(f"{path}: not a PLY file")
    header = data[:end].decode("ascii", "replace").split("\n")
    if "format binary_little_endian 1.0" not in header:
        raise SystemExit(f"{path}: only binary little-endian PLY is read")
    types = {"float": "<f4", "uchar": "u1", "ushort": "<u2", "uint": "<u4", "int": "<i4",
             "double": "<f8", "char": "i1", "short": "<i2"}
    n, props, names, in_vertex = 0, [], [], False
    for line in header:
        w = line.split()
        if w[:2] == ["element", "vertex"]:
            n, in_vertex = int(w[2]), True
        elif w[:1] == ["element"]:
            in_vertex = False
        elif w[:1] == ["property"] and in_vertex:
            if w[1] not in types:
                raise SystemExit(f"{path}: property type {w[1]} not supported")
            props.append((w[2], types[w[1]]))
        elif w[:2] == ["comment", "class"]:
            names.append(" ".join(w[3:]))
    dt = np.dtype(props)
    body = data[end + len(b"end_header\n"):]
    if len(body) < n * dt.itemsize:
        raise SystemExit(f"{path}: {n} vertices announced, file too short")
    v = np.frombuffer(body[:n * dt.itemsize], dt)
    for k in ("x", "y", "z", "label"):
        if k not in v.dtype.names:
            raise SystemExit(f"{path}: no '{k}' property")
    return v, names


def read_gt_map(path):
    """gt/voxel_map.bin (docs/sequence-format.md)."""
    with open(path, "rb") as f:
        b = f.read()
    if b[:8] != b"SFVOXEL1":
        raise SystemExit(f"{path}: not a semfuse GT voxel map (magic)")
    size = struct.unpack("<d", b[16:24])[0]
    m = struct.unpack("<Q", b[24:32])[0]
    if len(b) < 32 + 17 * m + 8:
        raise SystemExit(f"{path}: {m} voxels announced, file too short")
    dt = np.dtype([("ix", "<i4"), ("iy", "<i4"), ("iz", "<i4"), ("label", "u1"), ("n", "<u4")])
    return size, np.frombuffer(b[32:32 + 17 * m], dt)


def pack(ix, iy, iz):
    o = 1 << 20
    return ((ix.astype(np.int64) + o) << 42) | ((iy.astype(np.int64) + o) << 21) | (
        iz.astype(np.int64) + o)


def iou_table(cm, names, ignore):
    out = {}
    for c in range(cm.shape[0]):
        if c == ignore or cm[c].sum() == 0:
            continue
        tp = cm[c, c]
        fp = cm[:, c].sum() - tp - (cm[ignore, c] if ignore is not None else 0)
        out[names[c]] = 100.0 * tp / (cm[c].sum() + fp)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("map_ply", help="map.ply of a run (semfuse run / demo --out)")
    ap.add_argument("sequence", help="the sequence folder (gt/voxel_map.bin, poses_gt.csv)")
    ap.add_argument("--bands", default="0,10,20,30,60,1000", help="distance band edges, m")
    ap.add_argument("--pose-stride", type=int, default=10)
    ap.add_argument("--json", help="also write the tables here")
    args = ap.parse_args()

    mp, names = read_ply(args.map_ply)
    size, gt = read_gt_map(f"{args.sequence}/gt/voxel_map.bin")
    try:
        poses = np.loadtxt(f"{args.sequence}/poses_gt.csv", delimiter=",", skiprows=1,
                           ndmin=2)[::args.pose_stride, 1:4]
    except (OSError, ValueError) as e:
        raise SystemExit(f"{args.sequence}/poses_gt.csv: {e}")
    C = max(len(names), int(gt["label"].max()) + 1, int(mp["label"].max()) + 1)
    names = names + [f"class {c}" for c in range(len(names), C)]
    ignore = names.index("unlabeled") if "unlabeled" in names else None

    p = np.stack([mp["x"], mp["y"], mp["z"]], 1).astype(np.float64)
    keys = pack(*np.floor(p / size).astype(np.int64).T)
    gk = pack(gt["ix"], gt["iy"], gt["iz"])
    order = np.argsort(gk)
    gk, gl = gk[order], gt["label"][order]
    pos = np.clip(np.searchsorted(gk, keys), 0, len(gk) - 1)
    hit = gk[pos] == keys
    y, pred, p = gl[pos[hit]].astype(int), mp["label"][hit].astype(int), p[hit]
    d = np.concatenate([np.sqrt(((p[i:i + 8192, None, :] - poses[None]) ** 2).sum(-1)).min(1)
                        for i in range(0, len(p), 8192)]) if len(p) else np.zeros(0)

    print(f"{len(mp)} map voxels, {hit.sum()} in the GT map ({len(gt)} GT voxels)")
    edges = [float(e) for e in args.bands.split(",")]
    result = {"bands": []}
    rows = [("all", np.ones(len(y), bool))] + [
        (f"{lo:g}-{hi:g} m", (d >= lo) & (d < hi)) for lo, hi in zip(edges[:-1], edges[1:])]
    for label, m in rows:
        cm = np.zeros((C, C), np.int64)
        np.add.at(cm, (y[m], pred[m]), 1)
        t = iou_table(cm, names, ignore)
        miou = float(np.mean(list(t.values()))) if t else float("nan")
        print(f"{label:>11}  voxels {int(m.sum()):7d}  mIoU {miou:5.1f}  " +
              "  ".join(f"{k} {v:.1f}" for k, v in t.items()))
        result["bands"].append({"band": label, "voxels": int(m.sum()), "miou": miou, "iou": t})
        if label == "all":
            result["confusion"] = cm.tolist()
    print("confusion (rows GT, columns prediction):", " ".join(names))
    for c in range(C):
        if result["confusion"][c] and sum(result["confusion"][c]):
            print(f"{names[c]:>13} {result['confusion'][c]}")
    if args.json:
        result["classes"] = names
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1)


if __name__ == "__main__":
    sys.exit(main())
