#!/usr/bin/env python3
"""Logit adjustment after class-weighted training, chosen on the VALIDATION seed only.

Weighted cross entropy with class weights w_c shifts the optimal logits by about log(w_c), so
rare classes are over-predicted (many false positives, low IoU). This subtracts alpha * log(w_c)
from the classifier bias (exact for the exported graph: the bias is the last op before a linear
upsampling) and picks alpha in a grid by validation mIoU. Writes CKPT_adj.pt.

  /usr/bin/python3 tools/train/tune_bias.py lidar --run tools/train/runs/lidar
  /usr/bin/python3 tools/train/tune_bias.py rgb --run tools/train/runs/rgb
"""
import argparse
import json
import os
import sys

import numpy as np
import torch
import torch.nn.functional as F

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import lidar_common as lc  # noqa: E402
import semfuse_data as sd  # noqa: E402


def miou(conf):
    tp = np.diag(conf).astype(float)
    present = conf.sum(1) > 0
    iou = tp / np.maximum(1, conf.sum(1) + conf.sum(0) - tp)
    return float(iou[present].mean() * 100), iou


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("kind", choices=["lidar", "rgb"])
    ap.add_argument("--run", required=True)
    ap.add_argument("--ckpt", default="last.pt")
    ap.add_argument("--data", default=os.path.join(HERE, "data"))
    ap.add_argument("--val-seed", type=int, default=20)
    ap.add_argument("--alphas", default="0,0.25,0.5,0.75,1.0,1.25")
    args = ap.parse_args()
    torch.set_num_threads(1)
    ck = torch.load(os.path.join(args.run, args.ckpt))
    first = open(os.path.join(args.run, "train.log")).readline()
    w = np.asarray(json.loads(first)["class_weights"], np.float64)
    logs, labels = [], []
    if args.kind == "lidar":
        from models import RangeDSNet
        from train_lidar import make_batch
        model = RangeDSNet(len(sd.LIDAR_CLASSES), **ck["arch"])
        model.load_state_dict(ck["model"])
        model.eval()
        P, L, _ = lc.load_lidar(args.data, seeds=[args.val_seed])
        with torch.no_grad():
            for i in range(0, len(P), 2):   # every 2nd scan of the validation seed
                x, y = make_batch(P, L, np.array([i]), ck["mean"], ck["std"], 1024, None,
                                  augment=False)
                lg = model(x)[0].numpy().reshape(len(w), -1)
                y = y.numpy().ravel()
                k = y != sd.IGNORE
                logs.append(lg[:, k].astype(np.float32))
                labels.append(y[k])
    else:
        import train_rgb as tr
        from models import ImageDSNet
        model = ImageDSNet(tr.NC, **ck["arch"])
        model.load_state_dict(ck["model"])
        model.eval()
        I, L, _ = tr.load(args.data, seeds=[args.val_seed])
        with torch.no_grad():
            for i in range(0, len(I), 16):
                x, y = tr.to_tensor(I[i:i + 16], L[i:i + 16])
                lg = model((tr.prep_eval(x) - ck["mean"]) / ck["std"])
                lg = F.interpolate(lg, size=y.shape[1:], mode="bilinear", align_corners=False)
                lg = lg.permute(1, 0, 2, 3).reshape(len(w), -1).numpy()
                y = y.numpy().ravel()
                k = y != sd.IGNORE
                logs.append(lg[:, k][:, ::4].astype(np.float32))
                labels.append(y[k][::4])
    lg = np.concatenate(logs, 1)
    y = np.concatenate(labels)
    res = {}
    for a in [float(v) for v in args.alphas.split(",")]:
        pred = (lg - a * np.log(w)[:, None]).argmax(0)
        conf = np.zeros((len(w), len(w)), np.int64)
        np.add.at(conf, (y, pred), 1)
        m, iou = miou(conf)
        res[a] = m
        print(f"alpha {a:.2f}: validation mIoU {m:.2f}  " +
              " ".join(f"{v * 100:.0f}" for v in iou), flush=True)
    best = max(res, key=res.get)
    with torch.no_grad():
        model.head.bias -= torch.tensor(best * np.log(w), dtype=torch.float32)
    ck["model"] = model.state_dict()
    ck["logit_adjust_alpha"] = best
    ck["logit_adjust_val"] = {str(k): v for k, v in res.items()}
    out = os.path.join(args.run, args.ckpt.replace(".pt", "_adj.pt"))
    torch.save(ck, out)
    print(f"best alpha {best} (validation seed {args.val_seed}) -> {out}")


if __name__ == "__main__":
    main()
