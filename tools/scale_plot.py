#!/usr/bin/env python3
"""The plot of docs/bench/scale.json (written by tools/scale.py): seconds and MB of peak RSS per
link against links, log-log, for each command on chains and trees. Linear in links = flat.

    python3 tools/scale_plot.py [docs/bench]     # writes docs/bench/scale.svg
"""

import json
import math
import os
import sys

SERIES = [
    ("info", "info"),
    ("plan forward/aba", "plan forward/aba"),
    ("solve forward/aba", "solve forward/aba"),
    ("solve forward/md", "solve forward/md"),
    ("solve inverse/rnea", "solve inverse/rnea"),
]
COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e"]


def plot(rows):
    W, H, M = 1000, 460, 64
    panels = [("seconds per link", 0), ("peak RSS MB per link", 1)]
    s = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="DejaVu Sans,Arial" font-size="11">']
    s.append(f'<rect width="{W}" height="{H}" fill="white"/>')
    s.append(
        f'<text x="{W/2}" y="20" text-anchor="middle" font-size="14">fgdyn commands per link: '
        "chains (solid) and binary trees (dashed), one process each (flat = linear in links)</text>"
    )
    sizes = sorted({r["links"] for r in rows})
    pw = (W - 3 * M) / 2
    for pi, (title, col) in enumerate(panels):
        x0 = M + pi * (pw + M)
        y0, y1 = 44, H - 90
        vals = [r[k][col] / r["links"] for r in rows for _, k in SERIES if r.get(k) and r[k][col] > 0]
        lo, hi = math.floor(math.log10(min(vals))), math.ceil(math.log10(max(vals)))
        hi = hi if hi > lo else lo + 1
        xl, xh = math.log10(sizes[0]), math.log10(sizes[-1])
        xh = xh if xh > xl else xl + 1
        X = lambda n: x0 + (math.log10(n) - xl) / (xh - xl) * pw
        Y = lambda v: y1 - (math.log10(v) - lo) / (hi - lo) * (y1 - y0)
        s.append(f'<rect x="{x0}" y="{y0}" width="{pw}" height="{y1-y0}" fill="none" stroke="#999"/>')
        for e in range(lo, hi + 1):
            y = Y(10.0**e)
            s.append(f'<line x1="{x0}" x2="{x0+pw}" y1="{y:.1f}" y2="{y:.1f}" stroke="#eee"/>')
            s.append(f'<text x="{x0-4}" y="{y+4:.1f}" text-anchor="end">1e{e}</text>')
        for n in sizes:
            s.append(f'<text x="{X(n):.1f}" y="{y1+14}" text-anchor="middle">{n}</text>')
        s.append(f'<text x="{x0+pw/2}" y="{y1+30}" text-anchor="middle">links (log)</text>')
        s.append(f'<text x="{x0+pw/2}" y="{y0-6}" text-anchor="middle">{title} (log)</text>')
        for si, (label, key) in enumerate(SERIES):
            c = COLOURS[si % len(COLOURS)]
            for model, dash in (("chain", ""), ("tree", ' stroke-dasharray="5,3"')):
                pts = [(r["links"], r[key][col] / r["links"]) for r in rows if r["model"] == model and r.get(key) and r[key][col] > 0]
                path = " ".join(f"{X(n):.1f},{Y(v):.1f}" for n, v in pts)
                s.append(f'<polyline points="{path}" fill="none" stroke="{c}" stroke-width="1.8"{dash}/>')
                for n, v in pts:
                    s.append(f'<circle cx="{X(n):.1f}" cy="{Y(v):.1f}" r="2.5" fill="{c}"/>')
    for si, (label, _) in enumerate(SERIES):
        x = M + si * 180
        c = COLOURS[si % len(COLOURS)]
        s.append(f'<line x1="{x}" x2="{x+24}" y1="{H-26}" y2="{H-26}" stroke="{c}" stroke-width="2"/>')
        s.append(f'<text x="{x+30}" y="{H-22}">{label}</text>')
    s.append("</svg>")
    return "\n".join(s) + "\n"


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else "docs/bench"
    with open(os.path.join(out, "scale.json")) as fh:
        data = json.load(fh)
    with open(os.path.join(out, "scale.svg"), "w") as fh:
        fh.write(plot(data["rows"]))


if __name__ == "__main__":
    main()
