#!/usr/bin/env python3
"""Dataset export: simulated sequence folders -> the compact arrays training needs.

  export.py sim --seeds 1 2 3 --seconds 10 --data tools/train/data [--randomise] [--keep-points]
      runs `semfuse sim` per seed (a randomised scene / lighting / sensor-noise config per seed
      with --randomise), exports, and deletes the sequence folder (1.7 GB per 20 s otherwise).
  export.py seq --dir SEQ --data tools/train/data [--keep-points]
      exports an existing folder (kept).

Per seed it writes
  lidar_seed{N}.npz  proj float16 (S,5,128,1024) [range, x, y, z, intensity] as
                     perception::RangeProjection builds it (beam table, closest point per pixel),
                     label uint8 (S,128,1024) taxonomy label, 255 = empty pixel;
                     with --keep-points also the raw points (pts float32 (M,4), plabel, offsets)
                     for per-point evaluation with the kNN back-projection.
  cams_seed{N}.npz   per camera: {cam}_img uint8 (F,h,w[,3]) (BGR / gray, area-downscaled),
                     {cam}_lab uint8 (F,h,w) (nearest), {cam}_boxes int32 (K,7) frame, label,
                     x0, y0, x1, y1, visible_pixels in full-resolution pixels, {cam}_size (W,H).
"""
import argparse
import os
import shutil
import subprocess
import sys
import time

import numpy as np
import yaml

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, HERE)
import semfuse_data as sd  # noqa: E402

CAM_SIZE = {"rgb": (212, 120), "thermal": (160, 128)}   # downscaled (w, h): 848x480/4, 640x512/4


def randomised_config(seed):
    """Domain randomisation that costs nothing at training time: scene content, lighting and
    sensor noise drawn per seed (cameras at a low rate: consecutive frames are near-duplicates)."""
    r = np.random.default_rng(1000 + seed)
    u = lambda a, b: float(np.round(r.uniform(a, b), 3))
    i = lambda a, b: int(r.integers(a, b + 1))
    return {
        "scene": {
            "blocks_x": i(3, 5), "blocks_y": i(2, 4), "block_size_m": u(28, 40),
            "park_fraction": u(0.1, 0.4), "building_height_min_m": u(4, 8),
            "building_height_max_m": u(14, 30), "street_tree_spacing_m": u(9, 20),
            "street_pole_spacing_m": u(15, 35), "people_standing": i(14, 40),
            "people_walking": i(16, 40), "cars_parked": i(15, 35), "cars_driving": i(4, 10),
            "trucks": i(2, 6), "bicycles_parked": i(6, 16), "bicycles_riding": i(4, 12),
            "traffic_signs": i(10, 26), "small_objects": i(20, 50), "daylight": u(0.45, 1.0),
            "sun_elevation_deg": u(15, 80), "sun_azimuth_deg": u(0, 360),
            "ambient_temperature_c": u(5, 30),
        },
        "trajectory": {"altitude_min_m": u(3, 6), "altitude_max_m": u(10, 17)},
        "lidar": {"range_noise_sigma_m": u(0.01, 0.03), "dropout_probability": u(0.005, 0.03),
                  "intensity_noise_sigma": u(0.01, 0.05)},
        "cameras": [{"name": "rgb0", "rate_hz": 3.0}, {"name": "rgb1", "rate_hz": 3.0},
                    {"name": "thermal", "rate_hz": 2.0}],
    }


def thermal_config(seed, rate_hz):
    """randomised_config for a thermal detector's data: the thermal camera at rate_hz with its
    noise (NETD) and automatic gain control drawn per seed, the RGB cameras at a token rate."""
    cfg = randomised_config(seed)
    r = np.random.default_rng(3000 + seed)
    u = lambda a, b: float(np.round(r.uniform(a, b), 3))
    cfg["cameras"] = [{"name": "rgb0", "rate_hz": 0.5}, {"name": "rgb1", "rate_hz": 0.5},
                      {"name": "thermal", "rate_hz": rate_hz,
                       "thermal_noise_sigma_k": u(0.03, 0.12),
                       "agc_low_percentile": u(0.2, 2.0), "agc_high_percentile": u(98.0, 99.8),
                       "agc_equalization": u(0.2, 0.8)}]
    return cfg


def kitti_like_config(seed):
    """randomised_config with KITTI's sensor: a Velodyne HDL-64E at a car's roof height (about
    1.7 m above the road, KITTI's mount is 1.73 m) instead of the UAV's OS0-128 (cameras at a
    token rate: only the LiDAR is exported for this geometry)."""
    cfg = randomised_config(seed)
    r = np.random.default_rng(2000 + seed)
    h = float(np.round(r.uniform(1.55, 1.95), 3))
    cfg["lidar"].update(preset="velodyne-hdl64", mount_xyz_m=[0, 0, 0])
    cfg["trajectory"] = {"altitude_min_m": h, "altitude_max_m": h + 0.05, "lateral_max_m": 1.0,
                         "yaw_sway_deg": 10, "vibration_deg": 0.05,
                         "speed_min_mps": 2.0, "speed_max_mps": 8.0}
    cfg["cameras"] = [{"name": c, "rate_hz": 0.5} for c in ("rgb0", "rgb1", "thermal")]
    return cfg


def save_npz(path, **arrays):
    """np.savez_compressed to a temporary name + rename: a reader (training that picks up new
    seeds while the export runs) never sees half a file."""
    tmp = path + ".part"
    with open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)
    os.replace(tmp, path)


def export_lidar(seq, out_path, keep_points, stride=1, width=1024):
    """Range images with one row per beam of the sequence's LiDAR and `width` columns."""
    calib = sd.read_yaml(os.path.join(seq, "calibration.yaml"))
    beams = len(calib["lidar"]["beam_elevation_rad"])
    proj = sd.lidar_projection_from_calibration(calib, height=beams, width=width)
    files = sorted(f for f in os.listdir(os.path.join(seq, "lidar")) if f.endswith(".scan"))
    files = files[::stride]
    S = len(files)
    P = np.zeros((S, 5, proj.height, proj.width), np.float16)
    L = np.zeros((S, proj.height, proj.width), np.uint8)
    pts, plab, offs = [], [], [0]
    for k, f in enumerate(files):
        s = sd.read_scan(os.path.join(seq, "lidar", f), verify_checksum=(k == 0))
        img, lab, _, _, _, _ = proj.project(s["x"], s["y"], s["z"], s["intensity"], s["label"])
        P[k] = img
        L[k] = lab
        if keep_points:
            pts.append(np.stack([s["x"], s["y"], s["z"], s["intensity"]], 1))
            plab.append(s["label"].copy())
            offs.append(offs[-1] + len(s["x"]))
    extra = {}
    if keep_points:
        extra = {"pts": np.concatenate(pts), "plabel": np.concatenate(plab),
                 "offsets": np.array(offs, np.int64)}
    save_npz(out_path, proj=P, label=L, files=np.array(files),
                        beams=np.array(calib["lidar"]["beam_elevation_rad"]), **extra)
    return S


def export_cams(seq, out_path, frame_stride=1, cam_size=None):
    calib = sd.read_yaml(os.path.join(seq, "calibration.yaml"))
    cam_size = cam_size or CAM_SIZE
    pack = os.path.join(ROOT, "build", "img_pack")
    arrays = {}
    for cam in calib["cameras"]:
        name, kind = cam["name"], cam["kind"]
        w, h = cam_size["thermal" if kind == "thermal" else "rgb"]
        imgs = sorted(os.listdir(os.path.join(seq, name, "image")))[::frame_stride]
        frames = [int(f.split(".")[0]) for f in imgs]
        for part, interp, key in (("image", "area", "img"), ("labels", "nearest", "lab")):
            paths = [os.path.join(seq, name, part, f) for f in imgs]
            tmp = out_path + f".{name}.{key}.u8"
            res = subprocess.run([pack, tmp, str(w), str(h), interp] + paths,
                                 capture_output=True, text=True, check=True)
            n, hh, ww, c = map(int, res.stdout.split())
            a = np.fromfile(tmp, np.uint8).reshape((n, hh, ww) + ((c,) if c > 1 else ()))
            os.remove(tmp)
            arrays[f"{name}_{key}"] = a
        boxes = sd.read_boxes(os.path.join(seq, name, "boxes_gt.csv"))
        fmap = {f: i for i, f in enumerate(frames)}
        boxes = boxes[np.isin(boxes[:, 0], frames)]
        boxes[:, 0] = [fmap[f] for f in boxes[:, 0]]
        arrays[f"{name}_boxes"] = boxes
        arrays[f"{name}_size"] = np.array([cam["width"], cam["height"]])
    save_npz(out_path, cams=np.array([c["name"] for c in calib["cameras"]]), **arrays)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    a = sub.add_parser("sim")
    a.add_argument("--seeds", type=int, nargs="+", required=True)
    a.add_argument("--seconds", type=float, default=10)
    a.add_argument("--randomise", action="store_true")
    a.add_argument("--tmp", default="/tmp/semfuse-train-seq")
    b = sub.add_parser("seq")
    b.add_argument("--dir", required=True)
    b.add_argument("--seed", type=int, required=True)
    for p in (a, b):
        p.add_argument("--data", default=os.path.join(HERE, "data"))
        p.add_argument("--keep-points", action="store_true")
        p.add_argument("--frame-stride", type=int, default=1, help="keep every k-th camera frame")
        p.add_argument("--semfuse", default=os.path.join(ROOT, "build", "release", "semfuse"))
        p.add_argument("--threads", type=int, default=1)
        p.add_argument("--rgb-size", type=int, nargs=2, metavar=("W", "H"),
                       default=CAM_SIZE["rgb"], help="downscaled RGB frames (default 212 120)")
        p.add_argument("--thermal-size", type=int, nargs=2, metavar=("W", "H"),
                       default=CAM_SIZE["thermal"],
                       help="downscaled thermal frames (default 160 128)")
        p.add_argument("--cams-only", action="store_true",
                       help="write only cams_seedN.npz (e.g. a second resolution in another --data)")
        p.add_argument("--lidar-only", action="store_true", help="write only lidar_seedN.npz")
        p.add_argument("--lidar-width", type=int, default=1024, help="range-image columns")
        p.add_argument("--scan-stride", type=int, default=1, help="keep every k-th scan")
    a.add_argument("--kitti-like", action="store_true",
                   help="with --randomise: HDL-64E at 1.55-1.95 m (kitti_like_config)")
    a.add_argument("--thermal-rate", type=float, default=0.0,
                   help="with --randomise: the thermal camera at this rate with randomised "
                   "noise / AGC, RGB at 0.5 Hz (thermal_config)")
    args = ap.parse_args()
    os.makedirs(args.data, exist_ok=True)
    jobs = []
    if args.cmd == "seq":
        jobs = [(args.seed, args.dir, False)]
    else:
        jobs = [(s, os.path.join(args.tmp, f"seed{s}"), True) for s in args.seeds]
    for seed, seq, made in jobs:
        t0 = time.time()
        if made:
            shutil.rmtree(seq, ignore_errors=True)
            cmd = [args.semfuse, "sim", "--seed", str(seed), "--seconds", str(args.seconds),
                   "--out", seq, "--threads", str(args.threads), "--no-progress"]
            if args.randomise:
                cfg_path = os.path.join(args.data, f"sim_seed{seed}.yaml")
                with open(cfg_path, "w") as f:
                    if args.kitti_like:
                        cfg = kitti_like_config(seed)
                    elif args.thermal_rate > 0:
                        cfg = thermal_config(seed, args.thermal_rate)
                    else:
                        cfg = randomised_config(seed)
                    yaml.safe_dump(cfg, f, sort_keys=False)
                cmd += ["--config", cfg_path]
            subprocess.run(cmd, check=True)
        t1 = time.time()
        n = 0
        if not args.cams_only:
            n = export_lidar(seq, os.path.join(args.data, f"lidar_seed{seed}.npz"),
                             args.keep_points, args.scan_stride, args.lidar_width)
        if not args.lidar_only:
            size = dict(CAM_SIZE, rgb=tuple(args.rgb_size), thermal=tuple(args.thermal_size))
            export_cams(seq, os.path.join(args.data, f"cams_seed{seed}.npz"), args.frame_stride,
                        size)
        if made:
            shutil.rmtree(seq)
        print(f"seed {seed}: {n} scans, sim {t1 - t0:.0f} s, export {time.time() - t1:.0f} s",
              flush=True)


if __name__ == "__main__":
    main()
