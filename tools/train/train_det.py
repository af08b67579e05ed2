#!/usr/bin/env python3
"""Trains the tiny detector (models.TinyDet, NanoDet output contract) on exported simulator
frames for person, bicycle, car, truck: by default RGB (rgb0 + rgb1, 212x120 -> 224x128 network
input); `--cameras thermal --input 192 160` trains the thermal one (8-bit gray frames, given to
the network as three equal channels, as the C++ Detector replicates them).

  nice -n 19 /usr/bin/python3 tools/train/train_det.py --minutes 40 --out tools/train/runs/det
  nice -n 19 /usr/bin/python3 tools/train/train_det.py --data tools/train/data_thermal \
      --cameras thermal --input 192 160 --minutes 40 --out tools/train/runs/det_thermal

Targets: each GT box (visible extent) is assigned to stride 8 (longer side <= 64 input px) or 16;
cells whose centre lies in the box's central region (radius 1.5 strides around the centre) are
positives (the smaller box wins). Loss: sigmoid focal loss on all cells, distribution focal loss
(GFL, reg_max 7) and GIoU on positives. Photometric augmentation as train_rgb.py, mirror.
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
from models import TinyDet, count_params  # noqa: E402

DET_CLASSES = ["person", "bicycle", "car", "truck"]
TAX2DET = {sd.CLASSES.index(n): k for k, n in enumerate(DET_CLASSES)}
IN_W, IN_H = 224, 128   # network input (--input); set_input() changes it
CAMERAS = ("rgb0", "rgb1")   # --cameras
STRIDES = (8, 16)
REG_MAX = 7
MIN_SIDE = 3.0   # input px; smaller GT boxes are ignored


def set_input(width, height, cameras):
    """Network input size and the cameras whose frames are loaded (module-wide: targets(),
    to_input() and the evaluation use them)."""
    global IN_W, IN_H, CAMERAS
    assert width % 16 == 0 and height % 16 == 0, "input sides must be multiples of 16"
    IN_W, IN_H, CAMERAS = width, height, tuple(cameras)


def add_cli(ap):
    ap.add_argument("--cameras", default=",".join(CAMERAS),
                    help="comma-separated cameras whose frames train / evaluate (rgb0,rgb1 | thermal)")
    ap.add_argument("--input", type=int, nargs=2, metavar=("W", "H"), default=(IN_W, IN_H),
                    help="network input (multiples of 16)")


def load(data_dir, seeds=None, exclude=()):
    """Frames (F,h,w,3) uint8 BGR (gray frames as three equal channels) and boxes per frame."""
    I, B, used = [], [], []
    for f in sorted(glob.glob(os.path.join(data_dir, "cams_seed*.npz"))):
        seed = int(os.path.basename(f)[len("cams_seed"):-4])
        if (seeds is not None and seed not in seeds) or seed in exclude:
            continue
        z = np.load(f)
        for cam in CAMERAS:
            img, bx, (W, H) = z[f"{cam}_img"], z[f"{cam}_boxes"], z[f"{cam}_size"]
            if img.ndim == 3:
                img = np.repeat(img[..., None], 3, axis=3)
            for k in range(len(img)):
                b = bx[bx[:, 0] == k]
                keep = [i for i in range(len(b)) if int(b[i, 1]) in TAX2DET]
                b = b[keep]
                boxes = np.zeros((len(b), 5), np.float32)
                if len(b):
                    boxes[:, 0] = [TAX2DET[int(c)] for c in b[:, 1]]
                    boxes[:, 1] = b[:, 2] * IN_W / W
                    boxes[:, 2] = b[:, 3] * IN_H / H
                    boxes[:, 3] = b[:, 4] * IN_W / W
                    boxes[:, 4] = b[:, 5] * IN_H / H
                I.append(img[k])
                B.append(boxes)
        used.append(seed)
    return np.stack(I), B, used


def photometric(x, rng, colour=True):
    """Brightness / contrast / gamma / noise; with colour also saturation and per-channel gains
    (off for thermal frames, whose three channels stay equal)."""
    B = x.shape[0]
    g = lambda a, b, shape=(B, 1, 1, 1): torch.from_numpy(rng.uniform(a, b, shape)).float()
    if colour:
        gray = x.mean(1, keepdim=True)
        x = gray + (x - gray) * g(0.5, 1.5)
        x = x * g(0.85, 1.15, (B, 3, 1, 1))
    m = x.mean((1, 2, 3), keepdim=True)
    x = (x - m) * g(0.6, 1.4) + m * g(0.5, 1.5)
    x = x.clamp(0, 1) ** g(0.7, 1.4)
    noise = torch.randn_like(x[:, :1] if not colour else x) * g(0, 0.025)
    x = x + noise
    return x.clamp(0, 1)


def to_input(imgs):
    x = torch.from_numpy(imgs).permute(0, 3, 1, 2).float() / 255.0
    return F.interpolate(x, size=(IN_H, IN_W), mode="bilinear", align_corners=False)


def targets(boxes_list):
    """Per level: cls (B,N,C) float, box (B,N,4) input px x0y0x1y1, pos mask (B,N)."""
    out = []
    for s in STRIDES:
        gw, gh = math.ceil(IN_W / s), math.ceil(IN_H / s)
        cx = (np.arange(gw) * s + 0.5 * (s - 1))[None, :].repeat(gh, 0).ravel()
        cy = (np.arange(gh) * s + 0.5 * (s - 1))[:, None].repeat(gw, 1).ravel()
        N = gw * gh
        B = len(boxes_list)
        cls = np.zeros((B, N, len(DET_CLASSES)), np.float32)
        box = np.zeros((B, N, 4), np.float32)
        pos = np.zeros((B, N), bool)
        best_area = np.full((B, N), np.inf)
        for b, bx in enumerate(boxes_list):
            for c, x0, y0, x1, y1 in bx:
                w, h = x1 - x0, y1 - y0
                if min(w, h) < MIN_SIDE:
                    continue
                lvl = 8 if max(w, h) <= 64 else 16
                if lvl != s:
                    continue
                mx, my = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
                r = 1.5 * s
                inside = (cx >= max(x0, mx - r)) & (cx <= min(x1, mx + r)) & \
                         (cy >= max(y0, my - r)) & (cy <= min(y1, my + r))
                if not inside.any():   # tiny box: the nearest cell
                    inside = np.zeros(N, bool)
                    inside[np.argmin((cx - mx) ** 2 + (cy - my) ** 2)] = True
                take = inside & (w * h < best_area[b])
                best_area[b, take] = w * h
                cls[b, take] = 0
                cls[b, take, int(c)] = 1
                box[b, take] = (x0, y0, x1, y1)
                pos[b, take] = True
        out.append((torch.from_numpy(cls), torch.from_numpy(box), torch.from_numpy(pos),
                    torch.from_numpy(np.stack([cx, cy], 1)).float()))
    return out


def giou(a, b):
    ix0, iy0 = torch.max(a[:, 0], b[:, 0]), torch.max(a[:, 1], b[:, 1])
    ix1, iy1 = torch.min(a[:, 2], b[:, 2]), torch.min(a[:, 3], b[:, 3])
    inter = (ix1 - ix0).clamp(min=0) * (iy1 - iy0).clamp(min=0)
    area = lambda t: (t[:, 2] - t[:, 0]).clamp(min=0) * (t[:, 3] - t[:, 1]).clamp(min=0)
    union = area(a) + area(b) - inter + 1e-6
    ex0, ey0 = torch.min(a[:, 0], b[:, 0]), torch.min(a[:, 1], b[:, 1])
    ex1, ey1 = torch.max(a[:, 2], b[:, 2]), torch.max(a[:, 3], b[:, 3])
    enc = (ex1 - ex0) * (ey1 - ey0) + 1e-6
    iou = inter / union
    return iou - (enc - union) / enc, iou


def decode(box_logits, centers, s):
    """box logits (M, 4*(R+1)) -> x0y0x1y1 input px (as the C++ nanodet decode)."""
    p = F.softmax(box_logits.view(-1, 4, REG_MAX + 1), -1)
    d = (p * torch.arange(REG_MAX + 1).float()).sum(-1) * s
    return torch.stack([centers[:, 0] - d[:, 0], centers[:, 1] - d[:, 1],
                        centers[:, 0] + d[:, 2], centers[:, 1] + d[:, 3]], 1)


def loss_fn(model, x, tg):
    total, parts = 0.0, {}
    npos = max(1.0, float(sum(t[2].sum() for t in tg)))
    for (cl, bl), (tc, tb, tp, centers), s in zip(model.forward_raw(x), tg, STRIDES):
        B, C = cl.shape[:2]
        cl = cl.flatten(2).permute(0, 2, 1)            # B,N,C
        bl = bl.flatten(2).permute(0, 2, 1)            # B,N,4(R+1)
        # focal loss
        p = torch.sigmoid(cl)
        ce = F.binary_cross_entropy_with_logits(cl, tc, reduction="none")
        pt = p * tc + (1 - p) * (1 - tc)
        fl = (ce * (1 - pt) ** 2 * (0.25 * tc + 0.75 * (1 - tc))).sum() / npos
        total = total + fl
        parts[f"fl{s}"] = float(fl)
        if tp.any():
            blp = bl[tp]
            cen = centers[None].expand(B, -1, -1)[tp]
            gtb = tb[tp]
            pb = decode(blp, cen, s)
            g, _ = giou(pb, gtb)
            gl = (1 - g).sum() / npos * 2.0
            # DFL: target distance in strides, clipped into [0, R - 0.01]
            dist = torch.stack([cen[:, 0] - gtb[:, 0], cen[:, 1] - gtb[:, 1],
                                gtb[:, 2] - cen[:, 0], gtb[:, 3] - cen[:, 1]], 1) / s
            dist = dist.clamp(0, REG_MAX - 0.01)
            lo = dist.floor().long()
            wl = lo.float() + 1 - dist
            logp = F.log_softmax(blp.view(-1, 4, REG_MAX + 1), -1)
            dfl = -(logp.gather(-1, lo[..., None])[..., 0] * wl +
                    logp.gather(-1, (lo + 1)[..., None])[..., 0] * (1 - wl)).mean(-1)
            dfl = dfl.sum() / npos * 0.5
            total = total + gl + dfl
            parts[f"giou{s}"] = float(gl)
            parts[f"dfl{s}"] = float(dfl)
    return total, parts


def detect(model, x, thr=0.3, nms_iou=0.5):
    """Python twin of the C++ nanodet decode + class-wise NMS -> per image list of (c, score, box)."""
    with torch.no_grad():
        outs = model.forward_raw(x)
    res = [[] for _ in range(x.shape[0])]
    for (cl, bl), s in zip(outs, STRIDES):
        gh, gw = cl.shape[2:]
        cx = (torch.arange(gw) * s + 0.5 * (s - 1)).repeat(gh)
        cy = (torch.arange(gh) * s + 0.5 * (s - 1)).repeat_interleave(gw)
        cen = torch.stack([cx, cy], 1).float()
        for b in range(x.shape[0]):
            sc = torch.sigmoid(cl[b]).flatten(1).T                # N,C
            bb = decode(bl[b].flatten(1).T, cen, s)
            for c in range(sc.shape[1]):
                k = sc[:, c] >= thr
                for i in torch.nonzero(k)[:, 0].tolist():
                    res[b].append((c, float(sc[i, c]), bb[i].numpy()))
    out = []
    for r in res:
        keep = []
        for c in range(len(DET_CLASSES)):
            cand = sorted([d for d in r if d[0] == c], key=lambda d: -d[1])
            while cand:
                d = cand.pop(0)
                keep.append(d)
                cand = [e for e in cand if box_iou(d[2], e[2]) < nms_iou]
        out.append(keep)
    return out


def box_iou(a, b):
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    u = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / u if u > 0 else 0.0


def average_precision(model, I, Bx, mean, std, min_side=MIN_SIDE, thr=0.05):
    """VOC all-point AP at IoU 0.5 per class over GT boxes with both sides >= min_side input px
    (smaller GT boxes and detections matching them are ignored)."""
    model.eval()
    dets = {c: [] for c in range(len(DET_CLASSES))}
    ngt = np.zeros(len(DET_CLASSES), int)
    for i in range(0, len(I), 16):
        x = (to_input(I[i:i + 16]) - mean) / std
        for j, d in enumerate(detect(model, x, thr=thr)):
            gts = Bx[i + j]
            big = [(g[1] - 0 >= 0) and min(g[3] - g[1], g[4] - g[2]) >= min_side for g in gts]
            for g, bg in zip(gts, big):
                ngt[int(g[0])] += bg
            used = np.zeros(len(gts), bool)
            for c, sc, bb in sorted(d, key=lambda t: -t[1]):
                best, bi = 0.0, -1
                for k, g in enumerate(gts):
                    if int(g[0]) != c:
                        continue
                    o = box_iou(bb, g[1:])
                    if o > best:
                        best, bi = o, k
                if best >= 0.5 and not used[bi]:
                    used[bi] = True
                    if big[bi]:
                        dets[c].append((sc, 1))
                elif best >= 0.5 and not big[bi]:
                    pass
                else:
                    dets[c].append((sc, 0))
    model.train()
    ap = {}
    for c, name in enumerate(DET_CLASSES):
        if ngt[c] == 0:
            continue
        d = sorted(dets[c], key=lambda t: -t[0])
        tp = np.cumsum([t[1] for t in d]) if d else np.zeros(0)
        fp = np.cumsum([1 - t[1] for t in d]) if d else np.zeros(0)
        rec = tp / ngt[c] if len(d) else np.zeros(0)
        prec = tp / np.maximum(1, tp + fp) if len(d) else np.zeros(0)
        mrec = np.concatenate([[0], rec, [1]])
        mpre = np.concatenate([[0], prec, [0]])
        for k in range(len(mpre) - 2, -1, -1):
            mpre[k] = max(mpre[k], mpre[k + 1])
        idx = np.nonzero(mrec[1:] != mrec[:-1])[0]
        ap[name] = float(100 * np.sum((mrec[idx + 1] - mrec[idx]) * mpre[idx + 1]))
        ap[name + "_gt"] = int(ngt[c])
        ap[name + "_recall"] = float(100 * rec[-1]) if len(rec) else 0.0
    vals = [v for k, v in ap.items() if k in DET_CLASSES]
    return (float(np.mean(vals)) if vals else float("nan")), ap


def main():
    ap = tc.training_parser("det", minutes=40, batch=16)
    add_cli(ap)
    args = ap.parse_args()
    set_input(args.input[0], args.input[1], args.cameras.split(","))
    colour = CAMERAS != ("thermal",)
    rng = tc.start_training(args)
    I, Bx, seeds = load(args.data, exclude=(args.test_seed, args.val_seed))
    Iv, Bv, _ = load(args.data, seeds=[args.val_seed])
    Iv, Bv = Iv[::4], Bv[::4]
    x0 = I[::10].reshape(-1, 3).astype(np.float64) / 255
    mean = torch.tensor(x0.mean(0), dtype=torch.float32).view(1, 3, 1, 1)
    std = torch.tensor(x0.std(0), dtype=torch.float32).view(1, 3, 1, 1)
    model = TinyDet(len(DET_CLASSES), reg_max=REG_MAX)
    counts = np.bincount(np.concatenate([b[:, 0] for b in Bx]).astype(int),
                         minlength=len(DET_CLASSES))
    info = {"train_seeds": seeds, "frames": int(len(I)), "boxes_per_class": counts.tolist(),
            "classes": DET_CLASSES, "mean_bgr": mean.flatten().tolist(),
            "std_bgr": std.flatten().tolist(), "params": count_params(model),
            "input": [IN_W, IN_H], "cameras": list(CAMERAS), "strides": STRIDES, "reg_max": REG_MAX, "args": vars(args)}
    print(json.dumps(info), flush=True)
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=1e-4)
    budget, t0, it, hist = args.minutes * 60, time.time(), 0, []
    next_eval = args.eval_every_min * 60
    save = lambda: torch.save({"model": model.state_dict(), "mean": mean, "std": std, "it": it,
                               "train_seeds": seeds, "input": [IN_W, IN_H],
                               "cameras": list(CAMERAS)}, os.path.join(args.out, "last.pt"))
    while time.time() - t0 < budget:
        el = time.time() - t0
        lr = args.lr * min(1.0, it / 100) * (0.02 + 0.98 * 0.5 * (1 + math.cos(math.pi * el / budget)))
        for gr in opt.param_groups:
            gr["lr"] = lr
        idx = rng.integers(0, len(I), args.batch)
        x = to_input(I[idx])
        boxes = [Bx[i].copy() for i in idx]
        flip = rng.random(len(idx)) < 0.5
        for k in np.nonzero(flip)[0]:
            x[k] = x[k].flip(2)
            b = boxes[k]
            b[:, 1], b[:, 3] = IN_W - b[:, 3], IN_W - b[:, 1]
        x = photometric(x, rng, colour)
        loss, parts = loss_fn(model, (x - mean) / std, targets(boxes))
        opt.zero_grad()
        loss.backward()
        opt.step()
        it += 1
        hist.append(float(loss))
        if it % 25 == 0:
            print(f"it {it} t {el / 60:.1f} min lr {lr:.2e} loss {np.mean(hist[-25:]):.4f} "
                  f"{ {k: round(v, 3) for k, v in parts.items()} }", flush=True)
        if el >= next_eval:
            next_eval += args.eval_every_min * 60
            m, per = average_precision(model, Iv, Bv, mean, std)
            print(f"EVAL it {it} t {el / 60:.1f} min val mAP50 {m:.2f} {per}", flush=True)
            save()
    m, per = average_precision(model, Iv, Bv, mean, std)
    print(f"EVAL final it {it} val mAP50 {m:.2f} {per}", flush=True)
    save()
    info.update(iterations=it, minutes=(time.time() - t0) / 60, final_val_map50=m)
    with open(os.path.join(args.out, "stats.json"), "w") as f:
        json.dump(info, f, indent=1)


if __name__ == "__main__":
    main()
