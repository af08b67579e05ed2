#!/usr/bin/python3
"""Re-exports the trained 3D-MiniNet-tiny (SemanticKITTI) at another range-image width, as an ONNX
file that OpenCV 4.6's importer accepts.

The shared data folder ships the network at 64x2048 only (mininet3d_tiny_semantickitti/, see its
SOURCE.md) plus the original PyTorch state dicts. The network is not fully convolutional: its
point branch regroups the 4x4 windows of the range image into an (H/4) x (W/4) grid with fixed
reshapes, so another width needs another export. A 64x512 export covers KITTI's front camera
(+-45 deg, the same angular resolution as 2048 columns over 360 deg) at a quarter of the cost.

The graph is rebuilt here from the state dicts (strict loading: every weight is used, no weight
is left out) with only operations OpenCV 4.6 imports:
  - the 3x3 (dilated) neighbour gather of the context branch (F.unfold in the original) is a
    grouped convolution with fixed one-hot kernels, then a reshape to [1, C, 9, windows];
  - every reshape and every bilinear upsampling has constant sizes (no Shape / Gather chains);
  - the graph ends with the head's logits ('logits' [1, 20, H, W]); the softmax runs in C++.
Identity nodes on initializers (torch 1.13 emits them) are removed.

Checks (printed; a failed check exits with status 1, nothing is written):
  1. torch at 64x2048 vs the shipped 3dmininet_tiny_64x2048_opset11.onnx in OpenCV, on a real KITTI
     scan (the inputs built by build_inputs() below, as lidar-bonnetal's parser builds them):
     same argmax, probabilities within 1e-3 — the rebuilt graph is the trained network;
  2. the new export in OpenCV vs torch at the requested width: same argmax (>= 99.9 %), logits
     within 1e-3.

Usage: /usr/bin/python3 scripts/export_mininet3d.py [--width 512] [--data ../shared/data]
                                                    [--out build/models]
Writes OUT/mininet3d_tiny_semantickitti/3dmininet_tiny_64xW_opset11.onnx (the path the manifest
models/mininet3d-tiny-fov.yaml names). Needs Debian's python3-torch, python3-onnx, python3-opencv.
"""
import argparse
import math
import os
import sys
from collections import OrderedDict

import numpy as np
import onnx
import torch
import torch.nn as nn
import torch.nn.functional as F

H = 64
FOV_UP_DEG, FOV_DOWN_DEG = 3.0, -25.0
MEANS = np.array([12.12, 10.88, 0.23, -1.04, 0.21], np.float32)  # range, x, y, z, remission
STDS = np.array([12.32, 11.47, 6.91, 0.86, 0.16], np.float32)


def lrelu(x):
    return F.leaky_relu(x, 0.1)


def bn(c, eps=1e-3):
    return nn.BatchNorm2d(c, eps=eps)


class DepthwiseSeparable(nn.Module):
    """3x3 depthwise + BN + LeakyReLU, 1x1 pointwise + BN + LeakyReLU, residual when the channel
    count is kept (the residual is added after the activation)."""

    def __init__(self, cin, cout):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cin, 3, 1, 1, groups=cin, bias=False)
        self.pointwise = nn.Conv2d(cin, cout, 1, bias=False)
        self.bn1 = bn(cin)
        self.bn = bn(cout)

    def forward(self, x):
        y = lrelu(self.bn1(self.conv1(x)))
        y = lrelu(self.bn(self.pointwise(y)))
        return y + x if y.shape[1] == x.shape[1] else y


class DepthwiseSeparableTwoDilations(nn.Module):
    """Sum of a plain and a dilated 3x3 depthwise branch, then the pointwise convolution."""

    def __init__(self, cin, cout, dilation):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cin, 3, 1, 1, groups=cin, bias=False)
        self.conv2 = nn.Conv2d(cin, cin, 3, 1, tuple(dilation), tuple(dilation), groups=cin,
                               bias=False)
        self.pointwise = nn.Conv2d(cin, cout, 1, bias=False)
        self.bn1 = bn(cin)
        self.bn2 = bn(cin)
        self.bn = bn(cout)

    def forward(self, x):
        y = lrelu(self.bn1(self.conv1(x))) + lrelu(self.bn2(self.conv2(x)))
        y = lrelu(self.bn(self.pointwise(y)))
        return y + x if y.shape[1] == x.shape[1] else y


class Pair(nn.Module):
    def __init__(self, c, dilation=None):
        super().__init__()
        if dilation is None:
            self.conv1 = DepthwiseSeparable(c, c)
            self.conv2 = DepthwiseSeparable(c, c)
        else:
            self.conv1 = DepthwiseSeparableTwoDilations(c, c, dilation)
            self.conv2 = DepthwiseSeparableTwoDilations(c, c, [2 * dilation[0], 2 * dilation[1]])

    def forward(self, x):
        return self.conv2(self.conv1(x))


def downsample(cin, cout, names):
    """Strided depthwise 3x3 + BN + LeakyReLU, 1x1 + BN + LeakyReLU (BN eps 1e-5 here)."""
    dw, bdw, pw, bpw = names
    return [(dw, nn.Conv2d(cin, cin, 3, 2, 1, groups=cin, bias=False)), (bdw, bn(cin, 1e-5)),
            ("r" + dw, nn.LeakyReLU(0.1)), (pw, nn.Conv2d(cin, cout, 1, bias=False)),
            (bpw, bn(cout, 1e-5)), ("r" + pw, nn.LeakyReLU(0.1))]


def onehot_gather_kernel(channels):
    """[9C, 1, 3, 3] one-hot kernels: output channel 9c + k copies neighbour k (row-major) of
    input channel c — F.unfold's order."""
    w = torch.zeros(channels * 9, 1, 3, 3)
    for c in range(channels):
        for k in range(9):
            w[9 * c + k, 0, k // 3, k % 3] = 1.0
    return w


class PointBranch(nn.Module):
    """The projection module: per 4x4 window, shared 1x1 layers over its 16 points and max pooling
    (local features), the same over the 3x3 neighbourhood of windows at dilations 1-3 (context),
    a (16, 1) convolution over the window's points (spatial), attention, bottleneck."""

    def __init__(self, hw, cin=11, f=96):
        super().__init__()
        self.h, self.w = hw
        c = [f // 8, f // 4, f // 2, f]
        self.conv_fc1, self.bn1 = nn.Conv2d(cin, c[0], 1, bias=False), bn(c[0])
        self.conv_fc2, self.bn2 = nn.Conv2d(c[0], c[1], 1, bias=False), bn(c[1])
        self.conv_fc3, self.bn3 = nn.Conv2d(c[1], c[2], 1, bias=False), bn(c[2])
        self.conv_fc4, self.bn4 = nn.Conv2d(c[2], c[3], 1, bias=False), bn(c[3])
        self.conv_fc_context_1, self.bn_context_1 = nn.Conv2d(c[1], c[2], 1, bias=False), bn(c[2])
        self.conv_fc_context_2, self.bn_context_2 = nn.Conv2d(c[1], c[1], 1, bias=False), bn(c[1])
        self.conv_fc_context_3, self.bn_context_3 = nn.Conv2d(c[1], c[1], 1, bias=False), bn(c[1])
        self.conv, self.bn_conv = nn.Conv2d(cin, f, (16, 1), bias=False), bn(f)
        total = c[3] + f + c[3]
        self.conv_atten = nn.Conv2d(total, total, 1, bias=True)
        self.conv_out, self.bn_out = nn.Conv2d(total, f, 1, bias=False), bn(f)
        self.register_buffer("gather", onehot_gather_kernel(c[1]), persistent=False)
        self.ctx_channels = c[1]

    def forward(self, pts):
        h, w, L = self.h, self.w, self.h * self.w
        x = F.relu(self.bn1(self.conv_fc1(pts)))
        x2 = F.relu(self.bn2(self.conv_fc2(x)))
        x = F.relu(self.bn3(self.conv_fc3(x2)))
        x = F.relu(self.bn4(self.conv_fc4(x)))
        x = F.max_pool2d(x, (16, 1), 1)
        ctx = F.max_pool2d(x2, (16, 1), 1).reshape(1, self.ctx_channels, h, w)
        outs = []
        for d, (conv, norm) in enumerate([(self.conv_fc_context_1, self.bn_context_1),
                                          (self.conv_fc_context_2, self.bn_context_2),
                                          (self.conv_fc_context_3, self.bn_context_3)], 1):
            g = F.conv2d(ctx, self.gather, padding=d, dilation=d, groups=self.ctx_channels)
            g = g.reshape(1, self.ctx_channels, 9, L)
            outs.append(F.max_pool2d(F.relu(norm(conv(g))), (9, 1), 1))
        ctx = torch.cat(outs, 1)
        ctx = ctx.reshape(1, ctx.shape[1], h, w)
        xc = F.relu(self.bn_conv(self.conv(pts)))
        x = torch.cat((x, xc), 1)
        x = x.reshape(1, x.shape[1], h, w)
        x = torch.cat((x, ctx), 1)
        att = torch.sigmoid(self.conv_atten(F.adaptive_avg_pool2d(x, 1)))
        return F.relu(self.bn_out(self.conv_out(x * att)))


def dilations(blocks):
    """The dilation schedule of the third encoder stage: [1, 1], then the column dilation x4
    per block, back to [1, 1] once it passes 8."""
    out, d = [], [1, 1]
    for _ in range(blocks):
        out.append(d)
        d = [d[0], d[1] * 4]
        if d[1] > 8:
            d = [1, 1]
    return out


class Backbone(nn.Module):
    def __init__(self, hw, enc2_blocks, enc3_blocks, f=96):
        super().__init__()
        self.proj = PointBranch(hw)
        self.enc1 = nn.Sequential(OrderedDict(downsample(5, f, ("conv0", "bn0", "conv01", "bn01"))))
        self.enc2 = nn.Sequential(OrderedDict(
            ("residual_%d" % i, Pair(f)) for i in range(enc2_blocks)))
        layers = downsample(f, f, ("conv00", "bn00", "conv01", "bn01"))
        layers += [("residual_%d" % i, Pair(f, d)) for i, d in enumerate(dilations(enc3_blocks))]
        self.enc3 = nn.Sequential(OrderedDict(layers))

    def forward(self, image, points):
        skip2 = self.enc1(image[:, :5])
        skip4 = self.enc2(self.proj(points))
        return self.enc3(skip4), skip2, skip4


class Single(nn.Module):
    def __init__(self, cin, cout):
        super().__init__()
        self.conv1 = DepthwiseSeparable(cin, cout)

    def forward(self, x):
        return self.conv1(x)


class Decoder(nn.Module):
    def __init__(self, dec4_blocks, dec3_blocks, f=96):
        super().__init__()
        self.dec4 = nn.Sequential(OrderedDict(
            [("residual", Single(f, f))] +
            [("residual%d" % i, Single(f, f)) for i in range(dec4_blocks - 1)]))
        self.dec3 = nn.Sequential(OrderedDict(
            [("residual", Single(f, f // 2))] +
            [("residual%d" % i, Single(f // 2, f // 2)) for i in range(dec3_blocks - 1)]))


class MiniNetTiny(nn.Module):
    def __init__(self, width, blocks):
        super().__init__()
        self.width = width
        self.backbone = Backbone((H // 4, width // 4), blocks["enc2"], blocks["enc3"])
        self.decoder = Decoder(blocks["dec4"], blocks["dec3"])
        self.head = nn.Sequential(nn.Conv2d(48, 20, 3, 1, 1))

    def forward(self, proj, points):
        x, skip2, skip4 = self.backbone(proj, points)

        def up(t):  # constant output size: no Shape chain in the graph
            return F.interpolate(t, size=(t.shape[2] * 2, t.shape[3] * 2), mode="bilinear",
                                 align_corners=True)
        x = self.decoder.dec4(up(x) + skip4)
        x = self.decoder.dec3(up(x) + skip2)
        return self.head(up(x))


def count_blocks(sd, prefix, pattern):
    ids = {k[len(prefix):].split(".")[0] for k in sd if k.startswith(prefix)}
    return len([i for i in ids if i.startswith(pattern)])


def load(data_dir, width):
    d = os.path.join(data_dir, "mininet3d_tiny_semantickitti")
    sds = {n: torch.load(os.path.join(d, n), map_location="cpu")
           for n in ("backbone", "segmentation_decoder", "segmentation_head")}
    # Block counts come from the weights (arch_cfg.yaml says block_1: 6, the weights hold 7).
    blocks = {"enc2": count_blocks(sds["backbone"], "enc2.", "residual_"),
              "enc3": count_blocks(sds["backbone"], "enc3.", "residual_"),
              "dec4": count_blocks(sds["segmentation_decoder"], "dec4.", "residual"),
              "dec3": count_blocks(sds["segmentation_decoder"], "dec3.", "residual")}
    m = MiniNetTiny(width, blocks)
    m.backbone.load_state_dict(sds["backbone"], strict=True)
    m.decoder.load_state_dict(sds["segmentation_decoder"], strict=True)
    m.head.load_state_dict(sds["segmentation_head"], strict=True)
    m.eval()
    return m, blocks


def build_inputs(scan, width, azimuth_left_deg=180.0):
    """lidar-bonnetal's spherical projection and 3D-MiniNet's 11-channel window tensors, for the
    `width` columns clockwise from azimuth_left_deg at the 2048-over-360-deg resolution when
    width < 2048 (azimuth_left_deg = 180: the full turn, column 0 behind the sensor)."""
    xyz, rem = scan[:, :3].astype(np.float32), scan[:, 3].astype(np.float32)
    depth = np.linalg.norm(xyz, axis=1)
    up, down = math.radians(FOV_UP_DEG), math.radians(FOV_DOWN_DEG)
    window = 2 * math.pi * width / 2048.0
    d = np.mod(math.radians(azimuth_left_deg) - np.arctan2(xyz[:, 1], xyz[:, 0]), 2 * math.pi)
    keep = (d <= window) & (depth > 0)
    col = np.minimum(width - 1, np.floor(d / window * width)).astype(np.int64)
    pitch = np.arcsin(np.clip(xyz[:, 2] / np.maximum(depth, 1e-9), -1, 1))
    row = np.clip(np.floor((1.0 - (pitch - down) / (up - down)) * H), 0, H - 1).astype(np.int64)
    img = np.zeros((5, H, width), np.float32)
    mask = np.zeros((H, width), bool)
    order = np.argsort(-depth[keep], kind="stable")  # far first: the closest point is written last
    idx = np.nonzero(keep)[0][order]
    vals = np.stack([depth, xyz[:, 0], xyz[:, 1], xyz[:, 2], rem], 0)
    img[:, row[idx], col[idx]] = vals[:, idx]
    mask[row[idx], col[idx]] = True
    norm = ((img - MEANS[:, None, None]) / STDS[:, None, None]) * mask
    # 4x4 windows: [C, 16, L], L = (H/4) x (W/4) windows row-major, 16 = row-major inside.
    def windows(a):
        c = a.shape[0]
        return a.reshape(c, H // 4, 4, width // 4, 4).transpose(0, 2, 4, 1, 3).reshape(
            c, 16, -1)
    raw_w, norm_w, m_w = windows(img), windows(norm), windows(mask[None].astype(np.float32))
    cnt = m_w.sum(1)
    mean = np.where(cnt > 0, raw_w.sum(1) / np.maximum(cnt, 1), 0)
    rel = (raw_w - mean[:, None, :]) * m_w
    dist = np.linalg.norm(rel[1:4], axis=0)[None]
    points = np.concatenate([norm_w, rel, dist], 0)  # [11, 16, L]
    proj = points.reshape(11, 4, 4, H // 4, width // 4).transpose(0, 3, 1, 4, 2).reshape(
        11, H, width)
    return proj[None].astype(np.float32), points[None].astype(np.float32)


def fix_identity(model):
    g = model.graph
    inits = {i.name for i in g.initializer}
    rename, keep = {}, []
    for n in g.node:
        if n.op_type == "Identity" and n.input[0] in inits:
            rename[n.output[0]] = n.input[0]
        else:
            keep.append(n)
    for n in keep:
        n.input[:] = [rename.get(i, i) for i in n.input]
    del g.node[:]
    g.node.extend(keep)
    return model


def cv_forward(path, proj, points, out_name):
    import cv2
    cv2.setNumThreads(1)
    net = cv2.dnn.readNetFromONNX(path)
    net.setInput(proj, "proj")
    net.setInput(points, "points")
    return net.forward(out_name)


def softmax(x):
    e = np.exp(x - x.max(1, keepdims=True))
    return e / e.sum(1, keepdims=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--width", type=int, default=512)
    ap.add_argument("--data", default=os.path.join(os.path.dirname(__file__), "..", "..",
                                                   "shared", "data"))
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "..", "build",
                                                  "models"))
    ap.add_argument("--scan", default=None, help="KITTI .bin for the checks (default: "
                    "kitti_object_samples/velodyne/000002.bin)")
    a = ap.parse_args()
    if a.width % 16 or not 16 <= a.width <= 2048:
        sys.exit("--width must be a multiple of 16 in 16..2048")
    scan_path = a.scan or os.path.join(a.data, "kitti_object_samples", "velodyne", "000002.bin")
    scan = np.fromfile(scan_path, np.float32).reshape(-1, 4)
    torch.set_num_threads(1)

    # 1. the rebuilt graph is the trained network (against the shipped export)
    full, blocks = load(a.data, 2048)
    print("blocks from the weights:", blocks)
    proj, points = build_inputs(scan, 2048)
    with torch.no_grad():
        p_torch = softmax(full(torch.from_numpy(proj), torch.from_numpy(points)).numpy())
    shipped = os.path.join(a.data, "mininet3d_tiny_semantickitti",
                           "3dmininet_tiny_64x2048_opset11.onnx")
    p_ship = cv_forward(shipped, proj, points, "prob")
    agree = (p_torch.argmax(1) == p_ship.argmax(1)).mean()
    diff = np.abs(p_torch - p_ship).max()
    print("check 1: rebuilt torch 64x2048 vs shipped ONNX (OpenCV): argmax agreement %.5f, "
          "max |dprob| %.2e" % (agree, diff))
    if agree < 0.999 or diff > 1e-3:
        sys.exit("check 1 failed: the rebuilt network is not the shipped one")

    # 2. export at the requested width, check it in OpenCV against torch
    m, _ = load(a.data, a.width)
    left = 180.0 if a.width == 2048 else 45.0 * a.width / 512.0
    proj, points = build_inputs(scan, a.width, left)
    out_dir = os.path.join(a.out, "mininet3d_tiny_semantickitti")
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, "3dmininet_tiny_64x%d_opset11.onnx" % a.width)
    tmp = path + ".tmp"
    torch.onnx.export(m, (torch.from_numpy(proj), torch.from_numpy(points)), tmp,
                      input_names=["proj", "points"], output_names=["logits"], opset_version=11,
                      do_constant_folding=True)
    model = fix_identity(onnx.load(tmp))
    onnx.checker.check_model(model)
    onnx.save(model, tmp)
    with torch.no_grad():
        l_torch = m(torch.from_numpy(proj), torch.from_numpy(points)).numpy()
    l_cv = cv_forward(tmp, proj, points, "logits")
    agree = (l_torch.argmax(1) == l_cv.argmax(1)).mean()
    diff = np.abs(l_torch - l_cv).max()
    print("check 2: export 64x%d in OpenCV vs torch: argmax agreement %.5f, max |dlogit| %.2e"
          % (a.width, agree, diff))
    if agree < 0.999 or diff > 1e-3:
        os.remove(tmp)
        sys.exit("check 2 failed: OpenCV does not reproduce the export")
    os.replace(tmp, path)
    print("wrote", os.path.normpath(path))


if __name__ == "__main__":
    main()
