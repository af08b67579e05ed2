#!/usr/bin/env python3
"""Fields of configs/default.yaml set wrong in turn, through the command (faults_config_fields).

Usage: config_fields.py SEMFUSE DEFAULT_YAML WORK_DIR [--all]

For the top-level fields and the first two fields of every section (every field with --all; the
unit test PipelineConfig.EveryFieldOfTheDefaultYamlSetWrong... walks them all in-process, which
is 200 times faster than starting the command for each) writes a config that changes only that
key, to values of the wrong type and, where the field has a range or a set of values, out of it;
runs `semfuse run --config FILE --data EMPTY --out OUT` and expects exit 2 with one error line
that names the file and the key, never an abort. An empty data folder makes a config that is
wrongly accepted fail later with another exit code (1), so a silent acceptance cannot pass.
Path fields get wrong types only: the files they name are opened (and a missing one named) where
they are used.
"""
import os
import subprocess
import sys

import yaml

# Values out of range or set for the fields that have one (the rest: only the wrong type).
OUT_OF_RANGE = {int: [-1000000, 10**12], float: [-1e9, 1e300]}
PATHS = {"taxonomy", "sim_perception", "models_root", "lidar_segmenter", "image_segmenter",
         "rgb_detector", "thermal_detector"}
# Numbers where any value is a valid choice (none at present).
ANY_NUMBER = set()


def leaves(node, prefix=()):
    if isinstance(node, dict):
        for k, v in node.items():
            yield from leaves(v, prefix + (k,))
    else:
        yield prefix, node


def wrong_values(path, value):
    name = path[-1]
    if isinstance(value, bool):
        return [("type", "maybe")]
    if isinstance(value, (int, float)):
        out = [("type", "abc"), ("type", [1, 2])]
        if name not in ANY_NUMBER:
            out += [("range", v) for v in OUT_OF_RANGE[type(value)]]
        return out
    if isinstance(value, str):
        out = [("type", [1, 2]), ("type", {"a": 1})]
        if name not in PATHS:
            out.append(("value", "nonsense"))
        return out
    if isinstance(value, list):
        return [("type", 7), ("type", {"a": 1})]
    return []


def nested(path, value):
    doc = value
    for k in reversed(path):
        doc = {k: doc}
    return doc


def main():
    semfuse, default_yaml, work = sys.argv[1:4]
    os.makedirs(os.path.join(work, "empty"), exist_ok=True)
    with open(default_yaml) as f:
        default = yaml.safe_load(f)
    failures, runs = [], 0
    per_section = {}
    for path, value in leaves(default):
        per_section[path[0]] = per_section.get(path[0], 0) + 1
        if "--all" not in sys.argv and len(path) > 1 and per_section[path[0]] > 2:
            continue
        for kind, bad in wrong_values(path, value):
            runs += 1
            key = ".".join(path)
            cfg = os.path.join(work, f"bad-{runs:03d}.yaml")
            with open(cfg, "w") as f:
                yaml.safe_dump(nested(path, bad), f)
            p = subprocess.run([semfuse, "run", "--config", cfg, "--data", os.path.join(work, "empty"),
                                "--out", os.path.join(work, f"out-{runs:03d}")],
                               capture_output=True, text=True, timeout=60)
            errors = [l for l in p.stderr.splitlines() if "] [info] " not in l]
            what = f"{key} = {bad!r} ({kind})"
            if p.returncode != 2:
                failures.append(f"{what}: exit {p.returncode}, expected 2: {' | '.join(errors)[:300]}")
            elif len(errors) != 1 or not errors[0].startswith("semfuse: error: "):
                failures.append(f"{what}: not one error line: {errors}")
            elif os.path.basename(cfg) not in errors[0] or path[-1] not in errors[0]:
                failures.append(f"{what}: the file or key is not named: {errors[0]}")
    print(f"{runs} wrong configs, {len(failures)} not refused as they should be")
    for f in failures:
        print("  " + f)
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
