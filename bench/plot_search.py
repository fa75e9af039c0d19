#!/usr/bin/env python3
"""SVG plot of posegraft-bench-search results: time per query against database size.

Usage: python3 bench/plot_search.py results.jsonl [more.jsonl ...] -o docs/search_time.svg

Input: the JSON lines printed by `posegraft-bench-search --json` (one object per
method per run; runs at different --poses may be concatenated). For every method,
a solid line joins the median and a dashed line the p99 microseconds per query at
each database size. Both axes are logarithmic. Only the Python standard library.
"""
import argparse
import json
import math
import sys

COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#17becf",
           "#bcbd22", "#000000", "#aec7e8", "#ff9896", "#98df8a", "#c5b0d5"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("inputs", nargs="+")
    ap.add_argument("-o", "--output", required=True)
    ap.add_argument("--title", default="Eq. 1 search: time per query (thread CPU time) vs database size")
    ap.add_argument("--methods", default="", help="comma-separated methods to plot (default: all)")
    args = ap.parse_args()

    series = {}  # method -> {poses: (median, p99)}
    for path in args.inputs:
        with open(path) as f:
            for line in f:
                line = line.strip()
                if not line.startswith("{"):
                    continue
                r = json.loads(line)
                if args.methods and r["method"] not in args.methods.split(","):
                    continue
                series.setdefault(r["method"], {})[int(r["poses"])] = (float(r["median_us"]), float(r["p99_us"]))
    if not series:
        sys.exit("no JSON lines found")

    xs = sorted({p for s in series.values() for p in s})
    ys = [v for s in series.values() for m in s.values() for v in m if v > 0]
    x0, x1 = math.log10(min(xs)) - 0.1, math.log10(max(xs)) + 0.1
    y0, y1 = math.floor(math.log10(min(ys))), math.ceil(math.log10(max(ys)))
    W, H, L, R, T, B = 900, 560, 80, 220, 50, 60
    pw, ph = W - L - R, H - T - B

    def px(p):
        return L + (math.log10(p) - x0) / (x1 - x0) * pw

    def py(us):
        return T + (y1 - math.log10(max(us, 10 ** y0))) / (y1 - y0) * ph

    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif" font-size="12">',
           f'<rect width="{W}" height="{H}" fill="white"/>',
           f'<text x="{L}" y="25" font-size="15">{args.title}</text>']
    for e in range(int(y0), int(y1) + 1):  # horizontal grid, one line per decade
        y = py(10 ** e)
        out.append(f'<line x1="{L}" y1="{y:.1f}" x2="{L + pw}" y2="{y:.1f}" stroke="#ddd"/>')
        label = f"{10 ** e:g} µs" if e < 3 else f"{10 ** (e - 3):g} ms"
        out.append(f'<text x="{L - 8}" y="{y + 4:.1f}" text-anchor="end">{label}</text>')
    for p in xs:
        x = px(p)
        out.append(f'<line x1="{x:.1f}" y1="{T}" x2="{x:.1f}" y2="{T + ph}" stroke="#eee"/>')
        out.append(f'<text x="{x:.1f}" y="{T + ph + 18}" text-anchor="middle">{p:,}</text>')
    out.append(f'<rect x="{L}" y="{T}" width="{pw}" height="{ph}" fill="none" stroke="#333"/>')
    out.append(f'<text x="{L + pw / 2}" y="{H - 15}" text-anchor="middle">database size (poses)</text>')
    out.append(f'<text x="20" y="{T + ph / 2}" transform="rotate(-90 20 {T + ph / 2})" text-anchor="middle">time per query</text>')
    for i, (method, pts) in enumerate(sorted(series.items())):
        c = COLOURS[i % len(COLOURS)]
        keys = sorted(pts)
        med = " ".join(f"{px(p):.1f},{py(pts[p][0]):.1f}" for p in keys)
        p99 = " ".join(f"{px(p):.1f},{py(pts[p][1]):.1f}" for p in keys)
        out.append(f'<polyline points="{med}" fill="none" stroke="{c}" stroke-width="2"/>')
        out.append(f'<polyline points="{p99}" fill="none" stroke="{c}" stroke-width="1" stroke-dasharray="5,4"/>')
        for p in keys:
            out.append(f'<circle cx="{px(p):.1f}" cy="{py(pts[p][0]):.1f}" r="3" fill="{c}"/>')
        ly = T + 10 + 18 * i
        out.append(f'<line x1="{L + pw + 15}" y1="{ly}" x2="{L + pw + 40}" y2="{ly}" stroke="{c}" stroke-width="2"/>')
        out.append(f'<text x="{L + pw + 46}" y="{ly + 4}">{method}</text>')
    ly = T + 10 + 18 * len(series) + 10
    out.append(f'<text x="{L + pw + 15}" y="{ly}" fill="#555">solid: median, dashed: p99</text>')
    out.append("</svg>")
    with open(args.output, "w") as f:
        f.write("\n".join(out) + "\n")


if __name__ == "__main__":
    main()
