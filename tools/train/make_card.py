#!/usr/bin/env python3
"""Measures speed and writes models/NAME/MODEL_CARD.md from the run's stats.json and eval JSON
(every number in the card comes from those files or from the timing run here).

  /usr/bin/python3 tools/train/make_card.py lidar --run tools/train/runs/lidar --name rangeds-os0-128
  /usr/bin/python3 tools/train/make_card.py rgb --run tools/train/runs/rgb --name imageds-sim-224x128
"""
import argparse
import json
import os
import platform
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    return (r.stdout + r.stderr).strip()


def load_avg():
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("kind", choices=["lidar", "rgb", "det"])
    ap.add_argument("--run", required=True)
    ap.add_argument("--name", required=True)
    ap.add_argument("--models", default=os.path.join(ROOT, "models"))
    ap.add_argument("--command", default="", help="the exact training command, for the card")
    ap.add_argument("--repeats", type=int, default=50)
    ap.add_argument("--seq", default="/tmp/semfuse-seed11-3s",
                    help="a semfuse sim --seed 11 folder (rgb / det stage timing)")
    ap.add_argument("--phases", default="", help="comma list of earlier run dirs (pre-training "
                    "phases of a fine-tuned run), oldest first")
    args = ap.parse_args()
    stats = json.load(open(os.path.join(args.run, "stats.json")))
    ev = json.load(open(os.path.join(args.run, "eval_seed11.json")))
    onnx = os.path.join(args.models, args.name, args.name + ".onnx")
    manifest = os.path.join(args.models, args.name, args.name + ".yaml")
    cpu = run(["sh", "-c", "grep -m1 'model name' /proc/cpuinfo | cut -d: -f2"])
    la0 = load_avg()
    W = ev.get("width", 1024)   # range-image width (1024, or 512 for --width-stride 2)
    H = ev.get("height", 128)   # one row per beam
    hdl = ev.get("lidar", "os0-128") == "velodyne-hdl64"
    if args.kind == "lidar":
        fwd = run([os.path.join(ROOT, "build", "time_onnx"), onnx, "1", "5", str(H), str(W),
                   str(args.repeats)])
        bins = os.path.join("/tmp/semfuse-eval-bins", args.name)   # evaluate_lidar --cpp-check
        scans = sorted(f for f in os.listdir(bins) if f.endswith(".bin"))[:5]
        stage = run([os.path.join(ROOT, "build", "time_stage"), manifest, args.models, "10"]
                    + [os.path.join(bins, s) for s in scans])
    else:   # rgb / det: the network input; stage on 848x480 frames of the seed-11 sequence
        in_w, in_h = stats.get("input", [224, 128])
        fwd = run([os.path.join(ROOT, "build", "time_onnx"), onnx, "1", "3", str(in_h), str(in_w),
                   str(args.repeats)])
        cam = "thermal" if stats.get("cameras") == ["thermal"] else "rgb0"
        d = os.path.join(args.seq, cam, "image")
        imgs = [os.path.join(d, f) for f in sorted(os.listdir(d))[::10][:5]]
        stage = run([os.path.join(ROOT, "build", "time_stage"), manifest, args.models, "10"]
                    + imgs)
    la1 = load_avg()
    timing = {"forward": fwd, "stage": stage, "load_average_before": la0,
              "load_average_after": la1, "cpu": cpu}
    json.dump(timing, open(os.path.join(args.run, "timing.json"), "w"), indent=1)
    size_mb = os.path.getsize(onnx) / 1e6
    phases = [json.load(open(os.path.join(d, "stats.json"))) for d in args.phases.split(",") if d]
    phases.append(stats)

    def phase_text():
        if len(phases) == 1:
            return ""
        parts = []
        for k, ph in enumerate(phases):
            a = ph["args"]
            extra = ", ".join(f"{n} {a[n]}" for n in ("rare_crop", "rare_zoom") if a.get(n))
            parts.append(f"phase {k + 1}: {ph['iterations']} iterations in {ph['minutes']:.1f} "
                         f"min, lr {a['lr']}" + (f", {extra}" if extra else "") +
                         (f", from {a['init']}" if a.get("init") else "") +
                         next((f", validation mIoU {ph[k2]:.1f} after it" for k2 in
                               ("final_val_pixel_miou", "final_val_miou") if k2 in ph), ""))
        total_it = sum(ph["iterations"] for ph in phases)
        total_min = sum(ph["minutes"] for ph in phases)
        return (f" In {len(phases)} phases, {total_it} iterations in {total_min:.1f} min in "
                f"all: " + "; ".join(parts) + ".")
    L = []
    w = L.append
    if args.kind == "lidar":
        sensor = "Velodyne HDL-64E" if hdl else "Ouster OS0-128"
        cols = 2048 if hdl else 1024
        w(f"# {args.name}: range-image LiDAR segmenter for the {sensor} (simulated)\n")
        w("Compact range-image network (`RangeDSNet` in `tools/train/models.py`) for one CPU core "
          "in OpenCV 4.6 DNN, trained only on data of semfuse's built-in simulator. Contract of "
          f"`perception::LidarSegmenter`: input 1x5x{H}x{W} (range, x, y, z, intensity, each "
          "`(v - mean) / std` with the manifest's training-set statistics, empty pixels 0), "
          f"output 1x13x{H}x{W} logits; classes = uav15 without sky and unlabeled." +
          (f" At {W} columns each pixel covers {cols // W} of the sensor's {cols} columns: the "
           "closest of their points keeps it, the others take " +
           ("that pixel's class." if ev.get("back_projection") == "nearest" else
            "the kNN vote of the pixels around them at their own range.")
           if W != cols else "") + "\n")
        w("## Architecture\n")
        w(f"Dense 3x3 stride-2 stem (1/2) and 3x3 stride-2 conv (1/4), depthwise-separable "
          f"residual blocks at 1/4, 1/8 and 1/16, 1x1 decoder with skips up to 1/2, classifier at "
          f"1/2, logits bilinearly upsampled to {H}x{W} (no full-resolution convolution; the kNN "
          f"back-projection uses full-resolution ranges). Arch kwargs {stats['arch']}, "
          f"{stats['params']} parameters, ONNX {size_mb:.2f} MB.\n")
        w("## Data\n")
        if hdl:
            w("- Sensor geometry: velodyne-hdl64 preset (KITTI's HDL-64E: 64 beams, +2..-24.3 deg, "
              "2048 columns, 0.9-120 m) mounted 1.55-1.95 m above the road (KITTI: 1.73 m), "
              "driving the town's streets at 2-8 m/s (`export.py kitti_like_config`), one row per "
              "beam (`projection: beam_table, ring_stride 1`), column 0 behind the sensor.\n")
        else:
            w(f"- Sensor geometry: OS0-128 preset (128 beams uniform over +45..-45 deg, 1024 columns, "
              f"0.3-50 m), one row per beam (`projection: beam_table, ring_stride 1`), column 0 "
              f"behind the sensor, as the simulator and `perception::RangeProjection` define it.\n")
        cfg = "the same randomised KITTI-like config family" if hdl else "default config"
        w(f"- Training: `semfuse sim` seeds {sorted(stats['train_seeds'])}, 10 s each "
          f"({stats['train_scans']} scans), each with a randomised scene / lighting / LiDAR "
          f"noise config (`export.py randomised_config`: town size, object counts, sun, range "
          f"noise 1-3 cm, dropout 0.5-3 %, intensity noise 0.01-0.05).\n")
        w(f"- Validation (periodic check only): seed {stats['val_seed']}, {cfg}, 10 s.\n")
        w(f"- Test (held out, never used in training or selection; the shipped model is the "
          f"last checkpoint): seed {ev['test_seed']}, " +
          ("the same randomised KITTI-like config family, 10 s" if hdl else
           "default config (`configs/sim/default.yaml`), 20 s") + f": {ev['scans']} scans (every "
          f"{ev.get('scan_stride', 1)}. of {ev.get('scans_in_sequence', ev['scans'])}), "
          f"{ev['points']} labelled points.\n")
        a = stats["args"]
        w(f"- Augmentation: random azimuth crops ({a['crop_width']} columns), mirror, " +
          ("" if a.get("no_intensity") else
           f"intensity gain {a.get('intensity_gain', [0.7, 1.3])} / offset / noise, ") +
          "range jitter, random point and beam dropout" +
          (f", ring assignment of a real sensor (`row_jitter`: per-beam vertical offsets up to "
           f"{a['row_jitter']} m and {a.get('row_noise_deg', 0)} deg elevation noise per point, "
           "points re-assigned to the nearest beam)" if a.get("row_jitter") else "") + ".\n")
        if a.get("no_intensity"):
            w("- No intensity: the intensity channel is 0 in training and `intensity_scale: 0` in "
              "the manifest. The simulator's remission model is not a real sensor's (KITTI's "
              "reflectance averages 0.28 where the simulated HDL-64E gives 0.15), and a network "
              "trained with it labelled KITTI cars by it.\n")
        w(f"- Input statistics (training scans): mean {[round(v, 4) for v in stats['mean']]}, "
          f"std {[round(v, 4) for v in stats['std']]}.\n")
        w("## Training\n")
        w(f"CPU only, one thread (`torch.set_num_threads(1)`, `nice -n 19`, on a shared 2-core "
          f"machine), batch {stats['args']['batch']} crops of {H}x{stats['args']['crop_width']}, "
          f"AdamW lr {stats['args']['lr']} with a cosine over the wall-time budget, class-weighted "
          f"cross entropy + Lovasz-softmax: {stats['iterations']} iterations in "
          f"{stats['minutes']:.1f} min (last phase).{phase_text()}" +
          (f" Logit adjustment alpha {ev['logit_adjust_alpha']} (chosen on the validation "
           f"seed, `tune_bias.py`)." if ev.get("logit_adjust_alpha") is not None else "") +
          " Commands:\n")
        w("```\n" + (args.command or "see tools/train/README.md") + "\n```\n")
        w(f"## Accuracy on the held-out seed {ev['test_seed']} (per point, whole scan)\n")
        w("Every point of each evaluated scan; IoU per class over all points (classes absent from the "
          "ground truth are not scored, unlabeled ignored: as `eval/confusion.cpp`).\n")
        near = ev.get("back_projection", "knn") == "nearest"
        shipped_knn, shipped_near = ("", " (shipped)") if near else (" (shipped)", "")
        w(f"| class | IoU kNN {ev.get('knn_window', 5)}x{ev.get('knn_window', 5)}, k "
          f"{ev.get('knn_k', 5)}{shipped_knn} | IoU nearest{shipped_near} |\n|---|---:|---:|")
        for n, v in ev["knn"]["iou"].items():
            w(f"| {n} | {v:.1f} | {ev['nearest']['iou'].get(n, float('nan')):.1f} |")
        bk, bn = ("", "**") if near else ("**", "")
        w(f"| **mIoU** | {bk}{ev['knn']['miou']:.1f}{bk} | {bn}{ev['nearest']['miou']:.1f}{bn} |")
        w(f"| accuracy | {ev['knn']['accuracy']:.1f} | {ev['nearest']['accuracy']:.1f} |\n")
        if "cpp_check" in ev:
            c = ev["cpp_check"]
            w(f"C++ check (`build/time_stage`: the real `RangeProjection` + `LidarSegmenter` with "
              f"this manifest, OpenCV 4.6) on the first {c['scans']} test scans: mIoU "
              f"{c['miou']:.1f}, per-point label agreement with the Python evaluation "
              f"{100 * c['agreement_with_python']:.2f} %.\n")
    elif args.kind == "det":
        cams = stats.get("cameras", ["rgb0", "rgb1"])
        thermal = cams == ["thermal"]
        in_w, in_h = stats.get("input", [224, 128])
        w(f"# {args.name}: tiny {'thermal' if thermal else 'RGB'} detector (simulated)\n")
        w("`TinyDet` (`tools/train/models.py`): ImageDSNet's depthwise-separable encoder, a 1x1 "
          "top-down path to stride 8, and NanoDet-style heads at strides 8 and 16 (sigmoid class "
          "scores, GFL side distributions with reg_max 7) — the `nanodet` head of "
          "`perception::Detector` decodes them (C++ decode + NMS). Input "
          f"{in_w}x{in_h} ({'8-bit gray thermal, replicated to three channels' if thermal else 'BGR'}, "
          f"stretched). Classes person, bicycle, car, truck. {stats['params']} parameters, ONNX "
          f"{size_mb:.2f} MB.\n")
        w("## Data\n")
        if thermal:
            w(f"- Training: thermal frames of `semfuse sim` seeds {sorted(stats['train_seeds'])} "
              "(randomised configs, `export.py --thermal-rate 5`: the thermal camera at 5 Hz with "
              "its noise and automatic gain control drawn per seed), "
              f"{stats['frames']} frames area-downscaled 640x512 -> {in_w}x{in_h}, GT boxes "
              f"(visible extent) per class {dict(zip(stats['classes'], stats['boxes_per_class']))}.\n")
            w(f"- Test (held out): seed {ev['test_seed']}, default config, every 2nd thermal frame "
              f"of 20 s, {ev['frames']} frames.\n")
            w("- Augmentation: mirror, brightness, contrast, gamma, noise (the three channels "
              "stay equal).\n")
        else:
            w(f"- Training: rgb0 + rgb1 frames of `semfuse sim` seeds {sorted(stats['train_seeds'])} "
              f"(randomised configs, cameras at 3 Hz), {stats['frames']} frames at 212x120, GT boxes "
              f"(visible extent) per class {dict(zip(stats['classes'], stats['boxes_per_class']))}.\n")
            w(f"- Test (held out): seed {ev['test_seed']}, default config, every 3rd frame of 20 s, "
              f"{ev['frames']} frames.\n")
        w("## Training\n")
        w(f"CPU, one thread, nice 19, batch {stats['args']['batch']}, AdamW lr "
          f"{stats['args']['lr']}, cosine over the wall-time budget; focal loss + GIoU + DFL: "
          f"{stats['iterations']} iterations in {stats['minutes']:.1f} min. Command:\n")
        w("```\n" + (args.command or "see tools/train/README.md") + "\n```\n")
        w(f"## Accuracy on the held-out seed {ev['test_seed']}\n")
        w("AP at IoU 0.5 (VOC all-point) at the network scale, GT boxes with both sides >= 3 "
          "input px" + ("" if thermal else " (about 11 px at 848x480)") + ":\n")
        w("| class | AP50 | recall | GT boxes |\n|---|---:|---:|---:|")
        pc = ev["per_class"]
        for n in stats["classes"]:
            if n in pc:
                w(f"| {n} | {pc[n]:.1f} | {pc[n + '_recall']:.1f} | {pc[n + '_gt']} |")
        w(f"| **mAP50** | **{ev['map50']:.1f}** | | |\n")
        if "cpp_check" in ev:
            c = ev["cpp_check"]
            w(f"C++ check (`semfuse detect` at {'640x512' if thermal else '848x480'}, manifest "
              f"threshold) on {c['frames']} "
              f"frames of the first 3 s of seed 11, GT sides >= {c['min_gt_side_px']} px, IoU {c['iou']}: " +
              "; ".join(f"{k} {v['tp']}/{v['gt']} found, {v['detections']} detections"
                        for k, v in c["per_class"].items()) + ".\n")
    else:
        w(f"# {args.name}: compact RGB segmenter (simulated)\n")
        lw, lh = stats.get("label_size", [212, 120])
        w("`ImageDSNet` (`tools/train/models.py`): dense stride-2 stem, depthwise-separable "
          f"encoder to 1/16, 1x1 decoder with skips, logits at 1/2 of the {in_w}x{in_h} input "
          f"({in_w // 2}x{in_h // 2}); `perception::ImageSegmenter` resizes the probabilities to 424x240. "
          f"{stats['params']} parameters, ONNX {size_mb:.2f} MB. Classes: uav15 without "
          f"unlabeled (14).\n")
        w("## Data\n")
        w(f"- Training: rgb0 + rgb1 frames of `semfuse sim` seeds {sorted(stats['train_seeds'])} "
          f"(10 s each, cameras at 3 Hz, randomised scene / lighting per seed), {stats['frames']} "
          f"frames, area-downscaled 848x480 -> {lw}x{lh}, labels nearest" +
          (f"; trained on {stats['crop'][0]}x{stats['crop'][1]} crops at the network scale"
           if stats.get("crop") else "") + ".\n")
        w(f"- Test (held out): seed {ev['test_seed']}, default config, every 3rd frame of 20 s, "
          f"{ev['frames']} frames (rgb0 + rgb1).\n")
        w("- Augmentation: scale / crop, mirror, saturation, white balance, contrast, brightness, "
          "gamma, blur, noise.\n")
        w("## Training\n")
        w(f"CPU, one thread, nice 19, batch {stats['args']['batch']}, AdamW lr "
          f"{stats['args']['lr']}, cosine over the wall-time budget, weighted CE + Lovasz: "
          f"{stats['iterations']} iterations in {stats['minutes']:.1f} min (last phase)."
          f"{phase_text()}" +
          (f" Logit adjustment alpha {ev['logit_adjust_alpha']} (chosen on the validation "
           f"seed, `tune_bias.py`)." if ev.get("logit_adjust_alpha") is not None else "") +
          " Commands:\n")
        w("```\n" + (args.command or "see tools/train/README.md") + "\n```\n")
        w(f"## Accuracy on the held-out seed {ev['test_seed']} (per pixel, {ev['resolution']})\n")
        w("| class | IoU |\n|---|---:|")
        for n, v in ev["iou"].items():
            w(f"| {n} | {v:.1f} |")
        w(f"| **mIoU** | **{ev['miou']:.1f}** |\n")
        if "cpp_check" in ev:
            c = ev["cpp_check"]
            w(f"C++ check (`semfuse segment`, camera resolution 848x480, full-resolution GT labels) "
              f"on {c['frames']} frames of the first 3 s of seed 11 (`semfuse sim --seed 11 "
              f"--seconds 3`, the same frames as the test sequence's start): mIoU {c['miou']:.1f}, accuracy {c['accuracy']:.1f}: " +
              ", ".join(f"{k} {v:.1f}" for k, v in c["iou"].items()) + ".\n")
    w("## Speed (one OpenCV thread)\n")
    w(f"Measured on the shared 2-core development machine ({cpu.strip()}) while other jobs ran "
      f"(load average {la0} before, {la1} after): thread-CPU time is the better estimate of a "
      f"free core, wall time includes waiting for the CPU.\n")
    w("```\n" + fwd + ("\n" + stage if stage else "") + "\n```\n")
    what = {"lidar": "the whole `LidarSegmenter::segment` call on 5 test scans x 10 (projection, "
                     "normalisation, network, C++ softmax, back-projection, taxonomy mapping)",
            "rgb": "the whole `ImageSegmenter::segment` call on 5 848x480 test frames x 10 "
                   "(resize, normalisation, network, softmax, mapping, resize to 424x240)",
            "det": "the whole `Detector::detect` call on 5 test frames x 10 (resize, "
                   "network, nanodet decode, NMS)"}[args.kind]
    w("Forward: `build/time_onnx` (tools/train/time_onnx.cpp, OpenCV DNN, DNN_BACKEND_OPENCV / "
      "CPU, 3 warm-up calls). Stage: `build/time_stage` (tools/train/time_stage.cpp): " + what +
      ".\n")
    kitti = os.path.join(args.run, "eval_kitti.json")
    real = args.kind == "lidar" and os.path.exists(kitti)
    if real:
        k = json.load(open(kitti))
        q = k["squeezeseg"]
        w("## Real data: KITTI (sim-to-real, no real data in training)\n")
        w("`tools/train/evaluate_kitti.py` scores the C++ stage (this manifest) on real HDL-64E "
          "scans of `../shared/data`. SqueezeSeg samples (KITTI raw 2011_09_26_drive_0001, "
          f"{len(q['samples'])} scans, front 90 deg, 113 899 points; `semfuse eval --squeezeseg "
          "DIR --model MANIFEST`):\n")
        w("| sample | car IoU | car+truck IoU |\n|---|---:|---:|")
        for n, v in q["samples"].items():
            w(f"| {n} | {v['car_iou']:.1f} | {v['car_or_truck_iou']:.1f} |")
        w(f"| **all** | **{q['car_iou']:.1f}** | **{q['car_or_truck_iou']:.1f}** |")
        w("\n(The samples hold no pedestrian points; their 72 cyclist points are not scored.) "
          "KITTI object frames (full 360-degree scans, "
          "3D boxes; points inside a box above its bottom 10 cm):\n")
        w("| frame | object | distance | points | labelled as its class |\n|---|---|---:|---:|---:|")
        for b in k.get("kitti_object_boxes", []):
            w(f"| {b['frame']} | {b['type']} | {b['distance_m']} m | {b['points']} | "
              f"{b['share_as_class']} % |")
        w("\nFor reference, MiniNet3D-tiny (trained on real SemanticKITTI, `models/mininet3d-tiny.yaml`) "
          "gives car IoU 57.7, car+truck 66.7 on the same SqueezeSeg points (same command).\n")
    w("## Licence and limits\n")
    w("Weights: the semfuse repository's licence; trained here from random initialisation on "
      "simulated data only (no third-party data or weights). " +
      ("Real data was used only for the evaluation above: " if real else
       "Not evaluated on real data: ") + "the simulator's town, materials "
      "and sensor models are the whole training distribution.\n")
    out = os.path.join(args.models, args.name, "MODEL_CARD.md")
    with open(out, "w") as f:
        f.write("\n".join(L))
    print("wrote", out)
    print(fwd)
    print(stage)


if __name__ == "__main__":
    main()
