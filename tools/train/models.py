"""Compact networks for one CPU core in OpenCV 4.6 DNN (semfuse perception contracts).

Only ops OpenCV 4.6's ONNX importer handles: Conv (BatchNorm folded by the exporter), Relu,
Add, Concat, Resize (nearest / bilinear, constant scales). No Clip / hardswish.
"""
import copy
import os
import sys

import torch
import torch.nn as nn
import torch.nn.functional as F

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "scripts"))


def conv1x1(cin, cout, bias=False):
    """1x1 convolution. Trained with dilation 2 (identical maths for a 1x1 kernel): torch 1.13 on
    one thread sends undilated 1x1 convs of batches < 16 to its slow im2col + netlib-BLAS path,
    dilated ones to oneDNN (2-3x faster here). undilate_1x1() resets it before export."""
    return nn.Conv2d(cin, cout, 1, 1, 0, dilation=2, bias=bias)


def undilate_1x1(model):
    for m in model.modules():
        if isinstance(m, nn.Conv2d) and m.kernel_size == (1, 1):
            m.dilation = (1, 1)
    return model


def cbr(cin, cout, k=3, s=1, d=1, groups=1):
    if k == 1 and s == 1 and groups == 1:
        return nn.Sequential(conv1x1(cin, cout), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))
    if isinstance(k, int):
        k = (k, k)
    if isinstance(s, int):
        s = (s, s)
    pad = (d * (k[0] // 2), d * (k[1] // 2))
    return nn.Sequential(nn.Conv2d(cin, cout, k, s, pad, dilation=d, groups=groups, bias=False),
                         nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class Res(nn.Module):
    """Residual block of two 3x3 convolutions (second one optionally dilated)."""

    def __init__(self, c, d=1):
        super().__init__()
        self.a = cbr(c, c, 3, 1, 1)
        self.b = nn.Sequential(nn.Conv2d(c, c, 3, 1, d, dilation=d, bias=False), nn.BatchNorm2d(c))

    def forward(self, x):
        return F.relu(x + self.b(self.a(x)))


class RangeSegNet(nn.Module):
    """Range-image segmenter: strided stem (1/2), encoder to 1/8, light decoder with skips, a
    full-resolution 1x1 path from the raw input and a 1x1 classifier at full resolution.

    Input 1x5xHxW (normalised range, x, y, z, intensity), output 1xCxHxW logits.
    """

    def __init__(self, classes, c1=16, c2=32, c3=64, n2=1, n3=2, cf=8, half_head=True):
        super().__init__()
        self.half_head = half_head
        self.stem = cbr(5, c1, 3, 2)                       # 1/2
        self.down2 = cbr(c1, c2, 3, 2)                     # 1/4
        self.enc2 = nn.Sequential(*[Res(c2) for _ in range(n2)])
        self.down3 = cbr(c2, c3, 3, 2)                     # 1/8
        self.enc3 = nn.Sequential(*[Res(c3, d=2 if i % 2 else 1) for i in range(n3)])
        self.dec2 = cbr(c3 + c2, c2, 1)                    # at 1/4
        self.dec2b = cbr(c2, c2, 3)
        self.dec1 = cbr(c2 + c1, c1, 1)                    # at 1/2
        self.dec1b = cbr(c1, c1, 3)
        if half_head:   # classifier at 1/2, logits upsampled (kNN back-projection refines)
            self.head = nn.Conv2d(c1, classes, 1)
        else:           # full-resolution 1x1 path from the raw input
            self.full = cbr(5, cf, 1)
            self.head = nn.Conv2d(c1 + cf, classes, 1)

    def forward(self, x):
        s1 = self.stem(x)
        s2 = self.enc2(self.down2(s1))
        s3 = self.enc3(self.down3(s2))
        d2 = self.dec2b(up_cat(self.dec2, s3, s2))
        d1 = self.dec1b(up_cat(self.dec1, d2, s1))
        if self.half_head:
            return F.interpolate(self.head(d1), scale_factor=2.0, mode="bilinear",
                                 align_corners=False)
        u0 = F.interpolate(d1, scale_factor=2.0, mode="bilinear", align_corners=False)
        return self.head(torch.cat([u0, self.full(x)], 1))


def export_onnx(model, shape, path, output_name="logits", opset=11):
    """torch.onnx.export + the OpenCV 4.6 graph rewrites of scripts/make_timing_models.py."""
    import onnx
    from make_timing_models import fix_for_opencv
    model = fold_decoder(undilate_1x1(copy.deepcopy(model).eval()))
    x = torch.zeros(*shape)
    torch.onnx.export(model, x, path, opset_version=opset, input_names=["input"],
                      output_names=[output_name], do_constant_folding=True)
    m = fix_for_opencv(onnx.load(path))
    onnx.checker.check_model(m)
    onnx.save(m, path)
    return os.path.getsize(path)


def count_params(m):
    return sum(p.numel() for p in m.parameters())


class UpCatConv(nn.Module):
    """Export form of a decoder step cbr_1x1(cat(up(a), b)) (1x1 conv, BatchNorm, ReLU; up =
    nearest 2x): ReLU(up(W_a a) + W_b b + bias) with the BatchNorm folded into the weights and
    the 1x1 convolution split over its two inputs. Exact (a 1x1 convolution commutes with
    nearest upsampling), and the a-part runs at the low resolution: about half the decoder's
    multiply-adds, and no Concat in the graph."""

    def __init__(self, step):
        super().__init__()
        conv, bn = step[0], step[1]
        cout, cin = conv.weight.shape[:2]
        cb = cout                                    # the skip has the step's output width
        s = bn.weight / torch.sqrt(bn.running_var + bn.eps)
        w = conv.weight[:, :, 0, 0] * s[:, None]
        bias = bn.bias - bn.running_mean * s
        if conv.bias is not None:
            bias = bias + conv.bias * s
        self.a = nn.Conv2d(cin - cb, cout, 1, bias=False)
        self.b = nn.Conv2d(cb, cout, 1, bias=True)
        with torch.no_grad():
            self.a.weight.copy_(w[:, :cin - cb, None, None])
            self.b.weight.copy_(w[:, cin - cb:, None, None])
            self.b.bias.copy_(bias)

    def forward(self, a, b):
        return F.relu(F.interpolate(self.a(a), scale_factor=2.0, mode="nearest") + self.b(b))


def up_cat(step, a, b):
    """step(cat(up(a), b)) for a training-form step, or its UpCatConv export form."""
    if isinstance(step, UpCatConv):
        return step(a, b)
    return step(torch.cat([F.interpolate(a, scale_factor=2.0, mode="nearest"), b], 1))


def fold_decoder(model):
    """Replaces the decoder steps dec3 / dec2 / dec1 of a RangeSegNet, RangeDSNet or ImageDSNet
    by their UpCatConv export form, in place; other models are returned unchanged."""
    for name in ("dec3", "dec2", "dec1"):
        step = getattr(model, name, None)
        if isinstance(step, nn.Sequential):
            setattr(model, name, UpCatConv(step.eval()))
    return model


class DSRes(nn.Module):
    """Depthwise-separable residual block: (dw3x3 + pw1x1) twice, dilation on the second dw."""

    def __init__(self, c, d=1):
        super().__init__()
        self.dw1 = cbr(c, c, 3, 1, 1, groups=c)
        self.pw1 = cbr(c, c, 1)
        self.dw2 = cbr(c, c, 3, 1, d, groups=c)
        self.pw2 = nn.Sequential(conv1x1(c, c), nn.BatchNorm2d(c))

    def forward(self, x):
        return F.relu(x + self.pw2(self.dw2(self.pw1(self.dw1(x)))))


def ds_down(cin, cout):
    return nn.Sequential(cbr(cin, cin, 3, 2, groups=cin), cbr(cin, cout, 1))


class RangeDSNet(nn.Module):
    """Range-image segmenter for one CPU core: a dense strided stem (1/2, 1/4), depthwise-separable
    encoder to 1/16 with dilations for context, 1x1 decoder with skips up to 1/2, classifier at
    1/2, logits bilinearly upsampled to the input resolution (the kNN back-projection refines
    boundaries with the full-resolution ranges).

    Input 1x5xHxW (normalised range, x, y, z, intensity), output 1xCxHxW logits.
    """

    def __init__(self, classes, c1=16, c2=32, c3=64, c4=128, n2=1, n3=3, n4=2, dil=False):
        super().__init__()
        self.stem = cbr(5, c1, 3, 2)                                   # 1/2
        self.down2 = cbr(c1, c2, 3, 2)                                 # 1/4
        self.enc2 = nn.Sequential(*[DSRes(c2) for _ in range(n2)])
        self.down3 = ds_down(c2, c3)                                   # 1/8
        self.enc3 = nn.Sequential(*[DSRes(c3, d=(1, 2, 4)[i % 3] if dil else 1) for i in range(n3)])
        self.down4 = ds_down(c3, c4)                                   # 1/16
        self.enc4 = nn.Sequential(*[DSRes(c4, d=(1, 2)[i % 2] if dil else 1) for i in range(n4)])
        self.dec3 = cbr(c4 + c3, c3, 1)
        self.dec2 = cbr(c3 + c2, c2, 1)
        self.dec2b = nn.Sequential(cbr(c2, c2, 3, groups=c2), cbr(c2, c2, 1))
        self.dec1 = cbr(c2 + c1, c1, 1)
        self.dec1b = nn.Sequential(cbr(c1, c1, 3, groups=c1), cbr(c1, c1, 1))
        self.head = conv1x1(c1, classes, bias=True)

    def forward(self, x):
        s1 = self.stem(x)
        s2 = self.enc2(self.down2(s1))
        s3 = self.enc3(self.down3(s2))
        s4 = self.enc4(self.down4(s3))
        d3 = up_cat(self.dec3, s4, s3)
        d2 = self.dec2b(up_cat(self.dec2, d3, s2))
        d1 = self.dec1b(up_cat(self.dec1, d2, s1))
        return F.interpolate(self.head(d1), scale_factor=2.0, mode="bilinear", align_corners=False)


class ImageDSNet(nn.Module):
    """Image segmenter for one CPU core at a low internal resolution (e.g. 224x128): dense
    strided stem, depthwise-separable encoder to 1/16, 1x1 decoder with skips, logits at 1/2 of
    the input (perception::ImageSegmenter resizes the probabilities to the output resolution).
    Input 1x3xHxW, output 1xCx(H/2)x(W/2) logits."""

    def __init__(self, classes, c1=16, c2=32, c3=64, c4=128, n2=1, n3=2, n4=3):
        super().__init__()
        self.stem = cbr(3, c1, 3, 2)
        self.down2 = cbr(c1, c2, 3, 2)
        self.enc2 = nn.Sequential(*[DSRes(c2) for _ in range(n2)])
        self.down3 = ds_down(c2, c3)
        self.enc3 = nn.Sequential(*[DSRes(c3) for _ in range(n3)])
        self.down4 = ds_down(c3, c4)
        self.enc4 = nn.Sequential(*[DSRes(c4) for _ in range(n4)])
        self.dec3 = cbr(c4 + c3, c3, 1)
        self.dec2 = cbr(c3 + c2, c2, 1)
        self.dec2b = nn.Sequential(cbr(c2, c2, 3, groups=c2), cbr(c2, c2, 1))
        self.dec1 = cbr(c2 + c1, c1, 1)
        self.dec1b = nn.Sequential(cbr(c1, c1, 3, groups=c1), cbr(c1, c1, 1))
        self.head = conv1x1(c1, classes, bias=True)

    def forward(self, x):
        s1 = self.stem(x)
        s2 = self.enc2(self.down2(s1))
        s3 = self.enc3(self.down3(s2))
        s4 = self.enc4(self.down4(s3))
        d3 = up_cat(self.dec3, s4, s3)
        d2 = self.dec2b(up_cat(self.dec2, d3, s2))
        d1 = self.dec1b(up_cat(self.dec1, d2, s1))
        return self.head(d1)


class TinyDet(nn.Module):
    """Anchor-free detector with NanoDet's output contract (perception head `nanodet`): per
    stride an (N, C) sigmoid score map and an (N, 4*(reg_max+1)) GFL side-distance map, N = cells
    row-major. Depthwise-separable encoder to 1/16 (ImageDSNet's), heads at strides 8 and 16."""

    def __init__(self, classes, reg_max=7, c1=16, c2=32, c3=64, c4=128, n3=2, n4=3, ch=64):
        super().__init__()
        self.reg_max = reg_max
        self.stem = cbr(3, c1, 3, 2)
        self.down2 = cbr(c1, c2, 3, 2)
        self.enc2 = DSRes(c2)
        self.down3 = ds_down(c2, c3)
        self.enc3 = nn.Sequential(*[DSRes(c3) for _ in range(n3)])
        self.down4 = ds_down(c3, c4)
        self.enc4 = nn.Sequential(*[DSRes(c4) for _ in range(n4)])
        self.lat16 = cbr(c4, ch, 1)
        self.lat8 = cbr(c3 + ch, ch, 1)
        self.heads = nn.ModuleList()
        for _ in range(2):
            self.heads.append(nn.Sequential(cbr(ch, ch, 3, groups=ch), cbr(ch, ch, 1),
                                            cbr(ch, ch, 3, groups=ch), cbr(ch, ch, 1)))
        self.cls = nn.ModuleList([conv1x1(ch, classes, bias=True) for _ in range(2)])
        self.box = nn.ModuleList([conv1x1(ch, 4 * (reg_max + 1), bias=True) for _ in range(2)])
        for c in self.cls:
            nn.init.constant_(c.bias, -4.6)   # prior 0.01

    def features(self, x):
        s2 = self.enc2(self.down2(self.stem(x)))
        s3 = self.enc3(self.down3(s2))
        s4 = self.enc4(self.down4(s3))
        p16 = self.lat16(s4)
        p8 = self.lat8(torch.cat([F.interpolate(p16, scale_factor=2.0, mode="nearest"), s3], 1))
        return [p8, p16]

    def forward_raw(self, x):
        """Training: per level (cls logits B,C,h,w; box logits B,4*(R+1),h,w)."""
        out = []
        for k, f in enumerate(self.features(x)):
            h = self.heads[k](f)
            out.append((self.cls[k](h), self.box[k](h)))
        return out

    def forward(self, x):
        """Export: scores8, boxes8, scores16, boxes16 as (1, N, C) / (1, N, 4*(R+1))."""
        outs = []
        for c, b in self.forward_raw(x):
            outs.append(torch.sigmoid(c).flatten(2).permute(0, 2, 1))
            outs.append(b.flatten(2).permute(0, 2, 1))
        return tuple(outs)
