#!/usr/bin/env python3
"""Re-exports a shipped network's ONNX from its training checkpoint with the current export
(models.export_onnx: BatchNorm folded, decoder steps in models.UpCatConv form) and checks that
the new graph gives the old one's logits in OpenCV DNN (one thread) before replacing it.

  /usr/bin/python3 tools/train/reexport_onnx.py rgb tools/train/runs/rgb384/last.pt \
      models/imageds-sim-384x224/imageds-sim-384x224.onnx
  /usr/bin/python3 tools/train/reexport_onnx.py lidar tools/train/runs/lidar512_ft/last.pt \
      models/rangeds-os0-128x512/rangeds-os0-128x512.onnx --shape 128 512

Prints the largest logit difference (old vs new ONNX, and new ONNX vs PyTorch) on random inputs
and the median forward time of both graphs (50 calls each, interleaved).
"""
import argparse
import os
import shutil
import sys
import tempfile
import time

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import semfuse_data as sd  # noqa: E402
from models import ImageDSNet, RangeDSNet, export_onnx  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("kind", choices=["rgb", "lidar"])
    ap.add_argument("ckpt")
    ap.add_argument("onnx", help="the shipped ONNX, replaced when the check passes")
    ap.add_argument("--shape", type=int, nargs=2, metavar=("H", "W"),
                    help="input size (lidar; rgb reads it from the checkpoint)")
    ap.add_argument("--tolerance", type=float, default=1e-3, help="largest logit difference")
    ap.add_argument("--dry-run", action="store_true", help="check and time only")
    args = ap.parse_args()
    import cv2
    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    ck = torch.load(args.ckpt, map_location="cpu")
    if args.kind == "rgb":
        import train_rgb as tr
        model = ImageDSNet(tr.NC, **ck["arch"])
        w, h = ck.get("input", [tr.IN_W, tr.IN_H])
        shape = (1, 3, h, w)
    else:
        model = RangeDSNet(len(sd.LIDAR_CLASSES), **ck["arch"])
        if not args.shape:
            raise SystemExit("--shape H W is needed for a LiDAR network")
        shape = (1, 5, *args.shape)
    model.load_state_dict(ck["model"])
    model.eval()
    with tempfile.TemporaryDirectory() as tmp:
        new = os.path.join(tmp, "new.onnx")
        size = export_onnx(model, shape, new)
        nets = {k: cv2.dnn.readNetFromONNX(p) for k, p in (("old", args.onnx), ("new", new))}
        rng = np.random.default_rng(0)
        worst_old = worst_torch = 0.0
        for _ in range(3):
            x = rng.normal(0, 1, shape).astype(np.float32)
            out = {}
            for k, n in nets.items():
                n.setInput(x)
                out[k] = n.forward()
            with torch.no_grad():
                ref = model(torch.from_numpy(x)).numpy()
            worst_old = max(worst_old, float(np.abs(out["new"] - out["old"]).max()))
            worst_torch = max(worst_torch, float(np.abs(out["new"] - ref).max()))
        ms = {k: [] for k in nets}
        for _ in range(50):
            for k, n in nets.items():
                t = time.perf_counter()
                n.setInput(x)
                n.forward()
                ms[k].append((time.perf_counter() - t) * 1e3)
        print(f"max |new - old| {worst_old:.2e}, max |new - torch| {worst_torch:.2e}; forward ms "
              f"median old {np.median(ms['old']):.2f}, new {np.median(ms['new']):.2f} "
              f"(1 thread); new ONNX {size / 1e6:.2f} MB", flush=True)
        if worst_old > args.tolerance:
            raise SystemExit(f"the new graph differs from {args.onnx} by {worst_old:.2e} "
                             f"(> {args.tolerance}): wrong checkpoint?")
        if not args.dry_run:
            shutil.copyfile(new, args.onnx + ".tmp")
            os.replace(args.onnx + ".tmp", args.onnx)
            print(f"replaced {args.onnx}")


if __name__ == "__main__":
    main()
