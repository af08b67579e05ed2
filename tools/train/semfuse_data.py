"""Readers for semfuse sequence folders (docs/sequence-format.md) and the range projection of
src/semfuse/perception/range_projection.cpp, re-implemented in numpy so that training inputs are
exactly what `LidarSegmenter` feeds the network at run time.
"""
import os
import struct

import numpy as np
import yaml

SCAN_MAGIC = b"SFSCAN01"
MASK64 = (1 << 64) - 1

# Taxonomy uav15 (configs/taxonomy/uav15.yaml); label 14 = unlabeled (ignored in evaluation).
CLASSES = ["building", "road", "sidewalk", "terrain", "vegetation", "sky", "person", "bicycle",
           "car", "truck", "barrier", "pole", "traffic-sign", "object", "unlabeled"]
UNLABELED = 14
SKY = 5
# The LiDAR networks predict every class but sky (no LiDAR return) and unlabeled.
LIDAR_CLASSES = [c for i, c in enumerate(CLASSES) if i not in (SKY, UNLABELED)]
IGNORE = 255


def checksum(data):
    """sequence.cpp checksum(): multiply-rotate over little-endian 8-byte words (slow in Python)."""
    n = len(data)
    h = 0x243f6a8885a308d3 ^ n
    words = np.frombuffer(data[: n - n % 8], dtype="<u8")
    for w in words.tolist():
        h = ((((h << 29) | (h >> 35)) & MASK64) ^ w) * 0x9e3779b97f4a7c15 & MASK64
    tail = int.from_bytes(data[n - n % 8:] + b"\0" * 8, "little") & MASK64 if n % 8 else 0
    h = ((((h << 29) | (h >> 35)) & MASK64) ^ tail) * 0x9e3779b97f4a7c15 & MASK64
    return h ^ (h >> 32)


def read_scan(path, verify_checksum=False):
    """One .scan file: dict with x, y, z, intensity (float32), time_offset_ns (int32), ring,
    column (uint16), label (uint8 or None), stamp_ns."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:8] != SCAN_MAGIC:
        raise ValueError(f"{path}: not a semfuse scan file (bad magic)")
    version, flags, n, stamp = struct.unpack_from("<IIQq", data, 8)
    if version != 1:
        raise ValueError(f"{path}: scan version {version}, expected 1")
    has_labels = bool(flags & 1)
    expect = 32 + n * (24 + (1 if has_labels else 0)) + 8
    if len(data) != expect:
        raise ValueError(f"{path}: size {len(data)} bytes, expected {expect} for {n} points")
    if verify_checksum:
        stored = struct.unpack_from("<Q", data, len(data) - 8)[0]
        if stored != checksum(data[:-8]):
            raise ValueError(f"{path}: checksum mismatch")
    o = 32
    out = {"stamp_ns": stamp}
    for k in ("x", "y", "z", "intensity"):
        out[k] = np.frombuffer(data, "<f4", n, o)
        o += 4 * n
    out["time_offset_ns"] = np.frombuffer(data, "<i4", n, o)
    o += 4 * n
    out["ring"] = np.frombuffer(data, "<u2", n, o)
    o += 2 * n
    out["column"] = np.frombuffer(data, "<u2", n, o)
    o += 2 * n
    out["label"] = np.frombuffer(data, "u1", n, o) if has_labels else None
    return out


def read_yaml(path):
    with open(path) as f:
        return yaml.safe_load(f)


def read_boxes(path):
    """boxes_gt.csv -> int array (K, 7): frame, label, x0, y0, x1, y1, visible_pixels."""
    rows = []
    with open(path) as f:
        next(f)
        for line in f:
            p = line.strip().split(",")
            if len(p) < 9:
                continue
            rows.append([int(p[0]), int(p[3]), int(p[4]), int(p[5]), int(p[6]), int(p[7]),
                         int(p[8])])
    return np.array(rows, dtype=np.int32).reshape(-1, 7)


class RangeProjection:
    """perception::RangeProjection with row_mode beam_table (nearest beam by elevation, divided
    by ring_stride) and the default full-turn window (column 0 behind the sensor, clockwise)."""

    def __init__(self, beam_elevation_rad, height, width, min_range_m, max_range_m):
        self.beams = np.asarray(beam_elevation_rad, dtype=np.float64)
        assert np.all(np.diff(self.beams) < 0), "beam elevations must strictly decrease"
        self.height, self.width = height, width
        self.stride = len(self.beams) // height
        assert self.stride * height == len(self.beams), "rings must be a multiple of the height"
        self.min_r, self.max_r = min_range_m, max_range_m

    def pixels(self, x, y, z):
        """Per point: row, col (int32, -1 outside), range (float32, as the C++ float sqrt)."""
        x64, y64, z64 = (np.asarray(a, np.float64) for a in (x, y, z))
        r64 = np.sqrt(x64 * x64 + y64 * y64 + z64 * z64)
        ok = (r64 >= self.min_r) & (r64 <= self.max_r)
        d = np.mod(np.pi - np.arctan2(y64, x64), 2 * np.pi)
        col = np.minimum(self.width - 1, (d / (2 * np.pi) * self.width).astype(np.int64))
        elev = np.arcsin(np.clip(z64 / np.maximum(r64, 1e-12), -1, 1))
        # nearest beam of a decreasing table (ties as the C++: the lower beam index wins only if
        # strictly closer)
        neg = -self.beams  # increasing
        hi = np.searchsorted(neg, -elev, side="left")  # first beam with beam <= elev
        hi_c = np.clip(hi, 1, len(self.beams) - 1)
        up = self.beams[hi_c - 1] - elev
        dn = elev - self.beams[hi_c]
        beam = np.where(up < dn, hi_c - 1, hi_c)
        beam = np.where(hi == 0, 0, np.where(hi >= len(self.beams), len(self.beams) - 1, beam))
        row = np.clip(beam // self.stride, 0, self.height - 1)
        row = np.where(ok, row, -1).astype(np.int32)
        col = np.where(ok, col, -1).astype(np.int32)
        r32 = np.sqrt(np.asarray(x, np.float32) ** 2 + np.asarray(y, np.float32) ** 2 +
                      np.asarray(z, np.float32) ** 2)
        return row, col, r32

    def project(self, x, y, z, intensity, label=None):
        """Range image as the C++ builds it: the closest point keeps a pixel.
        Returns (img float32 5xHxW [range, x, y, z, intensity], lab uint8 HxW (255 = empty),
        point_index int32 HxW (-1 = empty), row, col, range per point)."""
        H, W = self.height, self.width
        row, col, r = self.pixels(x, y, z)
        valid = np.nonzero(row >= 0)[0]
        pix = row[valid].astype(np.int64) * W + col[valid]
        order = np.lexsort((r[valid], pix))            # by pixel, then range
        pix_s = pix[order]
        first = np.ones(len(pix_s), bool)
        first[1:] = pix_s[1:] != pix_s[:-1]
        keep = valid[order[first]]
        kp = pix_s[first]
        img = np.zeros((5, H * W), np.float32)
        img[0, kp] = r[keep]
        img[1, kp] = x[keep]
        img[2, kp] = y[keep]
        img[3, kp] = z[keep]
        img[4, kp] = intensity[keep]
        lab = np.full(H * W, IGNORE, np.uint8)
        if label is not None:
            lab[kp] = label[keep]
        pidx = np.full(H * W, -1, np.int32)
        pidx[kp] = keep
        return (img.reshape(5, H, W), lab.reshape(H, W), pidx.reshape(H, W), row, col, r)


def lidar_projection_from_calibration(calib, height=128, width=1024):
    li = calib["lidar"]
    return RangeProjection(li["beam_elevation_rad"], height, width, li["min_range_m"],
                           li["max_range_m"])


def write_kitti_bin(path, x, y, z, intensity):
    np.stack([x, y, z, intensity], 1).astype("<f4").tofile(path)
