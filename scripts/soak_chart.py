#!/usr/bin/env python3
"""Chart and figures of a soak run (scripts/soak.sh, docs/soak.md).

Usage: soak_chart.py SOAK.csv OUT.svg

Reads the RunMonitor CSV (one row per interval: latency p50/p99, scan rate, drops, RSS, CPU,
load), writes a self-contained SVG (no plotting library needed) with three panels: resident
memory, scan-to-cloud latency, scan rate and drops; and prints the figures: RSS after warm-up
(the first twelfth of the run, 5 min of an hour) and at the end, its slope after warm-up, the
latency p50 / p99 of the first and the last sixth (10 min of an hour), drops, CPU and load.
"""
import csv
import math
import statistics
import sys

W, H_PANEL, M_LEFT, M_RIGHT, M_TOP, GAP = 760, 170, 70, 20, 40, 60


def load(path):
    with open(path, newline="") as f:
        # An empty field (a CSV rebuilt from the log, which lacks frames, max latency and load)
        # is NaN and left out of the figures that need it.
        rows = [{k: float(v) if v != "" else math.nan for k, v in r.items()}
                for r in csv.DictReader(f)]
    if not rows:
        sys.exit(f"{path}: no rows (the run wrote none)")
    return rows


def nice_max(v):
    if v <= 0:
        return 1.0
    for m in (1, 2, 2.5, 5, 10):
        scale = 10 ** len(str(int(v))) / 10
        if v <= m * scale:
            return m * scale
    return v


def panel(y0, title, unit, series, t_max, y_max, lo=0.0):
    """SVG of one panel: series = [(label, colour, [(t, v), ...])]."""
    w = W - M_LEFT - M_RIGHT
    sx = lambda t: M_LEFT + w * t / t_max  # noqa: E731
    sy = lambda v: y0 + H_PANEL * (1 - (v - lo) / (y_max - lo))  # noqa: E731
    out = [f'<text x="{M_LEFT}" y="{y0 - 8}" font-weight="bold">{title}</text>',
           f'<rect x="{M_LEFT}" y="{y0}" width="{w}" height="{H_PANEL}" fill="none" stroke="#888"/>']
    for i in range(5):
        v = lo + (y_max - lo) * i / 4
        out.append(f'<line x1="{M_LEFT}" x2="{M_LEFT + w}" y1="{sy(v):.1f}" y2="{sy(v):.1f}" '
                   'stroke="#ddd"/>')
        out.append(f'<text x="{M_LEFT - 6}" y="{sy(v) + 4:.1f}" text-anchor="end">{v:g}</text>')
    out.append(f'<text x="14" y="{y0 + H_PANEL / 2}" transform="rotate(-90 14 {y0 + H_PANEL / 2})" '
               f'text-anchor="middle">{unit}</text>')
    for k, (label, colour, pts) in enumerate(series):
        path = " ".join(f"{sx(t):.1f},{sy(min(v, y_max)):.1f}" for t, v in pts)
        out.append(f'<polyline points="{path}" fill="none" stroke="{colour}" stroke-width="1.6"/>')
        out.append(f'<text x="{M_LEFT + w - 8}" y="{y0 + 16 + 15 * k}" text-anchor="end" '
                   f'fill="{colour}">{label}</text>')
    return out


def svg(rows):
    t = [r["wall_s"] / 60 for r in rows]
    t_max = max(t[-1], 1e-6)
    col = lambda k: [r[k] for r in rows]  # noqa: E731
    pts = lambda k: list(zip(t, col(k)))  # noqa: E731
    rss, p99 = col("rss_mib"), col("latency_p99_ms")
    rate_drops = max(max(col("scan_rate_hz")), max(r["drops"] / max(r["wall_s"], 1) for r in rows))
    body = []
    y = M_TOP
    body += panel(y, "Resident memory (VmRSS)", "MiB", [("RSS", "#1f77b4", pts("rss_mib"))],
                  t_max, nice_max(max(rss) * 1.1))
    y += H_PANEL + GAP
    body += panel(y, "Scan-to-cloud latency per interval", "ms",
                  [("p50", "#2ca02c", pts("latency_p50_ms")), ("p99", "#d62728", pts("latency_p99_ms"))],
                  t_max, nice_max(max(p99) * 1.1))
    y += H_PANEL + GAP
    prev = [0.0] + [r["wall_s"] for r in rows[:-1]]
    drop_rate = [(ti, r["drops"] / max(r["wall_s"] - p, 1e-9)) for ti, r, p in zip(t, rows, prev)]
    body += panel(y, "Scan rate and drops", "1/s",
                  [("scans/s", "#1f77b4", pts("scan_rate_hz")), ("drops/s (all stages)", "#ff7f0e", drop_rate)],
                  t_max, nice_max(rate_drops * 1.1))
    y += H_PANEL
    w = W - M_LEFT - M_RIGHT
    for i in range(6):
        x = M_LEFT + w * i / 5
        body.append(f'<text x="{x:.1f}" y="{y + 18}" text-anchor="middle">{t_max * i / 5:.3g}</text>')
    body.append(f'<text x="{M_LEFT + w / 2}" y="{y + 38}" text-anchor="middle">wall time (min)</text>')
    height = y + 50
    head = (f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{height}" '
            f'font-family="sans-serif" font-size="12"><rect width="{W}" height="{height}" fill="white"/>')
    return "\n".join([head] + body + ["</svg>\n"])


def slope_per_hour(pts):
    if len(pts) < 2:
        return 0.0
    mt = statistics.fmean(p[0] for p in pts)
    mv = statistics.fmean(p[1] for p in pts)
    den = sum((p[0] - mt) ** 2 for p in pts)
    return 3600 * sum((p[0] - mt) * (p[1] - mv) for p in pts) / den if den > 0 else 0.0


def figures(rows):
    end = rows[-1]["wall_s"]
    warm = [r for r in rows if r["wall_s"] >= end / 12] or rows
    first = [r for r in rows if r["wall_s"] <= end / 6] or rows[:1]
    last = [r for r in rows if r["wall_s"] > end - end / 6] or rows[-1:]
    med = lambda rs, k: statistics.median(r[k] for r in rs)  # noqa: E731
    after = [r["rss_mib"] for r in warm]
    loads = [r["load1"] for r in rows if not math.isnan(r["load1"])]
    lines = [
        f"rows: {len(rows)} over {end:.0f} s of wall time, {rows[-1]['data_s']:.0f} s of data",
        f"RSS after warm-up ({warm[0]['wall_s']:.0f} s): {warm[0]['rss_mib']:.1f} MiB; at the end: "
        f"{rows[-1]['rss_mib']:.1f} MiB; after warm-up min {min(after):.1f} max {max(after):.1f} MiB, "
        f"slope {slope_per_hour([(r['wall_s'], r['rss_mib']) for r in warm]):+.1f} MiB/h",
        f"latency first {end / 6:.0f} s: p50 {med(first, 'latency_p50_ms'):.0f} ms, "
        f"p99 {med(first, 'latency_p99_ms'):.0f} ms; last {end / 6:.0f} s: p50 "
        f"{med(last, 'latency_p50_ms'):.0f} ms, p99 {med(last, 'latency_p99_ms'):.0f} ms "
        "(medians of the intervals' p50 / p99)",
        f"scans: {sum(r['scans'] for r in rows):.0f} delivered, {statistics.fmean(r['scan_rate_hz'] for r in rows):.2f} /s; "
        f"drops (all stages): {rows[-1]['drops_total']:.0f}",
        f"process CPU {statistics.fmean(r['cpu_percent'] for r in rows):.0f} % (100 = one core); "
        + (f"machine load (1 min) mean {statistics.fmean(loads):.2f}, max {max(loads):.2f}"
           + (f" ({len(loads)} of {len(rows)} rows)" if len(loads) < len(rows) else "")
           if loads else "machine load not recorded"),
    ]
    return "\n".join(lines)


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    rows = load(sys.argv[1])
    with open(sys.argv[2], "w") as f:
        f.write(svg(rows))
    print(figures(rows))


if __name__ == "__main__":
    main()
