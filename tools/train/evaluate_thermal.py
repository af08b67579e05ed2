#!/usr/bin/env python3
"""People in real thermal images: RoadScene (../shared/data/rgbt_roadscene_pairs, 50 aligned
RGB + LWIR pairs from FLIR ADAS, no box labels).

RoadScene ships no boxes, so the reference comes from the other modality:

  /usr/bin/python3 tools/train/evaluate_thermal.py truth --out /tmp/roadscene-truth

runs two unrelated COCO detectors on the colour image of each pair (NanoDet-m 416 and
Yolo-Fastest 1.1-XL at 640x480, `semfuse detect`), keeps the people both find (score >= 0.3,
boxes overlapping by IoU >= 0.5; the box is their mean, duplicates merged) and writes truth.json
and contact sheets (sheet*.png: thermal crop | colour crop per person) to check every box by eye.
The reference is therefore people visible in the colour image; people only the thermal camera
sees (night, glare) are not in it, so only recall is measured, not precision.

  /usr/bin/python3 tools/train/evaluate_thermal.py eval --truth /tmp/roadscene-truth/truth.json \
      "shipped=models/yolo-fastest-1.1-xl-thermal.yaml" \
      "xl416=models/yolo-fastest-1.1-xl.yaml --input-size 416x416"

runs each detector (manifest plus `semfuse detect` options) on the thermal images of the frames
outside the tuning set (the five frames of the RealModels thermal test, on which the shipped
thermal manifest was tuned) and prints the share of reference people found (a person box with
IoU >= 0.3) and the person boxes that match no reference person (real people only the thermal
image shows among them). The held-out reference boxes are in
tests/perception/test_real_models.cpp.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
DATA = os.path.normpath(os.path.join(ROOT, "..", "shared", "data", "rgbt_roadscene_pairs"))
SEMFUSE = os.path.join(ROOT, "build", "release", "semfuse")
# The frames the shipped thermal manifest was tuned on (RealModels.ThermalPeopleAreDetected...)
TUNING = {"FLIR_06570.jpg", "FLIR_07786.jpg", "FLIR_06282.jpg", "FLIR_08248.jpg", "FLIR_05005.jpg"}


def iou(a, b):
    x0, y0, x1, y1 = max(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), min(a[3], b[3])
    inter = max(0.0, x1 - x0) * max(0.0, y1 - y0)
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def people(image, manifest_and_options, tmp):
    """Person boxes of `semfuse detect` with a manifest and options on one image."""
    args = manifest_and_options.split()
    out = os.path.join(tmp, "det.json")
    subprocess.run([SEMFUSE, "-q", "detect", "--model", args[0], "--image", image, "--json", out]
                   + args[1:], check=True, stdout=subprocess.DEVNULL, cwd=ROOT)
    with open(out) as f:
        return [d for d in json.load(f)["detections"] if d["label"] == "person"]


def make_truth(args):
    import cv2
    import numpy as np
    os.makedirs(args.out, exist_ok=True)
    truth = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, f in enumerate(sorted(os.listdir(os.path.join(args.data, "vi")))):
            vi = os.path.join(args.data, "vi", f)
            a = [d for d in people(vi, "models/nanodet-m-416.yaml", tmp) if d["score"] >= args.score]
            b = [d for d in people(vi, "models/yolo-fastest-1.1-xl.yaml --input-size 640x480", tmp)
                 if d["score"] >= args.score]
            mine = []
            for d in a:
                match = [e for e in b if iou(d["box"], e["box"]) >= 0.5]
                if not match:
                    continue
                e = max(match, key=lambda m: m["score"])
                box = [round((p + q) / 2, 1) for p, q in zip(d["box"], e["box"])]
                if all(iou(box, t["box"]) < 0.5 for t in mine):   # one person, two boxes
                    mine.append({"file": f, "box": box, "scores": [d["score"], e["score"]]})
            truth += mine
            print(f"\r{i + 1} frames, {len(truth)} people", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    with open(os.path.join(args.out, "truth.json"), "w") as fh:
        json.dump(truth, fh, indent=1)
    cell, cols, per = (440, 260), 3, 9
    for s in range(0, len(truth), per):
        rows = (min(per, len(truth) - s) + cols - 1) // cols
        sheet = np.zeros((rows * cell[1], cols * cell[0], 3), np.uint8)
        for k, t in enumerate(truth[s:s + per]):
            ir = cv2.imread(os.path.join(args.data, "ir", t["file"]))
            vi = cv2.imread(os.path.join(args.data, "vi", t["file"]))
            x0, y0, x1, y1 = t["box"]
            half = max(x1 - x0, y1 - y0) * 0.9 + 10
            cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
            X0, Y0 = int(max(0, cx - half)), int(max(0, cy - half))
            X1, Y1 = int(min(ir.shape[1], cx + half)), int(min(ir.shape[0], cy + half))
            r, c = divmod(k, cols)
            for j, im in enumerate((ir, vi)):
                tile = im[Y0:Y1, X0:X1].copy()
                cv2.rectangle(tile, (int(x0 - X0), int(y0 - Y0)), (int(x1 - X0), int(y1 - Y0)),
                              (0, 255, 0), 1)
                u = c * cell[0] + j * (cell[0] // 2)
                sheet[r * cell[1] + 18:(r + 1) * cell[1], u:u + cell[0] // 2 - 4] = cv2.resize(
                    tile, (cell[0] // 2 - 4, cell[1] - 18))
            cv2.putText(sheet, f"{s + k} {t['file']} {int(x1 - x0)}x{int(y1 - y0)}",
                        (c * cell[0] + 2, r * cell[1] + 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                        (255, 255, 0), 1)
        cv2.imwrite(os.path.join(args.out, f"sheet{s // per}.png"), sheet)
    held = sum(t["file"] not in TUNING for t in truth)
    print(f"{len(truth)} people in {len(set(t['file'] for t in truth))} frames ({held} outside "
          f"the tuning frames): {args.out}/truth.json; check them on {args.out}/sheet*.png")


def evaluate(args):
    with open(args.truth) as f:
        truth = [t for t in json.load(f) if t["file"] not in TUNING]
    files = sorted(set(os.listdir(os.path.join(args.data, "ir"))) - TUNING)
    result = {"frames": len(files), "people": len(truth), "detectors": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for spec in args.detectors:
            name, cmd = spec.split("=", 1)
            found = unmatched = 0
            for f in files:
                dets = people(os.path.join(args.data, "ir", f), cmd, tmp)
                mine = [t for t in truth if t["file"] == f]
                found += sum(any(iou(d["box"], t["box"]) >= 0.3 for d in dets) for t in mine)
                unmatched += sum(all(iou(d["box"], t["box"]) < 0.3 for t in mine) for d in dets)
            result["detectors"][name] = {"command": cmd, "found": found,
                                         "recall": found / max(1, len(truth)),
                                         "unmatched_person_boxes": unmatched}
            print(f"{name:<16} {found}/{len(truth)} people found ({100 * found / max(1, len(truth)):.0f} %), "
                  f"{unmatched} person boxes match no reference person   [{cmd}]", flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=1)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=DATA)
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("truth", help="reference people from the colour images")
    t.add_argument("--out", required=True)
    t.add_argument("--score", type=float, default=0.3)
    e = sub.add_parser("eval", help="recall of thermal detectors on the held-out frames")
    e.add_argument("--truth", required=True)
    e.add_argument("--json", default="")
    e.add_argument("detectors", nargs="+", help="NAME=MANIFEST [semfuse detect options]")
    args = ap.parse_args()
    if not os.path.isdir(args.data):
        raise SystemExit(f"RoadScene pairs not found at {args.data}")
    if not os.access(SEMFUSE, os.X_OK):
        raise SystemExit(f"{SEMFUSE} not built (cmake --preset release && cmake --build --preset release)")
    make_truth(args) if args.cmd == "truth" else evaluate(args)


if __name__ == "__main__":
    main()
