#!/usr/bin/env python3
"""Evaluates the tiny detector on the held-out seed, exports the ONNX (NanoDet contract) and
writes its manifest.

  /usr/bin/python3 tools/train/evaluate_det.py --ckpt tools/train/runs/det/last.pt \
      --name tinydet-sim-224x128 --models models [--cpp-seq DIR --cpp-frames 10]

AP at IoU 0.5 per class (VOC all-point) on the test seed's frames of the cameras the checkpoint
was trained on (rgb0 + rgb1, or thermal) at the network input scale (GT boxes with both sides >= 3
input px, about 11 px at 848x480; smaller ones are ignored). --cpp-seq runs `semfuse detect` (the
C++ Detector: nanodet decode + NMS) on frames of a `semfuse sim --seed 11` folder and scores
recall / precision at IoU 0.5 against boxes_gt.csv.

  /usr/bin/python3 tools/train/evaluate_det.py --ckpt tools/train/runs/det_thermal/last.pt \
      --data tools/train/data_thermal --name tinydet-thermal-sim-192x160 --models models
"""
import argparse
import json
import os
import subprocess
import sys

import numpy as np
import onnx
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(ROOT, "scripts"))
import semfuse_data as sd  # noqa: E402
import train_det as td  # noqa: E402
from make_timing_models import fix_for_opencv  # noqa: E402
from models import TinyDet, undilate_1x1  # noqa: E402

MANIFEST = """\
# {desc}
# Trained on simulated frames only (tools/train, semfuse sim seeds {seeds}); see
# MODEL_CARD.md next to this file for data, command, held-out accuracy and speed. Licence: {licence}.
# The model file sits beside this manifest (files are looked up beside the manifest first, then
# under the models root).
name: {name}
description: {desc}
task: detection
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
classes:
  mapping:
    name: {name}-classes
    native_classes: [{native}]
    mapping:
{mapping}
detector:
  head: nanodet
  strides: [8, 16]
  reg_max: {reg_max}
  score_threshold: {thr}
  nms_iou_threshold: 0.5
  tile_wide_images: false
"""


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ckpt", required=True)
    ap.add_argument("--data", default=os.path.join(HERE, "data"))
    ap.add_argument("--test-seed", type=int, default=11)
    ap.add_argument("--name", default="tinydet-sim-224x128")
    ap.add_argument("--models", default=os.path.join(ROOT, "models"))
    ap.add_argument("--threshold", type=float, default=0.3)
    ap.add_argument("--cpp-seq", default="")
    ap.add_argument("--cpp-frames", type=int, default=10)
    args = ap.parse_args()
    torch.set_num_threads(1)
    ck = torch.load(args.ckpt)
    td.set_input(*ck.get("input", [td.IN_W, td.IN_H]), ck.get("cameras", td.CAMERAS))
    thermal = td.CAMERAS == ("thermal",)
    model = TinyDet(len(td.DET_CLASSES), reg_max=td.REG_MAX)
    model.load_state_dict(ck["model"])
    model.eval()
    mean, std = ck["mean"], ck["std"]
    mdir = os.path.join(args.models, args.name)
    os.makedirs(mdir, exist_ok=True)
    onnx_path = os.path.join(mdir, args.name + ".onnx")
    m = undilate_1x1(model)
    torch.onnx.export(m, torch.zeros(1, 3, td.IN_H, td.IN_W), onnx_path, opset_version=11,
                      input_names=["input"], output_names=["scores8", "boxes8", "scores16",
                                                           "boxes16"], do_constant_folding=True)
    g = fix_for_opencv(onnx.load(onnx_path))
    onnx.checker.check_model(g)
    onnx.save(g, onnx_path)
    size = os.path.getsize(onnx_path)
    f = lambda v: ", ".join(f"{x:.4f}" for x in v.flatten().tolist())
    man = MANIFEST.format(
        name=args.name, desc=f"Tiny {'thermal' if thermal else 'RGB'} detector (person, bicycle, car, truck), {td.IN_W}x"
        f"{td.IN_H} input, NanoDet-style GFL heads at strides 8/16, trained on the semfuse simulator",
        seeds=" ".join(map(str, ck.get("train_seeds", []))),
        licence="same as the semfuse repository (trained from scratch here on simulated data, "
        "no third-party data or weights)", w=td.IN_W, h=td.IN_H, mean=f(mean), std=f(std),
        native=", ".join(td.DET_CLASSES), reg_max=td.REG_MAX, thr=args.threshold,
        mapping="\n".join(f"      {n}: {n}" for n in td.DET_CLASSES))
    # In the model's own folder: models/*.yaml are loaded against the shared-data models root by
    # the manifest test and `semfuse bench`, where this file does not exist.
    man_path = os.path.join(mdir, args.name + ".yaml")
    with open(man_path, "w") as fh:
        fh.write(man)
    print(f"wrote {onnx_path} ({size / 1e6:.2f} MB) and {man_path}", flush=True)

    I, B, _ = td.load(args.data, seeds=[args.test_seed])
    mAP, per = td.average_precision(model, I, B, mean, std)
    res = {"ckpt": args.ckpt, "test_seed": args.test_seed, "frames": int(len(I)),
           "cameras": list(td.CAMERAS), "input": [td.IN_W, td.IN_H],
           "map50": mAP, "per_class": per, "onnx_bytes": size}
    print(f"seed {args.test_seed}: {len(I)} frames: mAP50 {mAP:.2f} {per}")
    if args.cpp_seq:
        stats = {c: [0, 0, 0] for c in td.DET_CLASSES}   # gt, tp, detections
        n = 0
        for cam in td.CAMERAS:
            frames = sorted(os.listdir(os.path.join(args.cpp_seq, cam, "image")))
            gtb = sd.read_boxes(os.path.join(args.cpp_seq, cam, "boxes_gt.csv"))
            step = max(1, len(frames) // args.cpp_frames)
            for fr in frames[::step][: args.cpp_frames]:
                k = int(fr.split(".")[0])
                js = f"/tmp/semfuse-eval-det-{cam}-{k}.json"
                subprocess.run([os.path.join(ROOT, "build", "release", "semfuse"), "detect",
                                "--model", man_path, "--models-root", args.models, "--image",
                                os.path.join(args.cpp_seq, cam, "image", fr), "--json", js],
                               check=True, capture_output=True)
                dets = json.load(open(js))["detections"]
                gts = [g for g in gtb[gtb[:, 0] == k] if sd.CLASSES[g[1]] in stats and
                       min(g[4] - g[2], g[5] - g[3]) >= 12]
                used = set()
                for d in dets:
                    if d["label"] not in stats:
                        continue
                    stats[d["label"]][2] += 1
                    best, bi = 0.0, -1
                    for i, g in enumerate(gts):
                        if sd.CLASSES[g[1]] != d["label"] or i in used:
                            continue
                        o = td.box_iou(d["box"], [g[2], g[3], g[4], g[5]])
                        if o > best:
                            best, bi = o, i
                    if best >= 0.5:
                        used.add(bi)
                        stats[d["label"]][1] += 1
                for g in gts:
                    stats[sd.CLASSES[g[1]]][0] += 1
                n += 1
        res["cpp_check"] = {"frames": n, "min_gt_side_px": 12, "iou": 0.5,
                            "per_class": {c: {"gt": v[0], "tp": v[1], "detections": v[2]}
                                          for c, v in stats.items()}}
        print(f"C++ semfuse detect on {n} frames of {', '.join(td.CAMERAS)} (camera resolution, "
              "GT sides >= 12 px):")
        for c, v in stats.items():
            print(f"  {c:<8} GT {v[0]:4d}  found {v[1]:4d}  detections {v[2]:4d}")
    outp = os.path.join(os.path.dirname(args.ckpt), f"eval_seed{args.test_seed}.json")
    with open(outp, "w") as fh:
        json.dump(res, fh, indent=1)
    print("wrote", outp)


if __name__ == "__main__":
    main()
