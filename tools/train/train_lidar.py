#!/usr/bin/env python3
"""Trains the OS0-128 range-image segmenter (models.RangeDSNet) on exported simulator data.

  nice -n 19 /usr/bin/python3 tools/train/train_lidar.py --data tools/train/data \
      --out tools/train/runs/lidar --minutes 60

Training time is the budget: the learning rate follows a cosine over --minutes of wall time (one
thread), so the same command fits a slow or fast machine. Inputs are exactly what
perception::LidarSegmenter builds (range, x, y, z, intensity normalised with the training set's
statistics, empty pixels 0). Augmentation: random 512-column crops (azimuth), mirror (y -> -y),
intensity gain / offset / noise, random point dropout, range jitter. Loss: class-weighted cross
entropy + Lovasz-softmax. Writes last.pt (the model that ships: no selection on held-out data) and best.pt (best on the
validation seed, for information), stats.json; evaluate_lidar.py evaluates on the test seed and
exports ONNX.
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
import lidar_common as lc  # noqa: E402
import semfuse_data as sd  # noqa: E402
import train_cli as tc  # noqa: E402
from models import RangeDSNet, count_params  # noqa: E402

NC = len(sd.LIDAR_CLASSES)


def lovasz_softmax(probs, labels, ignore=255):
    """Lovasz-softmax loss (Berman et al. 2018) over the present classes, flattened."""
    C = probs.shape[1]
    p = probs.permute(0, 2, 3, 1).reshape(-1, C)
    y = labels.reshape(-1)
    keep = y != ignore
    p, y = p[keep], y[keep]
    if y.numel() == 0:
        return probs.sum() * 0
    losses = []
    for c in torch.unique(y):
        fg = (y == c).float()
        err = (fg - p[:, c]).abs()
        err_s, perm = torch.sort(err, descending=True)
        fg_s = fg[perm]
        gts = fg_s.sum()
        inter = gts - fg_s.cumsum(0)
        union = gts + (1 - fg_s).cumsum(0)
        jac = 1 - inter / union
        jac[1:] = jac[1:] - jac[:-1]
        losses.append(torch.dot(err_s, jac))
    return torch.stack(losses).mean()


RARE = [sd.LIDAR_CLASSES.index(n) for n in
        ("person", "bicycle", "truck", "object", "traffic-sign", "barrier", "pole")]


def row_jitter(x, y, beams, rng, max_offset_m, noise_deg=0.0):
    """A real multi-beam LiDAR's points do not sit on its nominal beam table: each laser is
    mounted at its own height on the head, so a point's elevation seen from the sensor origin is
    off by about offset / range (KITTI's HDL-64E: the lower rows of its range images have 20-45 %
    holes where the simulator's are full). Per scan, each beam gets a vertical offset in
    [-max_offset_m, max_offset_m] and each point an elevation error of noise_deg (sigma), both
    scaled by one factor in [0.3, 1.5] per scan; every point moves to the beam nearest its
    apparent elevation, the closest point keeps a pixel, as RangeProjection does. With 0.03 m and
    0.1 deg the simulated scans' rows fill like KITTI's (lower half: 10 / 50 / 90 % quantiles of
    the row fill 0.54-0.69 / 0.82-0.93 / 0.98, KITTI 0.38-0.41 / 0.74-0.86 / 0.92-1.0).
    x 5,H,W (unnormalised), y H,W. The re-assignment is semfuse_data.RangeProjection's: the
    points are projected as the sensor would see them and keep their true coordinates."""
    H, W = y.shape
    s = rng.uniform(0.3, 1.5)
    off = rng.uniform(-max_offset_m, max_offset_m, H) * s
    bi, ci = np.nonzero(x[0] > 0)
    p = x[:, bi, ci]                                    # 5 x N: range, x, y, z, intensity
    horiz = np.hypot(p[1], p[2])
    shift = off[bi] / np.maximum(p[0], 0.5) + rng.normal(0, np.radians(noise_deg) * s, len(bi))
    z_seen = horiz * np.tan(np.arctan2(p[3], horiz) + shift)   # where the beam table sees it
    proj = sd.RangeProjection(beams, H, W, 0.0, np.inf)
    img, lab, pidx, _, _, _ = proj.project(p[1], p[2], z_seen, p[4], y[bi, ci])
    kept = pidx >= 0
    img[:, kept] = p[:, pidx[kept]]                     # new rows, true values
    return img, lab


def make_batch(P, L, idx, mean, std, width, rng, augment=True, rare_crop=0.0, no_intensity=False,
               beams=None, row_jitter_m=0.0, row_noise_deg=0.0, intensity_gain=(0.7, 1.3)):
    """P, L: arrays (S,5,H,W) / (S,H,W), or lists of such arrays with idx = (list, scan) pairs.
    no_intensity: the intensity channel is 0 (a network for sensors whose remission differs)."""
    if isinstance(P, list):
        x = np.stack([P[a][b] for a, b in idx]).astype(np.float32)   # B,5,H,W
        y = np.stack([L[a][b] for a, b in idx])                      # B,H,W
    else:
        x = P[idx].astype(np.float32)
        y = L[idx].copy()
    B, _, H, W = x.shape
    if no_intensity:
        x[:, 4] = 0
    if augment:
        for b in range(B):
            if row_jitter_m > 0 and rng.random() < 0.8:
                x[b], y[b] = row_jitter(x[b], y[b], beams, rng, row_jitter_m, row_noise_deg)
            s = rng.integers(0, W)
            if rare_crop > 0 and rng.random() < rare_crop:
                # centre the crop on a pixel of a rare class (a random one of those in the scan) (people are ~1e-4 of the pixels)
                present = [c for c in RARE if (y[b] == c).any()]
                cols = np.nonzero((y[b] == rng.choice(present)).any(0))[0] if present else []
                if len(cols):
                    s = (int(rng.choice(cols)) - width // 2 + int(rng.integers(-width // 4,
                                                                               width // 4))) % W
            x[b] = np.roll(x[b], -s, axis=2)
            y[b] = np.roll(y[b], -s, axis=1)
        x, y = x[..., :width], y[..., :width]
        filled = x[:, 0] > 0
        for b in range(B):
            if rng.random() < 0.5:         # mirror: y -> -y reverses the column order
                x[b] = x[b, :, :, ::-1]
                y[b] = y[b, :, ::-1]
                x[b, 2] = -x[b, 2]
        filled = x[:, 0] > 0
        # intensity: gain, offset, noise (remission models differ between sensors)
        gain = rng.uniform(*intensity_gain, (B, 1, 1)).astype(np.float32)
        off = rng.uniform(-0.05, 0.05, (B, 1, 1)).astype(np.float32)
        noise = rng.normal(0, 1, x[:, 4].shape).astype(np.float32) * \
            rng.uniform(0, 0.05, (B, 1, 1)).astype(np.float32)
        if not no_intensity:
            x[:, 4] = np.clip(x[:, 4] * gain + off + noise, 0, 1.5)
        # range jitter along the ray
        j = 1 + rng.normal(0, 1, x[:, 0].shape).astype(np.float32) * 0.002
        x[:, :4] *= j[:, None]
        # point dropout: 0-15 % of the returns, plus occasionally whole beams
        drop = rng.random(x[:, 0].shape) < rng.uniform(0, 0.15, (B, 1, 1))
        beams = rng.random((B, H, 1)) < rng.uniform(0, 0.05, (B, 1, 1))
        drop |= beams
        x[:, :, :, :][np.broadcast_to(drop[:, None], x.shape)] = 0
        y[drop] = sd.IGNORE
        filled = x[:, 0] > 0
    else:
        filled = x[:, 0] > 0
    xn = (x - mean[None, :, None, None]) / std[None, :, None, None]
    xn *= filled[:, None]
    return torch.from_numpy(np.ascontiguousarray(xn, np.float32)), \
        torch.from_numpy(np.ascontiguousarray(y).astype(np.int64))


def evaluate_pixels(model, P, L, mean, std, batch=4, no_intensity=False):
    model.eval()
    conf = np.zeros((NC, NC), np.int64)
    with torch.no_grad():
        for i in range(0, len(P), batch):
            idx = np.arange(i, min(len(P), i + batch))
            x, y = make_batch(P, L, idx, mean, std, P.shape[-1], None, augment=False,
                              no_intensity=no_intensity)
            pred = model(x).argmax(1).numpy()
            y = y.numpy()
            m = y != sd.IGNORE
            np.add.at(conf, (y[m], pred[m]), 1)
    model.train()
    tp = np.diag(conf).astype(float)
    present = conf.sum(1) > 0
    iou = tp / np.maximum(1, conf.sum(1) + conf.sum(0) - tp)
    return float(iou[present].mean() * 100), {sd.LIDAR_CLASSES[c]: round(100 * iou[c], 1)
                                              for c in range(NC) if present[c]}


def main():
    ap = tc.training_parser("lidar", minutes=60, batch=4, fine_tuning=True,
                            arch_help="JSON kwargs of RangeDSNet")
    ap.add_argument("--crop-width", type=int, default=256)
    ap.add_argument("--lovasz", type=float, default=1.0)
    ap.add_argument("--width-stride", type=int, default=1,
                    help="train on range images with 1/N of the columns (1024 / N wide)")
    ap.add_argument("--rare-crop", type=float, default=0.0,
                    help="share of crops centred on a rare-class pixel")
    ap.add_argument("--no-intensity", action="store_true",
                    help="intensity channel 0 (manifest intensity_scale 0): for real sensors "
                    "whose remission the simulator does not model")
    ap.add_argument("--row-jitter", type=float, default=0.0, metavar="M",
                    help="per-beam vertical offsets up to M metres move points between rows "
                    "(row_jitter: a real sensor's ring assignment)")
    ap.add_argument("--row-noise-deg", type=float, default=0.0,
                    help="with --row-jitter: per-point elevation noise (sigma, degrees)")
    ap.add_argument("--intensity-gain", type=float, nargs=2, default=[0.7, 1.3])
    args = ap.parse_args()
    rng = tc.start_training(args)

    # Training seeds: every lidar_seed*.npz but the test and validation seeds; files that appear
    # while training runs (the export still going) are added every few minutes.
    excl = (args.test_seed, args.val_seed)
    ws = args.width_stride
    P, L, meta = lc.load_lidar(args.data, exclude=excl, concat=False, width_stride=ws)
    if not P:
        raise SystemExit("no training data")
    Pe, Le, _ = lc.load_lidar(args.data, seeds=[args.val_seed], width_stride=ws)
    Pe, Le = Pe[::4], Le[::4]   # 1 in 4 validation scans for the periodic check
    mean, std = lc.channel_stats(np.concatenate([p[::4] for p in P]))
    if args.init:   # keep the normalisation the model was trained with
        ck0 = torch.load(args.init)
        assert ck0.get("width_stride", 1) == ws, "--width-stride differs from the checkpoint's"
        mean, std = np.asarray(ck0["mean"]), np.asarray(ck0["std"])
    if args.no_intensity:
        mean[4], std[4] = 0.0, 1.0
    mean, std = mean.astype(np.float32), std.astype(np.float32)
    beams = np.asarray(np.load(glob.glob(os.path.join(args.data, "lidar_seed*.npz"))[0])["beams"],
                       np.float64)
    Ls = np.concatenate([l[::8] for l in L])
    freq = np.bincount(Ls[Ls != sd.IGNORE].ravel(), minlength=NC).astype(np.float64)
    freq /= freq.sum()
    weights = np.clip(1.0 / np.sqrt(freq + 1e-4), 1.0, 50.0)
    weights /= weights[freq > 0].min()
    weights = np.minimum(weights, 20.0)
    arch = json.loads(args.arch)
    model = RangeDSNet(NC, **arch)
    if args.init:
        model.load_state_dict(torch.load(args.init)["model"])
    stats = {"stats_from_seeds": [m["seed"] for m in meta],
             "test_seed": args.test_seed, "val_seed": args.val_seed, "mean": mean.tolist(), "std": std.tolist(),
             "class_freq": freq.round(5).tolist(), "class_weights": weights.round(3).tolist(),
             "classes": sd.LIDAR_CLASSES, "arch": arch, "params": count_params(model),
             "args": vars(args)}
    print(json.dumps(stats), flush=True)
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=1e-4)
    wt = torch.tensor(weights, dtype=torch.float32)
    budget = args.minutes * 60
    t0 = time.time()
    next_eval = args.eval_every_min * 60
    best = -1.0
    it = 0
    hist = []
    next_reload = 180
    while True:
        el = time.time() - t0
        if el >= budget:
            break
        if el >= next_reload:
            next_reload += 180
            P2, L2, m2 = lc.load_lidar(args.data, exclude=excl, concat=False,
                                       skip=[m["seed"] for m in meta], width_stride=ws)
            if m2:
                P += P2
                L += L2
                meta += m2
                print(f"added seeds {[m['seed'] for m in m2]}: {len(meta)} seeds, "
                      f"{sum(len(p) for p in P)} scans", flush=True)
        frac = el / budget
        warm = min(1.0, it / max(1, args.warmup))
        lr = args.lr * warm * (0.02 + 0.98 * 0.5 * (1 + math.cos(math.pi * frac)))
        for g in opt.param_groups:
            g["lr"] = lr
        sizes = np.array([len(p) for p in P])
        a = rng.choice(len(P), args.batch, p=sizes / sizes.sum())
        idx = [(int(k), int(rng.integers(0, sizes[k]))) for k in a]
        x, y = make_batch(P, L, idx, mean, std, args.crop_width, rng, rare_crop=args.rare_crop,
                          no_intensity=args.no_intensity, beams=beams,
                          row_jitter_m=args.row_jitter, row_noise_deg=args.row_noise_deg,
                          intensity_gain=args.intensity_gain)
        logits = model(x)
        loss = F.cross_entropy(logits, y, weight=wt, ignore_index=sd.IGNORE)
        if args.lovasz > 0:
            loss = loss + args.lovasz * lovasz_softmax(F.softmax(logits, 1), y)
        opt.zero_grad()
        loss.backward()
        opt.step()
        it += 1
        hist.append(float(loss))
        if it % 25 == 0:
            print(f"it {it} t {el / 60:.1f} min lr {lr:.2e} loss {np.mean(hist[-25:]):.4f}",
                  flush=True)
        if el >= next_eval or time.time() - t0 >= budget:
            next_eval += args.eval_every_min * 60
            miou, per = evaluate_pixels(model, Pe, Le, mean, std, no_intensity=args.no_intensity)
            print(f"EVAL it {it} t {el / 60:.1f} min pixel mIoU(val seed {args.val_seed})"
                  f" {miou:.2f} {per}", flush=True)
            torch.save({"model": model.state_dict(), "arch": arch, "mean": mean, "std": std,
                        "it": it, "train_seeds": [m["seed"] for m in meta], "width_stride": ws, "no_intensity": args.no_intensity}, os.path.join(args.out, "last.pt"))
            if miou > best:
                best = miou
                torch.save({"model": model.state_dict(), "arch": arch, "mean": mean, "std": std,
                            "it": it, "train_seeds": [m["seed"] for m in meta], "width_stride": ws, "no_intensity": args.no_intensity}, os.path.join(args.out, "best.pt"))
    miou, per = evaluate_pixels(model, Pe, Le, mean, std, no_intensity=args.no_intensity)
    print(f"EVAL final it {it} pixel mIoU {miou:.2f} {per}", flush=True)
    torch.save({"model": model.state_dict(), "arch": arch, "mean": mean, "std": std, "it": it, "train_seeds": [m["seed"] for m in meta], "width_stride": ws, "no_intensity": args.no_intensity},
               os.path.join(args.out, "last.pt"))
    stats.update(train_seeds=[m["seed"] for m in meta],
                 train_scans=int(sum(len(p) for p in P)), iterations=it,
                 minutes=(time.time() - t0) / 60, final_val_pixel_miou=miou)
    with open(os.path.join(args.out, "stats.json"), "w") as f:
        json.dump(stats, f, indent=1)


if __name__ == "__main__":
    main()
