"""Shared pieces of LiDAR training / evaluation: label lookup, normalisation, kNN
back-projection (perception::back_project, kKnnVote), per-point IoU as eval/confusion.cpp."""
import glob
import os

import numpy as np

import semfuse_data as sd

# taxonomy label -> network class (0..12); sky, unlabeled and empty pixels -> 255 (ignored)
LUT = np.full(256, sd.IGNORE, np.uint8)
for k, name in enumerate(sd.LIDAR_CLASSES):
    LUT[sd.CLASSES.index(name)] = k
# network class -> taxonomy label
TO_TAX = np.array([sd.CLASSES.index(n) for n in sd.LIDAR_CLASSES], np.int64)


def seed_of(path):
    return int(os.path.basename(path)[len("lidar_seed"):-4])


def downsample_columns(proj, label, stride):
    """Range images at 1/stride of the columns, as RangeProjection builds them at that width:
    columns c*stride .. c*stride+stride-1 become column c and the closest filled pixel of them
    keeps it (col = floor(azimuth * W) makes the narrow image's column floor(c_wide / stride)).
    proj N x 5 x H x W (range 0 = empty), label N x H x W."""
    if stride == 1:
        return proj, label
    N, C, H, W = proj.shape
    assert W % stride == 0, f"width {W} is not a multiple of the column stride {stride}"
    r = proj[:, 0].astype(np.float32).reshape(N, H, W // stride, stride)
    pick = np.where(r > 0, r, np.inf).argmin(-1)[..., None]          # N x H x W/s x 1
    p5 = proj.reshape(N, C, H, W // stride, stride)
    out = np.take_along_axis(p5, pick[:, None], -1)[..., 0]
    lab = np.take_along_axis(label.reshape(N, H, W // stride, stride), pick, -1)[..., 0]
    return np.ascontiguousarray(out), np.ascontiguousarray(lab)


def load_lidar(data_dir, seeds=None, exclude=(11,), keep_points=False, skip=(), concat=True,
               width_stride=1):
    files = sorted(glob.glob(os.path.join(data_dir, "lidar_seed*.npz")))
    P, L, meta = [], [], []
    for f in files:
        seed = seed_of(f)
        if (seeds is not None and seed not in seeds) or (seeds is None and seed in exclude):
            continue
        if seed in skip:
            continue
        z = np.load(f)
        proj, lab = downsample_columns(z["proj"], LUT[z["label"]], width_stride)
        P.append(proj)
        L.append(lab)
        m = {"seed": seed, "scans": len(z["proj"])}
        if keep_points and "pts" in z:
            m.update(pts=z["pts"], plabel=z["plabel"], offsets=z["offsets"], beams=z["beams"])
        meta.append(m)
    if not concat:
        return P, L, meta
    if not P:
        raise SystemExit(f"no lidar_seed*.npz for seeds {seeds} in {data_dir}")
    return np.concatenate(P), np.concatenate(L), meta


def channel_stats(P, max_scans=200):
    """Mean / std of range, x, y, z, intensity over filled pixels (RangeStatisticsAccumulator)."""
    idx = np.linspace(0, len(P) - 1, min(len(P), max_scans)).astype(int)
    s = P[idx].astype(np.float64)
    filled = s[:, 0] > 0
    mean = [float(s[:, c][filled].mean()) for c in range(5)]
    std = [float(s[:, c][filled].std()) for c in range(5)]
    return np.array(mean), np.array(std)


def knn_back_project(probs, rimg, row, col, prange, k=5, window=5, cutoff=1.0):
    """probs C x H x W (per-pixel probabilities), rimg H x W ranges (0 = empty), per point row /
    col (-1 outside) and range -> N x C, as perception::back_project (kKnnVote)."""
    C, H, W = probs.shape
    n = len(row)
    out = np.full((n, C), 1.0 / C, np.float32)
    inside = np.nonzero(row >= 0)[0]
    r0, c0, pr = row[inside].astype(np.int64), col[inside].astype(np.int64), prange[inside]
    half = window // 2
    offs = [(dr, dc) for dr in range(-half, half + 1) for dc in range(-half, half + 1)]
    D = np.full((len(inside), len(offs)), np.inf, np.float32)
    PIX = np.zeros((len(inside), len(offs)), np.int64)
    flat_r = rimg.reshape(-1)
    for j, (dr, dc) in enumerate(offs):
        rr = r0 + dr
        cc = (c0 + dc) % W
        ok = (rr >= 0) & (rr < H)
        p = np.where(ok, rr, 0) * W + cc
        rng = flat_r[p]
        d = np.abs(rng - pr)
        good = ok & (rng > 0) & (d <= cutoff)
        D[:, j] = np.where(good, d, np.inf)
        PIX[:, j] = p
    kk = min(k, len(offs))
    part = np.argpartition(D, kk - 1, axis=1)[:, :kk]
    dsel = np.take_along_axis(D, part, 1)
    psel = np.take_along_axis(PIX, part, 1)
    flat_p = probs.reshape(C, -1).T  # HW x C
    w = np.isfinite(dsel).astype(np.float32)
    cnt = w.sum(1, keepdims=True)
    acc = (flat_p[psel] * w[..., None]).sum(1)
    own = r0 * W + c0
    res = np.where(cnt > 0, acc / np.maximum(cnt, 1), flat_p[own])
    out[inside] = res
    return out


def confusion_add(conf, gt_tax, pred_tax, ncls=len(sd.CLASSES)):
    m = gt_tax != sd.UNLABELED
    np.add.at(conf, (gt_tax[m].astype(np.int64), pred_tax[m].astype(np.int64)), 1)


def iou_from_confusion(conf):
    """Per-class IoU (%) for classes present in the ground truth (eval/confusion.cpp)."""
    tp = np.diag(conf).astype(np.float64)
    fn = conf.sum(1) - tp
    fp = conf.sum(0) - tp
    iou = {}
    for c, name in enumerate(sd.CLASSES):
        if c == sd.UNLABELED or tp[c] + fn[c] == 0:
            continue
        iou[name] = 100.0 * tp[c] / (tp[c] + fp[c] + fn[c])
    miou = float(np.mean(list(iou.values()))) if iou else float("nan")
    acc = 100.0 * tp.sum() / max(1, conf.sum())
    return iou, miou, acc
