#!/usr/bin/env python3
"""Evaluates a trained range-image segmenter per point on a held-out seed, exports the ONNX for
OpenCV 4.6 and writes its manifest.

  /usr/bin/python3 tools/train/evaluate_lidar.py --ckpt tools/train/runs/lidar/last.pt \
      --name rangeds-os0-128 --models models [--cpp-check 20]

Per point, as the pipeline scores clouds: each point of every held-out scan gets the network's
per-pixel softmax back-projected with the kNN vote of perception::back_project (and, for
comparison, the nearest pixel); IoU per class over all points of all scans (classes absent from
the ground truth are not scored, unlabeled is ignored: eval/confusion.cpp). With --cpp-check N
the first N scans are also run through the real C++ stage (build/time_stage: RangeProjection +
LidarSegmenter with the written manifest and ONNX) and the agreement and C++ IoU are reported.
"""
import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, HERE)
import lidar_common as lc  # noqa: E402
import semfuse_data as sd  # noqa: E402
from models import RangeDSNet, export_onnx  # noqa: E402

MANIFEST = """\
# {desc}
# Trained on simulated data only (tools/train, semfuse sim seeds {seeds}); see MODEL_CARD.md next to
# this file for data, command, held-out accuracy and speed. Licence: {licence}.
# The model file sits beside this manifest (files are looked up beside the manifest first, then
# under the models root).
name: {name}
description: {desc}
task: lidar_segmentation
format: onnx
license: {licence}
files:
  model: {name}.onnx
input:
  height: {h}
  width: {w}
  # Statistics of the training scans (filled pixels): range, x, y, z, intensity.
  mean: [{mean}]
  std: [{std}]
  intensity_scale: {iscale}{icomment}
projection:                # {sensor}, one row per beam, full turn (column 0 behind the sensor)
  row_mode: beam_table
  lidar: {lidar}
  ring_stride: {stride}
  min_range_m: {rmin}
  max_range_m: {rmax}
segmenter:
  outputs: logits
  back_projection: {bp}
  knn_k: {knn_k}
  knn_window: {knn_window}
  knn_cutoff_m: 1.0
classes:
  mapping:
    name: {name}-classes
    native_classes: [{native}]
    mapping:
{mapping}
"""


# preset -> (name in the description, projection min / max range of the training export)
SENSORS = {"os0-128": ("Ouster OS0-128", 0.3, 50.0),
           "velodyne-hdl64": ("Velodyne HDL-64E", 0.9, 120.0)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ckpt", required=True)
    ap.add_argument("--data", default=os.path.join(HERE, "data"))
    ap.add_argument("--test-seed", type=int, default=11)
    ap.add_argument("--name", default="rangeds-os0-128")
    ap.add_argument("--models", default=os.path.join(ROOT, "models"))
    ap.add_argument("--back-projection", default="knn", choices=["knn", "nearest"])
    ap.add_argument("--knn-k", type=int, default=5)
    ap.add_argument("--knn-window", type=int, default=5)
    ap.add_argument("--cpp-check", type=int, default=0)
    ap.add_argument("--scan-stride", type=int, default=1)
    ap.add_argument("--out", default=None, help="eval JSON (default: next to the checkpoint)")
    ap.add_argument("--lidar", default="os0-128", choices=list(SENSORS),
                    help="the sensor preset of the training data (manifest projection)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    ck = torch.load(args.ckpt)
    nc = len(sd.LIDAR_CLASSES)
    model = RangeDSNet(nc, **ck["arch"])
    model.load_state_dict(ck["model"])
    model.eval()
    mean, std = np.asarray(ck["mean"], np.float32), np.asarray(ck["std"], np.float32)
    z = np.load(os.path.join(args.data, f"lidar_seed{args.test_seed}.npz"))
    H = len(z["beams"])                                   # one row per beam
    W = z["proj"].shape[-1] // ck.get("width_stride", 1)  # range-image width the model was trained at
    sensor, rmin, rmax = SENSORS[args.lidar]
    no_int = bool(ck.get("no_intensity", False))

    # ONNX + manifest
    mdir = os.path.join(args.models, args.name)
    os.makedirs(mdir, exist_ok=True)
    onnx_path = os.path.join(mdir, args.name + ".onnx")
    size = export_onnx(model, (1, 5, H, W), onnx_path)
    train_seeds = ck.get("train_seeds", [])
    f = lambda v: ", ".join(f"{x:.4f}" for x in v)
    mapping = "\n".join(f"      {n}: {n}" for n in sd.LIDAR_CLASSES)
    man = MANIFEST.format(
        name=args.name, desc=f"Range-image segmenter for the {sensor}, {H}x{W}, trained on "
        "the semfuse simulator (RangeDSNet)", seeds=" ".join(map(str, train_seeds)) or "see card",
        licence="same as the semfuse repository (trained from scratch here on simulated data, no third-party data or weights)", h=H, w=W,
        sensor=sensor, lidar=args.lidar, rmin=rmin, rmax=rmax,
        iscale="0.0" if no_int else "1.0",
        icomment=("     # trained without intensity (channel 0): remission differs between "
                  "sensors" if no_int else "     # simulator / Ouster remission 0..1"),
        mean=f(mean), std=f(std), stride=1, bp=args.back_projection, knn_k=args.knn_k,
        knn_window=args.knn_window,
        native=", ".join(sd.LIDAR_CLASSES), mapping=mapping)
    # In the model's own folder: models/*.yaml are loaded against the shared-data models root by
    # the manifest test and `semfuse bench`, where this file does not exist.
    man_path = os.path.join(mdir, args.name + ".yaml")
    with open(man_path, "w") as fh:
        fh.write(man)
    print(f"wrote {onnx_path} ({size / 1e6:.2f} MB) and {man_path}", flush=True)

    # Per-point evaluation on the held-out seed
    pts, plabel, offs = z["pts"], z["plabel"], z["offsets"]
    proj = sd.RangeProjection(z["beams"], H, W, rmin, rmax)
    C = len(sd.CLASSES)
    conf_knn = np.zeros((C, C), np.int64)
    conf_near = np.zeros((C, C), np.int64)
    scans = range(0, len(offs) - 1, args.scan_stride)
    t0 = time.time()
    py_labels = {}
    for s in scans:
        p = pts[offs[s]:offs[s + 1]]
        gt = plabel[offs[s]:offs[s + 1]]
        img, _, pidx, row, col, rng = proj.project(p[:, 0], p[:, 1], p[:, 2], p[:, 3])
        filled = img[0] > 0
        if no_int:
            img[4] = 0
        xn = (img - mean[:, None, None]) / std[:, None, None] * filled
        with torch.no_grad():
            prob = torch.softmax(model(torch.from_numpy(xn[None].astype(np.float32))), 1)[0].numpy()
        pk = lc.knn_back_project(prob, img[0], row, col, rng, k=args.knn_k,
                                 window=args.knn_window)
        pred_k = lc.TO_TAX[pk.argmax(1)]
        inside = row >= 0
        own = np.where(inside, row * W + col, 0)
        pred_n = lc.TO_TAX[prob.reshape(nc, -1)[:, own].argmax(0)]
        # outside the window / range: uniform probabilities -> argmax is class 0 in C++
        pred_k[~inside] = 0
        pred_n[~inside] = 0
        lc.confusion_add(conf_knn, gt, pred_k)
        lc.confusion_add(conf_near, gt, pred_n)
        py_labels[s] = pred_k if args.back_projection == "knn" else pred_n
    iou_k, miou_k, acc_k = lc.iou_from_confusion(conf_knn)
    iou_n, miou_n, acc_n = lc.iou_from_confusion(conf_near)
    res = {"ckpt": args.ckpt, "test_seed": args.test_seed, "scans": len(scans), "width": W,
           "height": H, "lidar": args.lidar, "no_intensity": no_int,
           "knn_k": args.knn_k, "knn_window": args.knn_window,
           "back_projection": args.back_projection,
           "scan_stride": args.scan_stride, "scans_in_sequence": int(len(offs) - 1),
           "points": int(conf_knn.sum()), "knn": {"miou": miou_k, "accuracy": acc_k, "iou": iou_k},
           "nearest": {"miou": miou_n, "accuracy": acc_n, "iou": iou_n},
           "onnx_bytes": size, "logit_adjust_alpha": ck.get("logit_adjust_alpha"), "eval_seconds": time.time() - t0}
    print(f"seed {args.test_seed}: {len(scans)} scans, {res['points']} points | kNN mIoU "
          f"{miou_k:.2f} (acc {acc_k:.1f}) | nearest mIoU {miou_n:.2f} (acc {acc_n:.1f})")
    for n in iou_k:
        print(f"  {n:<14} kNN {iou_k[n]:6.2f}   nearest {iou_n[n]:6.2f}")

    if args.cpp_check > 0:
        tmp = os.path.join("/tmp/semfuse-eval-bins", args.name)   # make_card.py times these
        os.makedirs(tmp, exist_ok=True)
        bins = []
        for s in list(scans)[: args.cpp_check]:
            p = pts[offs[s]:offs[s + 1]]
            b = os.path.join(tmp, f"{s:06d}.bin")
            sd.write_kitti_bin(b, p[:, 0], p[:, 1], p[:, 2], p[:, 3])
            bins.append((s, b))
        out = subprocess.run([os.path.join(ROOT, "build", "time_stage"), man_path, args.models, "3"]
                             + [b for _, b in bins] + ["--labels-out", tmp],
                             capture_output=True, text=True, check=True)
        conf_cpp = np.zeros((C, C), np.int64)
        agree = []
        for s, b in bins:
            lab = np.fromfile(b + ".labels", np.uint8)
            gt = plabel[offs[s]:offs[s + 1]]
            lc.confusion_add(conf_cpp, gt, lab)
            agree.append(float(np.mean(lab == py_labels[s])))
        iou_c, miou_c, acc_c = lc.iou_from_confusion(conf_cpp)
        res["cpp_check"] = {"scans": len(bins), "timing": out.stdout.strip(),
                            "agreement_with_python": float(np.mean(agree)), "miou": miou_c,
                            "iou": iou_c}
        print(f"C++ stage on {len(bins)} scans: mIoU {miou_c:.2f}, label agreement with Python "
              f"{100 * np.mean(agree):.2f} %\n  {out.stdout.strip()}")
    outp = args.out or os.path.join(os.path.dirname(args.ckpt), f"eval_seed{args.test_seed}.json")
    with open(outp, "w") as fh:
        json.dump(res, fh, indent=1)
    print("wrote", outp)


if __name__ == "__main__":
    main()
