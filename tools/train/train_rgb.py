#!/usr/bin/env python3
"""Trains the compact RGB segmenter (models.ImageDSNet) on exported simulator frames (rgb0 and
rgb1, 212x120 area-downscaled) at a 224x128 network input, and exports it.

  nice -n 19 /usr/bin/python3 tools/train/train_rgb.py --minutes 45 --out tools/train/runs/rgb

Inputs as perception::ImageSegmenter builds them (stretch to 224x128, BGR, /255, minus mean, over
std). Augmentation (domain randomisation on top of the per-seed lighting of the export):
brightness, contrast, gamma, per-channel gain, saturation, Gaussian noise, blur, mirror, random
scale / crop. Weighted cross entropy + Lovasz-softmax. The cosine schedule runs over --minutes.
"""
import glob
import json
import math
import os
import sys
import time

import numpy as np
import torch
import torch.nn.functional as F

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import semfuse_data as sd  # noqa: E402
import train_cli as tc  # noqa: E402
from models import ImageDSNet, count_params  # noqa: E402
from train_lidar import lovasz_softmax  # noqa: E402

RGB_CLASSES = [c for c in sd.CLASSES if c != "unlabeled"]
NC = len(RGB_CLASSES)
LUT = np.full(256, sd.IGNORE, np.uint8)
for k, n in enumerate(RGB_CLASSES):
    LUT[sd.CLASSES.index(n)] = k
IN_W, IN_H = 224, 128


def load(data_dir, seeds=None, exclude=()):
    I, L, used = [], [], []
    for f in sorted(glob.glob(os.path.join(data_dir, "cams_seed*.npz"))):
        seed = int(os.path.basename(f)[len("cams_seed"):-4])
        if (seeds is not None and seed not in seeds) or seed in exclude:
            continue
        z = np.load(f)
        for cam in ("rgb0", "rgb1"):
            if f"{cam}_img" in z:
                I.append(z[f"{cam}_img"])
                L.append(LUT[z[f"{cam}_lab"]])
        used.append(seed)
    return np.concatenate(I), np.concatenate(L), used


def to_tensor(img, lab):
    x = torch.from_numpy(img).permute(0, 3, 1, 2).float() / 255.0
    y = torch.from_numpy(lab.astype(np.int64))
    return x, y


RARE = [RGB_CLASSES.index(n) for n in
        ("person", "bicycle", "truck", "object", "traffic-sign", "barrier", "pole")]


def augment(x, y, rng, rare_zoom=0.0, net=(IN_W, IN_H), crop=None):
    """x B,3,h,w in 0..1 (BGR), y B,h,w -> augmented at the network size `net` (W, H).
    Whole frames (crop None): zoomed 1-1.5x; with probability rare_zoom a crop is zoomed 1.5-2.5x
    around a pixel of a rare class present in the frame. With crop (W, H): training crops of that
    size at the network's scale (frame stretched to `net`), scale 0.8-1.4x, centred on a rare-class
    pixel with probability rare_zoom (the network is fully convolutional: it runs on whole frames
    at `net` after training)."""
    B = x.shape[0]
    out_w, out_h = crop or net
    outx, outy = [], []
    for b in range(B):
        xi, yi = x[b:b + 1], y[b:b + 1, None].float()
        s = rng.uniform(1.0, 1.5) if crop is None else rng.uniform(0.8, 1.4)
        h, w = xi.shape[2:]
        centre = None
        if rare_zoom > 0 and rng.random() < rare_zoom:
            yb = y[b].numpy()
            present = [c for c in RARE if (yb == c).any()]
            if present:
                vv, uu = np.nonzero(yb == rng.choice(present))
                j = rng.integers(0, len(vv))
                centre = (vv[j], uu[j])
                if crop is None:
                    s = rng.uniform(1.5, 2.5)
        # source pixels of the crop: out size at the network scale, over the zoom
        ch = min(h, int(out_h * h / net[1] / s))
        cw = min(w, int(out_w * w / net[0] / s))
        oy, ox = rng.integers(0, h - ch + 1), rng.integers(0, w - cw + 1)
        if centre is not None:
            oy = int(np.clip(centre[0] - ch // 2 + rng.integers(-ch // 4, ch // 4 + 1), 0, h - ch))
            ox = int(np.clip(centre[1] - cw // 2 + rng.integers(-cw // 4, cw // 4 + 1), 0, w - cw))
        xi = xi[:, :, oy:oy + ch, ox:ox + cw]
        yi = yi[:, :, oy:oy + ch, ox:ox + cw]
        xi = F.interpolate(xi, size=(out_h, out_w), mode="bilinear", align_corners=False)
        yi = F.interpolate(yi, size=(out_h, out_w), mode="nearest")
        if rng.random() < 0.5:
            xi, yi = xi.flip(3), yi.flip(3)
        outx.append(xi)
        outy.append(yi)
    x = torch.cat(outx)
    y = torch.cat(outy)[:, 0].long()
    g = lambda a, b, shape=(B, 1, 1, 1): torch.from_numpy(rng.uniform(a, b, shape)).float()
    gray = x.mean(1, keepdim=True)
    x = gray + (x - gray) * g(0.5, 1.5)                      # saturation
    x = x * g(0.85, 1.15, (B, 3, 1, 1))                       # white balance
    m = x.mean((1, 2, 3), keepdim=True)
    x = (x - m) * g(0.6, 1.4) + m * g(0.5, 1.5)               # contrast, brightness
    x = x.clamp(0, 1) ** g(0.7, 1.4)                          # gamma
    blur = rng.random(B) < 0.3
    if blur.any():
        k = torch.tensor([1.0, 2.0, 1.0])
        k = (k[:, None] * k[None]) / 16
        xb = F.conv2d(F.pad(x, (1, 1, 1, 1), mode="replicate"), k.expand(3, 1, 3, 3), groups=3)
        x = torch.where(torch.from_numpy(blur)[:, None, None, None], xb, x)
    x = x + torch.randn_like(x) * g(0, 0.025)                 # sensor noise
    return x.clamp(0, 1), y


def prep_eval(x, net=(IN_W, IN_H)):
    return F.interpolate(x, size=(net[1], net[0]), mode="bilinear", align_corners=False)


def evaluate(model, I, L, mean, std, batch=16, net=(IN_W, IN_H)):
    """Pixel IoU at the exported label resolution (e.g. 212x120): logits upsampled bilinearly."""
    model.eval()
    conf = np.zeros((NC, NC), np.int64)
    with torch.no_grad():
        for i in range(0, len(I), batch):
            x, y = to_tensor(I[i:i + batch], L[i:i + batch])
            lg = model((prep_eval(x, net) - mean) / std)
            lg = F.interpolate(lg, size=y.shape[1:], mode="bilinear", align_corners=False)
            p = lg.argmax(1).numpy()
            y = y.numpy()
            k = y != sd.IGNORE
            np.add.at(conf, (y[k], p[k]), 1)
    model.train()
    tp = np.diag(conf).astype(float)
    present = conf.sum(1) > 0
    iou = tp / np.maximum(1, conf.sum(1) + conf.sum(0) - tp)
    return float(iou[present].mean() * 100), {RGB_CLASSES[c]: round(100 * iou[c], 1)
                                              for c in range(NC) if present[c]}, conf


def main():
    ap = tc.training_parser("rgb", minutes=45, batch=8, fine_tuning=True)
    ap.add_argument("--rare-zoom", type=float, default=0.0)
    ap.add_argument("--input", type=int, nargs=2, default=[IN_W, IN_H], metavar=("W", "H"),
                    help="network input (frames stretched to it; multiples of 16)")
    ap.add_argument("--crop", type=int, nargs=2, default=None, metavar=("W", "H"),
                    help="train on crops of this size at the network scale (default: whole frames)")
    args = ap.parse_args()
    net = tuple(args.input)
    crop = tuple(args.crop) if args.crop else None
    rng = tc.start_training(args)
    I, L, seeds = load(args.data, exclude=(args.test_seed, args.val_seed))
    Iv, Lv, _ = load(args.data, seeds=[args.val_seed])
    Iv, Lv = Iv[::4], Lv[::4]
    x0 = I[::10].reshape(-1, 3).astype(np.float64) / 255
    mean = torch.tensor(x0.mean(0), dtype=torch.float32).view(1, 3, 1, 1)
    std = torch.tensor(x0.std(0), dtype=torch.float32).view(1, 3, 1, 1)
    if args.init:   # keep the normalisation the model was trained with
        ck0 = torch.load(args.init)
        mean, std = ck0["mean"], ck0["std"]
    freq = np.bincount(L[::4][L[::4] != sd.IGNORE].ravel(), minlength=NC).astype(np.float64)
    freq /= freq.sum()
    w = np.clip(1.0 / np.sqrt(freq + 1e-4), 1.0, 1e9)
    w = np.minimum(w / w[freq > 0].min(), 20.0)
    arch = json.loads(args.arch)
    model = ImageDSNet(NC, **arch)
    if args.init:
        model.load_state_dict(torch.load(args.init)["model"])
    info = {"train_seeds": seeds, "frames": int(len(I)), "val_seed": args.val_seed,
            "test_seed": args.test_seed, "mean_bgr": mean.flatten().tolist(),
            "std_bgr": std.flatten().tolist(), "class_freq": freq.round(5).tolist(),
            "class_weights": w.round(3).tolist(), "classes": RGB_CLASSES, "arch": arch,
            "params": count_params(model), "input": list(net), "crop": args.crop,
            "label_size": [int(L.shape[2]), int(L.shape[1])], "args": vars(args)}
    print(json.dumps(info), flush=True)
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=1e-4)
    wt = torch.tensor(w, dtype=torch.float32)
    budget, t0, it, hist = args.minutes * 60, time.time(), 0, []
    next_eval = args.eval_every_min * 60
    save = lambda name: torch.save({"model": model.state_dict(), "arch": arch, "mean": mean,
                                    "std": std, "it": it, "train_seeds": seeds,
                                    "input": list(net)},
                                   os.path.join(args.out, name))
    while time.time() - t0 < budget:
        el = time.time() - t0
        lr = args.lr * min(1.0, it / max(1, args.warmup)) * (0.02 + 0.98 * 0.5 * (1 + math.cos(math.pi * el / budget)))
        for gr in opt.param_groups:
            gr["lr"] = lr
        idx = rng.integers(0, len(I), args.batch)
        x, y = to_tensor(I[idx], L[idx])
        x, y = augment(x, y, rng, args.rare_zoom, net, crop)
        logits = model((x - mean) / std)
        yd = F.interpolate(y[:, None].float(), size=logits.shape[2:], mode="nearest")[:, 0].long()
        loss = F.cross_entropy(logits, yd, weight=wt, ignore_index=sd.IGNORE) + \
            lovasz_softmax(F.softmax(logits, 1), yd)
        opt.zero_grad()
        loss.backward()
        opt.step()
        it += 1
        hist.append(float(loss))
        if it % 25 == 0:
            print(f"it {it} t {el / 60:.1f} min lr {lr:.2e} loss {np.mean(hist[-25:]):.4f}",
                  flush=True)
        if el >= next_eval:
            next_eval += args.eval_every_min * 60
            miou, per, _ = evaluate(model, Iv, Lv, mean, std, net=net)
            print(f"EVAL it {it} t {el / 60:.1f} min val mIoU {miou:.2f} {per}", flush=True)
            save("last.pt")
    miou, per, _ = evaluate(model, Iv, Lv, mean, std, net=net)
    print(f"EVAL final it {it} val mIoU {miou:.2f} {per}", flush=True)
    save("last.pt")
    info.update(iterations=it, minutes=(time.time() - t0) / 60, final_val_miou=miou)
    with open(os.path.join(args.out, "stats.json"), "w") as f:
        json.dump(info, f, indent=1)


if __name__ == "__main__":
    main()
