#!/usr/bin/python3
"""Writes a small nuScenes v1.0 root (the devkit's table layout, schema as published in the
nuScenes devkit's schema.md) with synthetic geometry: a ground plane, two cars, a pedestrian and a
wall, seen by a ray-cast HDL-32E (LIDAR_TOP, 20 Hz) and six rendered cameras, with ego motion,
sweeps between key frames, and 3D annotations.

    make_nuscenes_fixture.py OUT_DIR [--width 800 --height 450]

Besides the dataset it writes OUT_DIR/expected.json: per key frame of scene-0001 (index in time
order) the number of LiDAR points inside the car and pedestrian annotation boxes that some camera
sees, computed here independently of semfuse (the CLI test compares `semfuse eval --nuscenes`).
Conventions of nuScenes: quaternions (w, x, y, z); calibrated_sensor = sensor -> ego; ego_pose =
ego -> global; LIDAR_TOP frame x right, y forward, z up; the sweep's timestamp is the end of the
turn; the camera fires when the LiDAR crosses the centre of its view.
"""
import argparse
import json
import math
import os

import cv2
import numpy as np

T0_US = 1532402927647951  # a nuScenes-like epoch timestamp (µs)
ELEVATIONS_DEG = [10.67 - 4.0 * r / 3.0 for r in range(32)]
AZIMUTHS = 1084
CAMERAS = [  # channel, yaw of the optical axis in ego (deg), translation in ego
    ("CAM_FRONT", 0.0, (1.70, 0.01, 1.51)),
    ("CAM_FRONT_RIGHT", -55.0, (1.55, -0.49, 1.50)),
    ("CAM_BACK_RIGHT", -110.0, (1.05, -0.48, 1.56)),
    ("CAM_BACK", 180.0, (0.05, 0.00, 1.57)),
    ("CAM_BACK_LEFT", 110.0, (1.05, 0.48, 1.56)),
    ("CAM_FRONT_LEFT", 55.0, (1.52, 0.49, 1.51)),
]


def rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def quat_wxyz(R):
    """Rotation matrix -> unit quaternion (w, x, y, z)."""
    w = math.sqrt(max(0.0, 1 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
    x = math.copysign(math.sqrt(max(0.0, 1 + R[0, 0] - R[1, 1] - R[2, 2])) / 2, R[2, 1] - R[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1 - R[0, 0] + R[1, 1] - R[2, 2])) / 2, R[0, 2] - R[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1 - R[0, 0] - R[1, 1] + R[2, 2])) / 2, R[1, 0] - R[0, 1])
    q = np.array([w, x, y, z])
    return (q / np.linalg.norm(q)).tolist()


class Box:
    """An oriented box: centre, yaw, half sizes (length x, width y, height z), BGR colour."""

    def __init__(self, center, yaw, size_lwh, color):
        self.c = np.array(center, float)
        self.R = rz(yaw)
        self.h = np.array(size_lwh, float) / 2
        self.color = color

    def intersect(self, o, d):
        """Ray parameter of the first hit (inf for none); o, d: (N, 3) in global."""
        ob = (o - self.c) @ self.R
        db = d @ self.R
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (-self.h - ob) / db
            t2 = (self.h - ob) / db
        tmin = np.nanmax(np.minimum(t1, t2), axis=1)
        tmax = np.nanmin(np.maximum(t1, t2), axis=1)
        hit = (tmax >= np.maximum(tmin, 0)) & (tmin > 1e-6)
        return np.where(hit, tmin, np.inf)

    def contains(self, p):
        pb = (p - self.c) @ self.R
        return np.all(np.abs(pb) <= self.h, axis=1)


def ego_pose(t_s, start):
    """T_G_E at t seconds after the scene start: 4 m/s forward, turning at 0.1 rad/s."""
    x0, y0, yaw0 = start
    yaw = yaw0 + 0.1 * t_s
    # Arc of radius v / omega = 40 m.
    x = x0 + 40.0 * (math.sin(yaw) - math.sin(yaw0))
    y = y0 - 40.0 * (math.cos(yaw) - math.cos(yaw0))
    return rz(yaw), np.array([x, y, 0.0])


def world(start):
    """Objects (geometry) and annotations (boxes grown by 0.1 m, as annotators draw them)."""
    R0, t0 = ego_pose(0.0, start)
    yaw0 = start[2]

    def g(p):
        return R0 @ np.array(p, float) + t0

    objects, annotations = [], []
    for name, c, yaw, lwh, color in [
        ("vehicle.car", (12.0, 3.0, 0.9), 0.35, (4.4, 1.8, 1.4), (90, 30, 20)),
        ("vehicle.car", (-11.0, -2.5, 0.9), -0.2, (4.0, 1.7, 1.4), (60, 60, 160)),
        ("human.pedestrian.adult", (6.0, -4.0, 0.95), 0.0, (0.5, 0.5, 1.7), (40, 20, 200)),
    ]:
        objects.append(Box(g(c), yaw0 + yaw, lwh, color))
        annotations.append((name, Box(g(c), yaw0 + yaw, (lwh[0] + 0.2, lwh[1] + 0.2, lwh[2] + 0.2), None)))
    objects.append(Box(g((30.0, 0.0, 4.0)), yaw0, (2.0, 60.0, 8.0), (150, 170, 190)))  # a wall
    return objects, annotations


def cast(objects, o, d):
    """Nearest hit among the ground (z = 0) and the objects: (t, colour index)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t_ground = np.where(d[:, 2] < -1e-9, -o[:, 2] / d[:, 2], np.inf)
    best, which = t_ground, np.zeros(len(o), int)
    for i, b in enumerate(objects):
        t = b.intersect(o, d)
        closer = t < best
        best, which = np.where(closer, t, best), np.where(closer, i + 1, which)
    return best, which


def lidar_points(objects, T_G_N):
    R, t = T_G_N
    el = np.radians(np.repeat(ELEVATIONS_DEG, AZIMUTHS))
    az = np.tile(np.arange(AZIMUTHS) * 2 * math.pi / AZIMUTHS, len(ELEVATIONS_DEG))
    ring = np.repeat(np.arange(32), AZIMUTHS)
    d_n = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=1)
    d = d_n @ R.T
    o = np.broadcast_to(t, d.shape)
    tt, _ = cast(objects, o, d)
    ok = np.isfinite(tt) & (tt < 80.0) & (tt > 1.0)
    p_n = d_n[ok] * tt[ok, None]
    rng = np.random.default_rng(len(p_n))
    inten = rng.integers(0, 256, len(p_n)).astype(np.float32)
    pts = np.column_stack([p_n.astype(np.float32), inten, ring[ok].astype(np.float32)])
    return pts.astype(np.float32)


def render(objects, T_G_C, K, w, h):
    R, t = T_G_C
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    d_c = np.stack([(u - K[0][2]) / K[0][0], (v - K[1][2]) / K[1][1], np.ones_like(u, float)], -1)
    d = d_c.reshape(-1, 3) @ R.T
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    tt, which = cast(objects, np.broadcast_to(t, d.shape), d)
    colors = np.array([(110, 110, 110)] + [b.color for b in objects], np.uint8)
    img = np.where(np.isfinite(tt)[:, None], colors[which], np.array([200, 160, 120], np.uint8))
    return img.reshape(h, w, 3)


class Tables:
    def __init__(self):
        self.t = {n: [] for n in ["scene", "sample", "sample_data", "ego_pose", "calibrated_sensor",
                                  "sensor", "sample_annotation", "instance", "category", "log",
                                  "attribute", "visibility", "map"]}
        self.n = 0

    def token(self, kind):
        self.n += 1
        return f"{kind[:4]}{self.n:028x}"

    def add(self, table, **rec):
        rec = {"token": self.token(table), **rec}
        self.t[table].append(rec)
        return rec["token"]


def link(records):
    for i, r in enumerate(records):
        r["prev"] = records[i - 1]["token"] if i > 0 else ""
        r["next"] = records[i + 1]["token"] if i + 1 < len(records) else ""


def sensors(tb, width, height):
    """sensor + calibrated_sensor records: LIDAR_TOP (x right, y forward) and six cameras."""
    cal = {}
    s = tb.add("sensor", channel="LIDAR_TOP", modality="lidar")
    R_E_N = rz(-math.pi / 2) @ rx(math.radians(0.4))
    cal["LIDAR_TOP"] = (tb.add("calibrated_sensor", sensor_token=s, translation=[0.943713, 0.0, 1.84023],
                               rotation=quat_wxyz(R_E_N), camera_intrinsic=[]),
                        (R_E_N, np.array([0.943713, 0.0, 1.84023])), None)
    f = 0.79 * width  # about 64 deg horizontal field of view, as nuScenes' 1600 px / 1266 px
    K = [[f, 0.0, width / 2 - 0.5], [0.0, f, height / 2 - 0.5], [0.0, 0.0, 1.0]]
    base = np.array([[0, 0, 1.0], [-1.0, 0, 0], [0, -1.0, 0]])  # camera axes in ego
    for ch, yaw, tr in CAMERAS:
        s = tb.add("sensor", channel=ch, modality="camera")
        R = rz(math.radians(yaw)) @ base
        cal[ch] = (tb.add("calibrated_sensor", sensor_token=s, translation=list(tr),
                          rotation=quat_wxyz(R), camera_intrinsic=K), (R, np.array(tr)), K)
    return cal


def compose(A, B):
    return A[0] @ B[0], A[0] @ B[1] + A[1]


def write_scene(out, tb, cal, cats, name, start, n_samples, t_start_us, width, height, expected):
    scene_tok = tb.token("scene")
    objects, annotations = world(start)
    samples, lidar_sd, cam_sd = [], [], {ch: [] for ch, _, _ in CAMERAS}
    instances = [tb.add("instance", category_token=cats[a[0]], nbr_annotations=0,
                        first_annotation_token="", last_annotation_token="") for a in annotations]
    ann_by_inst = [[] for _ in annotations]
    for k in range((n_samples - 1) * 10 + 1):  # LiDAR at 20 Hz, a key frame every 10th sweep
        ts = t_start_us + k * 50000
        key = k % 10 == 0
        T_G_E = ego_pose((ts - t_start_us) * 1e-6, start)
        ep = tb.add("ego_pose", timestamp=ts, rotation=quat_wxyz(T_G_E[0]), translation=T_G_E[1].tolist())
        T_G_N = compose(T_G_E, cal["LIDAR_TOP"][1])
        pts = lidar_points(objects, T_G_N)
        folder = "samples" if key else "sweeps"
        fname = f"{folder}/LIDAR_TOP/n000-{name}__LIDAR_TOP__{ts}.pcd.bin"
        os.makedirs(os.path.join(out, folder, "LIDAR_TOP"), exist_ok=True)
        pts.tofile(os.path.join(out, fname))
        if key:
            samples.append({"token": tb.token("sample"), "timestamp": ts, "scene_token": scene_tok})
        lidar_sd.append({"token": tb.token("sample_data"), "sample_token": samples[-1]["token"],
                         "ego_pose_token": ep, "calibrated_sensor_token": cal["LIDAR_TOP"][0],
                         "timestamp": ts, "fileformat": "pcd", "is_key_frame": key, "height": 0,
                         "width": 0, "filename": fname})
        if not key:
            continue
        # The cameras fire while the LiDAR turns (before the sweep's end stamp).
        views = []
        for ci, (ch, yaw, _) in enumerate(CAMERAS):
            tc = ts - 45000 + ci * 7000
            T_G_Ec = ego_pose((tc - t_start_us) * 1e-6, start)
            ep_c = tb.add("ego_pose", timestamp=tc, rotation=quat_wxyz(T_G_Ec[0]),
                          translation=T_G_Ec[1].tolist())
            T_G_C = compose(T_G_Ec, cal[ch][1])
            img = render(objects, T_G_C, cal[ch][2], width, height)
            fname = f"samples/{ch}/n000-{name}__{ch}__{tc}.jpg"
            os.makedirs(os.path.join(out, "samples", ch), exist_ok=True)
            cv2.imwrite(os.path.join(out, fname), img, [cv2.IMWRITE_JPEG_QUALITY, 90])
            cam_sd[ch].append({"token": tb.token("sample_data"), "sample_token": samples[-1]["token"],
                               "ego_pose_token": ep_c, "calibrated_sensor_token": cal[ch][0],
                               "timestamp": tc, "fileformat": "jpg", "is_key_frame": True,
                               "height": height, "width": width, "filename": fname})
            views.append((T_G_C, cal[ch][2]))
        for ai, (cat, box) in enumerate(annotations):
            ann_by_inst[ai].append({"token": tb.token("sample_annotation"), "sample_token": samples[-1]["token"],
                                    "instance_token": instances[ai], "visibility_token": "4",
                                    "attribute_tokens": [], "translation": box.c.tolist(),
                                    "size": [2 * box.h[1], 2 * box.h[0], 2 * box.h[2]],
                                    "rotation": quat_wxyz(box.R), "num_lidar_pts": 0, "num_radar_pts": 0})
        if expected is not None:
            expected.append(count_in_boxes(pts, T_G_N, views, annotations, width, height))
    for lst in [samples, lidar_sd] + list(cam_sd.values()) + ann_by_inst:
        link(lst)
    for ai, anns in enumerate(ann_by_inst):
        inst = next(i for i in tb.t["instance"] if i["token"] == instances[ai])
        inst.update(nbr_annotations=len(anns), first_annotation_token=anns[0]["token"],
                    last_annotation_token=anns[-1]["token"])
        tb.t["sample_annotation"] += anns
    tb.t["sample"] += samples
    tb.t["sample_data"] += lidar_sd + [r for v in cam_sd.values() for r in v]
    log = tb.add("log", logfile=f"n000-{name}", vehicle="n000", date_captured="2018-07-24",
                 location="synthetic")
    tb.t["scene"].append({"token": scene_tok, "log_token": log, "nbr_samples": len(samples),
                          "first_sample_token": samples[0]["token"],
                          "last_sample_token": samples[-1]["token"], "name": name,
                          "description": "synthetic: two cars, a pedestrian, a wall"})


def count_in_boxes(pts, T_G_N, views, annotations, w, h):
    """Points inside car / pedestrian annotation boxes that some camera sees."""
    p_n = pts[:, :3].astype(np.float64)
    p_g = p_n @ T_G_N[0].T + T_G_N[1]
    seen = np.zeros(len(p_g), bool)
    for (R, t), K in views:
        p_c = (p_g - t) @ R
        z = p_c[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = K[0][0] * p_c[:, 0] / z + K[0][2]
            v = K[1][1] * p_c[:, 1] / z + K[1][2]
        seen |= (z > 1e-3) & (u >= -0.5) & (u < w - 0.5) & (v >= -0.5) & (v < h - 0.5)
    car = np.zeros(len(p_g), bool)
    ped = np.zeros(len(p_g), bool)
    for cat, box in annotations:
        inside = box.contains(p_g)
        if cat == "vehicle.car":
            car |= inside
        else:
            ped |= inside
    return {"points": int(len(pts)), "in_car_box": int((car & seen).sum()),
            "in_pedestrian_box": int((ped & seen & ~car).sum())}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("--width", type=int, default=800)
    ap.add_argument("--height", type=int, default=450)
    a = ap.parse_args()
    tb = Tables()
    cal = sensors(tb, a.width, a.height)
    cats = {}
    for n in ["vehicle.car", "human.pedestrian.adult", "movable_object.barrier"]:
        cats[n] = tb.add("category", name=n, description=f"{n} (nuScenes category)")
    tb.add("visibility", level="v80-100", description="visibility of whole object is between 80 and 100%")
    expected = []
    write_scene(a.out, tb, cal, cats, "scene-0001", (600.0, 1600.0, math.radians(30)), 2, T0_US,
                a.width, a.height, expected)
    write_scene(a.out, tb, cal, cats, "scene-0002", (900.0, 1400.0, math.radians(-60)), 1,
                T0_US + 60_000_000, a.width, a.height, None)
    tables = os.path.join(a.out, "v1.0-mini")
    os.makedirs(tables, exist_ok=True)
    for name, rows in tb.t.items():
        with open(os.path.join(tables, name + ".json"), "w") as f:
            json.dump(rows, f, indent=0)
    with open(os.path.join(a.out, "expected.json"), "w") as f:
        json.dump({"scene": "scene-0001", "frames": expected}, f, indent=1)
    print(f"nuScenes fixture in {a.out}: 2 scenes, {len(expected)} key frames in scene-0001")


if __name__ == "__main__":
    main()
