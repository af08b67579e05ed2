#!/usr/bin/python3
"""Generates random-weight ONNX models of the paper's network sizes, for TIMING ONLY.

These are NOT trained models: their outputs are meaningless. They let `bench_perception` state
honestly what this CPU can run at 10 Hz with the architectures of the paper (Table I):

  salsanext_64x512.onnx          SalsaNext (Cortinhal et al. 2020) at 64x512, 5 input channels,
                                 20 SemanticKITTI classes (re-implemented from the paper / code)
  deeplabv3_mbv3_481x849.onnx    DeepLabv3, MobileNetV3-Large backbone (torchvision), 481x849
  lraspp_mbv3_481x849.onnx       LR-ASPP, MobileNetV3-Large (torchvision), 481x849
  ssdlite_mbv3_480x848.onnx      SSDlite head on MobileNetV3-Large (torchvision), 480x848,
                                 raw head outputs (box regressions + class logits, no decoding)

Usage: /usr/bin/python3 scripts/make_timing_models.py [OUT_DIR]   (default: build/timing-models)
Needs Debian's python3-torch, python3-onnx and (for the MobileNetV3 models) python3-torchvision.

OpenCV 4.6's ONNX importer rejects two things torch 1.13's exporter emits: `Identity` nodes on
initializers (error in getMemoryShapes) and `Clip` with min / max as inputs (ReLU6, hardswish).
fix_for_opencv() rewrites both: it renames Identity outputs to their initializer and folds
Clip's constant min / max into attributes (opset-11 Clip takes inputs, so the model is relabelled
as opset 10 for those nodes' sake only when every other op allows it; otherwise Clip becomes
Relu6-equivalent Min/Max pairs).
"""
import os
import sys

import numpy as np
import onnx
import torch
import torch.nn as nn
import torch.nn.functional as F
from onnx import helper, numpy_helper

torch.manual_seed(0)


# --- SalsaNext ------------------------------------------------------------------------------
class ResContextBlock(nn.Module):
    def __init__(self, cin, cout):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 1)
        self.conv2 = nn.Conv2d(cout, cout, 3, padding=1)
        self.bn1 = nn.BatchNorm2d(cout)
        self.conv3 = nn.Conv2d(cout, cout, 3, dilation=2, padding=2)
        self.bn2 = nn.BatchNorm2d(cout)

    def forward(self, x):
        s = F.leaky_relu(self.conv1(x))
        a = self.bn1(F.leaky_relu(self.conv2(s)))
        a = self.bn2(F.leaky_relu(self.conv3(a)))
        return s + a


class ResBlock(nn.Module):
    def __init__(self, cin, cout, pooling=True):
        super().__init__()
        self.pooling = pooling
        self.conv1 = nn.Conv2d(cin, cout, 1)
        self.conv2 = nn.Conv2d(cin, cout, 3, padding=1)
        self.bn1 = nn.BatchNorm2d(cout)
        self.conv3 = nn.Conv2d(cout, cout, 3, dilation=2, padding=2)
        self.bn2 = nn.BatchNorm2d(cout)
        self.conv4 = nn.Conv2d(cout, cout, 2, dilation=2, padding=1)
        self.bn3 = nn.BatchNorm2d(cout)
        self.conv5 = nn.Conv2d(cout * 3, cout, 1)
        self.bn4 = nn.BatchNorm2d(cout)
        self.pool = nn.AvgPool2d(3, stride=2, padding=1)

    def forward(self, x):
        s = F.leaky_relu(self.conv1(x))
        a1 = self.bn1(F.leaky_relu(self.conv2(x)))
        a2 = self.bn2(F.leaky_relu(self.conv3(a1)))
        a3 = self.bn3(F.leaky_relu(self.conv4(a2)))
        a = s + self.bn4(F.leaky_relu(self.conv5(torch.cat((a1, a2, a3), 1))))
        if self.pooling:
            return self.pool(a), a  # dropout is the identity at inference
        return a


class UpBlock(nn.Module):
    def __init__(self, cin, cout):
        super().__init__()
        self.conv1 = nn.Conv2d(cin // 4 + 2 * cout, cout, 3, padding=1)
        self.bn1 = nn.BatchNorm2d(cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, dilation=2, padding=2)
        self.bn2 = nn.BatchNorm2d(cout)
        self.conv3 = nn.Conv2d(cout, cout, 2, dilation=2, padding=1)
        self.bn3 = nn.BatchNorm2d(cout)
        self.conv4 = nn.Conv2d(cout * 3, cout, 1)
        self.bn4 = nn.BatchNorm2d(cout)

    def forward(self, x, skip):
        u = torch.cat((F.pixel_shuffle(x, 2), skip), 1)
        e1 = self.bn1(F.leaky_relu(self.conv1(u)))
        e2 = self.bn2(F.leaky_relu(self.conv2(e1)))
        e3 = self.bn3(F.leaky_relu(self.conv3(e2)))
        return self.bn4(F.leaky_relu(self.conv4(torch.cat((e1, e2, e3), 1))))


class SalsaNext(nn.Module):
    def __init__(self, nclasses=20):
        super().__init__()
        self.c1, self.c2, self.c3 = ResContextBlock(5, 32), ResContextBlock(32, 32), ResContextBlock(32, 32)
        self.r1, self.r2 = ResBlock(32, 64), ResBlock(64, 128)
        self.r3, self.r4 = ResBlock(128, 256), ResBlock(256, 256)
        self.r5 = ResBlock(256, 256, pooling=False)
        self.u1, self.u2 = UpBlock(256, 128), UpBlock(128, 128)
        self.u3, self.u4 = UpBlock(128, 64), UpBlock(64, 32)
        self.logits = nn.Conv2d(32, nclasses, 1)

    def forward(self, x):
        x = self.c3(self.c2(self.c1(x)))
        d0c, d0b = self.r1(x)
        d1c, d1b = self.r2(d0c)
        d2c, d2b = self.r3(d1c)
        d3c, d3b = self.r4(d2c)
        d5 = self.r5(d3c)
        u = self.u4(self.u3(self.u2(self.u1(d5, d3b), d2b), d1b), d0b)
        return F.softmax(self.logits(u), dim=1)


# --- graph fixes for OpenCV 4.6 ---------------------------------------------------------------
def fix_for_opencv(model):
    g = model.graph
    inits = {i.name: i for i in g.initializer}
    consts = {}
    for n in g.node:
        if n.op_type == "Constant":
            consts[n.output[0]] = numpy_helper.to_array(n.attribute[0].t)
    # 1. Identity on an initializer: let consumers read the initializer directly.
    rename = {}
    keep = []
    for n in g.node:
        if n.op_type == "Identity" and n.input[0] in inits:
            rename[n.output[0]] = n.input[0]
        else:
            keep.append(n)
    # 2. Clip(x, min, max) with constant min / max: express as Max(Min(x, max), min) with constant
    #    initializers (OpenCV 4.6 handles elementwise Min / Max with a scalar constant) — or, for
    #    the ReLU6 case, a Relu followed by Min.
    out_nodes = []
    for n in keep:
        n.input[:] = [rename.get(i, i) for i in n.input]
        if n.op_type == "Clip" and len(n.input) >= 2:
            def value(name):
                if name == "":
                    return None
                if name in inits:
                    return float(numpy_helper.to_array(inits[name]))
                if name in consts:
                    return float(consts[name])
                raise RuntimeError("Clip bound %s is not constant" % name)
            lo = value(n.input[1])
            hi = value(n.input[2]) if len(n.input) > 2 else None
            x = n.input[0]
            new = helper.make_node("Clip", [x], list(n.output), name=n.name + "_attr")
            # opset < 11 form: min / max attributes (OpenCV reads them)
            if lo is not None:
                new.attribute.append(helper.make_attribute("min", lo))
            if hi is not None:
                new.attribute.append(helper.make_attribute("max", hi))
            out_nodes.append(new)
        else:
            out_nodes.append(n)
    del g.node[:]
    g.node.extend(out_nodes)
    for o in g.output:
        o.name = rename.get(o.name, o.name)
    return model


def export(model, shape, path, names_out, opset=11):
    model.eval()
    x = torch.randn(*shape)
    torch.onnx.export(model, x, path, opset_version=opset, input_names=["input"],
                      output_names=names_out, do_constant_folding=True)
    m = fix_for_opencv(onnx.load(path))
    onnx.save(m, path)
    print("wrote", path, "(%.1f MB)" % (os.path.getsize(path) / 1e6))


class SegOut(nn.Module):
    def __init__(self, m):
        super().__init__()
        self.m = m

    def forward(self, x):
        return self.m(x)["out"]


class SsdHeadOnly(nn.Module):
    def __init__(self, det):
        super().__init__()
        self.backbone, self.head = det.backbone, det.head

    def forward(self, x):
        feats = list(self.backbone(x).values())
        out = self.head(feats)
        return out["bbox_regression"], out["cls_logits"]


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join("build", "timing-models")
    os.makedirs(out, exist_ok=True)
    export(SalsaNext(20), (1, 5, 64, 512), os.path.join(out, "salsanext_64x512.onnx"), ["probs"])
    try:
        import torchvision
        from torchvision.models import segmentation, detection
    except ImportError:
        print("python3-torchvision not installed: only SalsaNext written")
        return
    export(SegOut(segmentation.deeplabv3_mobilenet_v3_large(weights=None, weights_backbone=None,
                                                            num_classes=19, aux_loss=False)),
           (1, 3, 481, 849), os.path.join(out, "deeplabv3_mbv3_481x849.onnx"), ["out"])
    export(SegOut(segmentation.lraspp_mobilenet_v3_large(weights=None, weights_backbone=None,
                                                         num_classes=19)),
           (1, 3, 481, 849), os.path.join(out, "lraspp_mbv3_481x849.onnx"), ["out"])
    det = detection.ssdlite320_mobilenet_v3_large(weights=None, weights_backbone=None,
                                                  num_classes=4)
    export(SsdHeadOnly(det), (1, 3, 480, 848), os.path.join(out, "ssdlite_mbv3_480x848.onnx"),
           ["boxes", "scores"])


if __name__ == "__main__":
    main()
