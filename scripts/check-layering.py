#!/usr/bin/python3
"""Fails when a module includes a module it may not (docs/architecture.md draws these arrows).

A file belongs to module M when it lives in include/semfuse/M/ or src/semfuse/M/. Its
`#include "semfuse/X/..."` lines must name X in ALLOWED[M] (or a header listed in
ALLOWED_HEADERS[M]). Besides, no file outside the simulator's own folders and apps/ may include a
simulator header: front-ends (apps/) hand the simulated scene and perception to the runtime.

Usage: check-layering.py [--root DIR]   (exit 0: clean, 1: violations listed, 2: usage)
"""
import pathlib
import re
import sys

# The allowed arrows, written once. A module may always include its own headers.
ALLOWED = {
    "core": set(),
    "data": {"core"},
    "perception": {"core", "data"},
    "fusion": {"core", "data"},
    "map": {"core"},
    "sim": {"core", "data"},
    "io": {"core", "data"},
    "eval": {"core", "data", "io"},
    "config": {"core", "data", "io"},
    "pipeline": {"core", "data", "perception", "fusion", "map", "io", "config", "eval"},
    "viewer": {"core", "data", "fusion", "map", "io", "eval", "pipeline"},
}
# Front-ends outside src/ held to the same rule: the viewer's HTTP server (web/server) is a thin
# layer over the viewer library and must not reach into the stages.
FRONTENDS = {
    "web/": {"core", "io", "viewer"},
}
# Single headers a module may include beyond ALLOWED: the stages' own config structs.
ALLOWED_HEADERS = {
    "config": {
        "semfuse/fusion/cloud_fusion_config.hpp",
        "semfuse/fusion/image_fusion_config.hpp",
        "semfuse/map/map_config.hpp",
        "semfuse/perception/model_config.hpp",
    },
}
SIM_FOLDERS = ("src/semfuse/sim/", "include/semfuse/sim/", "tests/sim/", "benchmarks/sim/", "apps/")
INCLUDE = re.compile(r'^\s*#\s*include\s+"(semfuse/([a-z_]+)/[^"]+)"', re.M)
SOURCES = ("*.hpp", "*.cpp", "*.h", "*.cc", "*.inc")


def module_of(rel):
    parts = rel.split("/")
    if len(parts) >= 3 and parts[0] in ("include", "src") and parts[1] == "semfuse":
        return parts[2]
    for prefix in FRONTENDS:
        if rel.startswith(prefix):
            return prefix
    return None


def allowed_for(module):
    return FRONTENDS[module] if module in FRONTENDS else ALLOWED[module]


def check(root):
    errors = []
    files = []
    for top in ("include", "src", "apps", "tests", "benchmarks", "ros", "web", "tools"):
        base = root / top
        if base.is_dir():
            for pattern in SOURCES:
                files.extend(base.rglob(pattern))
    for path in sorted(set(files)):
        rel = path.relative_to(root).as_posix()
        if "/build/" in rel:
            continue
        text = path.read_text(errors="replace")
        module = module_of(rel)
        for m in INCLUDE.finditer(text):
            header, target = m.group(1), m.group(2)
            line = text.count("\n", 0, m.start()) + 1
            if target == "sim" and not rel.startswith(SIM_FOLDERS):
                errors.append(f"{rel}:{line}: includes simulator header {header} "
                              "(only the simulator's folders and apps/ may)")
                continue
            if module is None or target == module or (module not in ALLOWED and
                                                       module not in FRONTENDS):
                continue
            if target in allowed_for(module) or header in ALLOWED_HEADERS.get(module, set()):
                continue
            allowed = ', '.join(sorted(allowed_for(module))) or 'nothing of ours'
            errors.append(f"{rel}:{line}: module '{module}' may not include {header} "
                          f"(allowed: {allowed})")
    for module in ALLOWED:
        if not (root / "src" / "semfuse" / module).is_dir() and not (
                root / "include" / "semfuse" / module).is_dir():
            errors.append(f"module '{module}' of the layering has no folder")
    return errors


def main(argv):
    root = pathlib.Path(__file__).resolve().parent.parent
    if len(argv) == 3 and argv[1] == "--root":
        root = pathlib.Path(argv[2])
    elif len(argv) != 1:
        print(__doc__.strip().splitlines()[-1], file=sys.stderr)
        return 2
    errors = check(root)
    for e in errors:
        print(f"layering: {e}", file=sys.stderr)
    if errors:
        print(f"layering: {len(errors)} violation(s)", file=sys.stderr)
        return 1
    print(f"layering: {len(ALLOWED)} modules, every include follows the allowed arrows")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
