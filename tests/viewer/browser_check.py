#!/usr/bin/python3
"""Helpers of browser_test.sh.

  browser_check.py wait URL MAP_FILE TIMEOUT_S     until the served run has finished
  browser_check.py check URL DOM MAP_INFO PNG      the page's drawn state against the map
"""
import html
import json
import os
import re
import sys
import time
import urllib.request


def summary(url):
    with urllib.request.urlopen(url + "api/summary", timeout=10) as r:
        return json.load(r)


def wait(url, map_file, timeout_s):
    deadline = time.time() + float(timeout_s)
    last = None
    while time.time() < deadline:
        try:
            last = summary(url)
            if last["finished"] and os.path.exists(map_file):
                return 0
        except OSError:
            pass  # not listening yet
        time.sleep(0.5)
    print(f"the served run did not finish within {timeout_s} s (last summary: {last})")
    return 1


def map_info_counts(path):
    """Class -> voxels from the `classes (arg-max per voxel)` table of `semfuse map info`."""
    counts = {}
    for line in open(path):
        m = re.match(r"^\s+\d+\s+(\S+)\s+(\d+)\s+[\d.]+ %$", line)
        if m:
            counts[m.group(1)] = int(m.group(2))
    if not counts:
        raise SystemExit(f"{path}: no class table")
    return counts


def page_state(dom_path):
    dom = open(dom_path, encoding="utf-8", errors="replace").read()
    m = re.search(r'<pre id="semfuse-state"[^>]*>(.*?)</pre>', dom, re.S)
    if not m:
        raise SystemExit(f"{dom_path}: no #semfuse-state element (did the page load?)")
    return json.loads(html.unescape(m.group(1)))


def screenshot_figures(png):
    import cv2
    import numpy as np
    img = cv2.imread(png)
    if img is None:
        raise SystemExit(f"{png}: not written or not an image")
    h, w = img.shape[:2]
    top = 30  # below the header bar
    map_pane = img[top:, : int(0.58 * w)]
    background = np.array([0x18, 0x18, 0x18])
    drawn = float((np.abs(map_pane.astype(int) - background).sum(axis=2) > 30).mean())
    overlay = img[top : top + int(0.3 * h), int(0.62 * w) :]
    return {"size": [w, h], "map_std": float(map_pane.std()), "map_drawn_fraction": drawn,
            "overlay_std": float(overlay.std())}


def check(url, dom_path, map_info_path, png):
    errors = []
    state = page_state(dom_path)
    expected = map_info_counts(map_info_path)
    served = summary(url)
    served_counts = dict(zip((c["name"] for c in served["classes"]), served["map"]["counts_by_class"]))
    drawn = state["voxelCountsByClass"]
    for name, n in expected.items():
        if drawn.get(name) != n:
            errors.append(f"class {name}: page draws {drawn.get(name)} voxels, the map file has {n}")
        if served_counts.get(name) != n:
            errors.append(f"class {name}: server has {served_counts.get(name)}, the map file {n}")
    if sum(expected.values()) == 0:
        errors.append("the map is empty")
    loaded = [v for v in state["imagesLoaded"].values() if v.get("width", 0) > 0]
    if not loaded:
        errors.append(f"no overlay image loaded: {state['imagesLoaded']}")
    if state["stages"] == 0:
        errors.append("no stage figures shown")
    shot = screenshot_figures(png)
    if shot["map_drawn_fraction"] < 0.02 or shot["map_std"] < 8:
        errors.append(f"the map pane of the screenshot looks blank: {shot}")
    if shot["overlay_std"] < 8:
        errors.append(f"the overlay area of the screenshot looks blank: {shot}")
    print(f"page: {state['voxels']} voxels drawn ({sum(expected.values())} in the map file), "
          f"{len(loaded)} overlay(s) loaded, {state['stages']} stages, {state['people']} people; "
          f"screenshot {shot}")
    for e in errors:
        print("FAIL:", e)
    return 1 if errors else 0


def main(argv):
    if len(argv) == 5 and argv[1] == "wait":
        return wait(argv[2], argv[3], argv[4])
    if len(argv) == 6 and argv[1] == "check":
        return check(*argv[2:])
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv))
