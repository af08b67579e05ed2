#!/usr/bin/env python3
"""Evaluates the RGB segmenter on the held-out seed, exports the ONNX (OpenCV 4.6 rewrites) and
writes its manifest.

  /usr/bin/python3 tools/train/evaluate_rgb.py --ckpt tools/train/runs/rgb/last.pt \
      --name imageds-sim-224x128 --models models [--cpp-seq DIR --cpp-frames 10]

Pixel IoU per class (unlabeled ignored, classes absent from the ground truth not scored) at the
exported 212x120 label resolution (labels nearest-downscaled from 848x480), rgb0 and rgb1. With
--cpp-seq (a `semfuse sim --seed 11` folder) frames are also run through `semfuse segment` (the
real C++ ImageSegmenter at camera resolution) and scored against the full-resolution GT labels.
"""
import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np
import torch
import torch.nn.functional as F

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, HERE)
import lidar_common as lc  # noqa: E402
import semfuse_data as sd  # noqa: E402
import train_rgb as tr  # noqa: E402
from models import ImageDSNet, export_onnx  # noqa: E402

MANIFEST = """\
# {desc}
# Trained on simulated frames only (tools/train, semfuse sim seeds {seeds}); see
# MODEL_CARD.md next to this file for data, command, held-out accuracy and speed. Licence: {licence}.
# The model file sits beside this manifest (files are looked up beside the manifest first, then
# under the models root).
name: {name}
description: {desc}
task: image_segmentation
format: onnx
license: {licence}
files:
  model: {name}.onnx
input:
  width: {w}
  height: {h}
  channel_order: bgr
  scale: 0.00392156862745098
  mean: [{mean}]     # B, G, R of the training frames (0..1)
  std: [{std}]
  resize: stretch
segmenter:
  outputs: logits
  output_width_px: {ow}   # probabilities at 424x240 (network output {nw}x{nh}, bilinear)
classes:
  mapping:
    name: {name}-classes
    native_classes: [{native}]
    mapping:
{mapping}
"""


def read_png_labels(paths, w, h):
    tmp = "/tmp/semfuse-eval-rgb.u8"
    subprocess.run([os.path.join(ROOT, "build", "img_pack"), tmp, str(w), str(h), "nearest"]
                   + paths, check=True, capture_output=True)
    return np.fromfile(tmp, np.uint8).reshape(len(paths), h, w)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ckpt", required=True)
    ap.add_argument("--data", default=os.path.join(HERE, "data"))
    ap.add_argument("--test-seed", type=int, default=11)
    ap.add_argument("--name", default="imageds-sim-224x128")
    ap.add_argument("--models", default=os.path.join(ROOT, "models"))
    ap.add_argument("--cpp-seq", default="")
    ap.add_argument("--cpp-frames", type=int, default=10)
    args = ap.parse_args()
    torch.set_num_threads(1)
    ck = torch.load(args.ckpt)
    model = ImageDSNet(tr.NC, **ck["arch"])
    model.load_state_dict(ck["model"])
    model.eval()
    mean, std = ck["mean"], ck["std"]
    in_w, in_h = ck.get("input", [tr.IN_W, tr.IN_H])
    mdir = os.path.join(args.models, args.name)
    os.makedirs(mdir, exist_ok=True)
    onnx_path = os.path.join(mdir, args.name + ".onnx")
    size = export_onnx(model, (1, 3, in_h, in_w), onnx_path)
    f = lambda v: ", ".join(f"{x:.4f}" for x in v.flatten().tolist())
    man = MANIFEST.format(
        name=args.name, desc=f"RGB segmenter, {in_w}x{in_h} input, trained on the semfuse "
        "simulator (ImageDSNet)", seeds=" ".join(map(str, ck.get("train_seeds", []))),
        licence="same as the semfuse repository (trained from scratch here on simulated data, no third-party data or weights)", w=in_w, h=in_h,
        mean=f(mean), std=f(std), ow=424, nw=in_w // 2, nh=in_h // 2, native=", ".join(tr.RGB_CLASSES),
        mapping="\n".join(f"      {n}: {n}" for n in tr.RGB_CLASSES))
    # In the model's own folder: models/*.yaml are loaded against the shared-data models root by
    # the manifest test and `semfuse bench`, where this file does not exist.
    man_path = os.path.join(mdir, args.name + ".yaml")
    with open(man_path, "w") as fh:
        fh.write(man)
    print(f"wrote {onnx_path} ({size / 1e6:.2f} MB) and {man_path}", flush=True)

    I, L, _ = tr.load(args.data, seeds=[args.test_seed])
    t0 = time.time()
    miou, per, conf = tr.evaluate(model, I, L, mean, std, net=(in_w, in_h))
    lres = f"{I.shape[2]}x{I.shape[1]}"
    res = {"ckpt": args.ckpt, "test_seed": args.test_seed, "frames": int(len(I)),
           "resolution": f"{lres} (labels nearest-downscaled)", "input": [in_w, in_h], "miou": miou, "iou": per,
           "onnx_bytes": size, "logit_adjust_alpha": ck.get("logit_adjust_alpha"), "eval_seconds": time.time() - t0}
    print(f"seed {args.test_seed}: {len(I)} frames (rgb0+rgb1) at {lres}: mIoU {miou:.2f}")
    for n, v in per.items():
        print(f"  {n:<14} {v:6.1f}")
    if args.cpp_seq:
        C = len(sd.CLASSES)
        confc = np.zeros((C, C), np.int64)
        n = 0
        for cam in ("rgb0", "rgb1"):
            frames = sorted(os.listdir(os.path.join(args.cpp_seq, cam, "image")))
            step = max(1, len(frames) // args.cpp_frames)
            for fr in frames[::step][: args.cpp_frames]:
                out = f"/tmp/semfuse-eval-rgb-{cam}-{fr}"
                subprocess.run([os.path.join(ROOT, "build", "release", "semfuse"), "segment",
                                "--model", man_path, "--models-root", args.models, "--image",
                                os.path.join(args.cpp_seq, cam, "image", fr), "--labels", out],
                               check=True, capture_output=True)
                pred, gt = read_png_labels([out, os.path.join(args.cpp_seq, cam, "labels", fr)],
                                           848, 480)
                lc.confusion_add(confc, gt.ravel(), pred.ravel())
                n += 1
        iou_c, miou_c, acc_c = lc.iou_from_confusion(confc)
        res["cpp_check"] = {"frames": n, "resolution": "848x480", "miou": miou_c, "iou": iou_c,
                            "accuracy": acc_c}
        print(f"C++ semfuse segment on {n} frames at 848x480: mIoU {miou_c:.2f} (acc {acc_c:.1f})")
        for k, v in iou_c.items():
            print(f"  {k:<14} {v:6.1f}")
    outp = os.path.join(os.path.dirname(args.ckpt), f"eval_seed{args.test_seed}.json")
    with open(outp, "w") as fh:
        json.dump(res, fh, indent=1)
    print("wrote", outp)


if __name__ == "__main__":
    main()
