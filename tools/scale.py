#!/usr/bin/env python3
"""Scale of load, plan and solve in the number of links: generated chains and binary trees of
1 to 10,000 links, each command in its own process (wall time and peak resident memory from
wait4), written as a table (docs/bench/scale.md) and a plot (docs/bench/scale.svg).

    cargo build --release -p fgdyn-cli
    python3 tools/scale.py [--fgdyn target/release/fgdyn] [--max 10000] [--out docs/bench]

Per model and size:
  load   `fgdyn info MODEL` (read and check the URDF);
  plan   `fgdyn plan MODEL --problem forward --ordering ORD` (load + graph + symbolic
         elimination, for aba, md and colamd);
  solve  `fgdyn forward MODEL --q .. --tau .. --ordering ORD` (load + plan + one solve).
Linear scale shows as a flat line of time and memory per link. Not a test (minutes to run).
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time

INERTIAL = (
    '<inertial><origin xyz="0.05 0.01 0.02"/><mass value="1"/>'
    '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.015"/></inertial>'
)


def urdf(n, tree):
    """A chain (link k's parent is k-1) or a binary tree (parent (k-1)//2) of n links."""
    out = ['<?xml version="1.0"?>', f'<robot name="{"tree" if tree else "chain"}{n}">']
    out.append('<link name="l0"/>')
    for k in range(1, n + 1):
        parent = (k - 1) // 2 if tree else k - 1
        axis = ["1 0 0", "0 1 0", "0 0 1"][k % 3]
        out.append(
            f'<joint name="j{k}" type="revolute"><parent link="l{parent}"/>'
            f'<child link="l{k}"/><origin xyz="0 0.01 0.1"/><axis xyz="{axis}"/>'
            '<limit lower="-3" upper="3" effort="10" velocity="10"/></joint>'
        )
        out.append(f'<link name="l{k}">{INERTIAL}</link>')
    out.append("</robot>")
    return "\n".join(out) + "\n"


def run(cmd):
    """(seconds, peak RSS in MB, exit code) of one process."""
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(p.pid, 0)
    dt = time.perf_counter() - t0
    err = p.stderr.read().decode(errors="replace").strip()
    code = os.waitstatus_to_exitcode(status)
    if code != 0:
        print(f"  exit {code}: {' '.join(cmd[:3])}: {err[:200]}", file=sys.stderr)
    return dt, usage.ru_maxrss / 1024.0, code


def svg_plot(rows, sizes):
    """Log-log plot of time per link (left) and memory per link (right)."""
    W, H, M = 980, 420, 60
    panels = [("seconds per link", 3), ("MB per link", 4)]
    series = sorted({(r[0], r[1]) for r in rows})
    colours = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#17becf", "#7f7f7f"]
    import math

    s = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="DejaVu Sans,Arial" font-size="11">']
    s.append(f'<rect width="{W}" height="{H}" fill="white"/>')
    s.append(f'<text x="{W/2}" y="20" text-anchor="middle" font-size="14">Load + plan + solve per link, generated chains and binary trees (fgdyn forward)</text>')
    pw = (W - 3 * M) / 2
    for pi, (title, col) in enumerate(panels):
        x0 = M + pi * (pw + M)
        y0, y1 = 40, H - 50
        vals = [r[col] / r[2] for r in rows if r[col] > 0]
        lo, hi = math.log10(min(vals)), math.log10(max(vals))
        lo, hi = math.floor(lo), math.ceil(hi) if hi > lo else lo + 1
        xs = [math.log10(n) for n in sizes]
        xl, xh = min(xs), max(xs) if max(xs) > min(xs) else min(xs) + 1

        def X(n):
            return x0 + (math.log10(n) - xl) / (xh - xl) * pw

        def Y(v):
            return y1 - (math.log10(v) - lo) / (hi - lo) * (y1 - y0)

        s.append(f'<rect x="{x0}" y="{y0}" width="{pw}" height="{y1-y0}" fill="none" stroke="#999"/>')
        for e in range(lo, hi + 1):
            y = Y(10.0**e)
            s.append(f'<line x1="{x0}" x2="{x0+pw}" y1="{y:.1f}" y2="{y:.1f}" stroke="#eee"/>')
            s.append(f'<text x="{x0-4}" y="{y+4:.1f}" text-anchor="end">1e{e}</text>')
        for n in sizes:
            s.append(f'<text x="{X(n):.1f}" y="{y1+14}" text-anchor="middle">{n}</text>')
        s.append(f'<text x="{x0+pw/2}" y="{y1+32}" text-anchor="middle">links (log)</text>')
        s.append(f'<text x="{x0+pw/2}" y="{y0-6}" text-anchor="middle">{title} (log)</text>')
        for si, key in enumerate(series):
            pts = [(r[2], r[col] / r[2]) for r in rows if (r[0], r[1]) == key and r[col] > 0]
            c = colours[si % len(colours)]
            path = " ".join(f"{X(n):.1f},{Y(v):.1f}" for n, v in pts)
            s.append(f'<polyline points="{path}" fill="none" stroke="{c}" stroke-width="1.8"/>')
            for n, v in pts:
                s.append(f'<circle cx="{X(n):.1f}" cy="{Y(v):.1f}" r="2.5" fill="{c}"/>')
            if pi == 1:
                s.append(f'<text x="{x0+pw-150}" y="{y0+16+14*si}" fill="{c}">{key[0]} {key[1]}</text>')
    s.append("</svg>")
    return "\n".join(s) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fgdyn", default="target/release/fgdyn")
    ap.add_argument("--max", type=int, default=10000)
    ap.add_argument("--out", default="docs/bench")
    ap.add_argument("--orderings", default="aba,md,colamd")
    a = ap.parse_args()
    sizes = [n for n in [1, 10, 100, 300, 1000, 3000, 10000] if n <= a.max]
    orderings = a.orderings.split(",")
    rows = []  # (model, ordering, links, seconds, MB)
    loads = []
    with tempfile.TemporaryDirectory() as tmp:
        for tree in (False, True):
            kind = "tree" if tree else "chain"
            for n in sizes:
                f = os.path.join(tmp, f"{kind}{n}.urdf")
                with open(f, "w") as fh:
                    fh.write(urdf(n, tree))
                t, m, _ = run([a.fgdyn, "info", f])
                loads.append((kind, n, t, m))
                q = ",".join("0.1" for _ in range(n))
                for o in orderings:
                    t, m, code = run([a.fgdyn, "forward", f, "--q", q, "--qd", q, "--tau", q, "--ordering", o])
                    rows.append((kind, o, n, t if code == 0 else -1, m))
                    print(f"{kind} {n:6} {o:7} {t:8.3f} s {m:9.1f} MB", flush=True)
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "scale.md"), "w") as fh:
        fh.write("# Scale in the number of links\n\n")
        fh.write("Generated by `python3 tools/scale.py` (each command its own process; wall time and peak RSS).\n")
        fh.write("`forward`: load + graph + plan + one solve (`fgdyn forward --ordering O`); `info`: load only.\n\n")
        fh.write("| model | links | info s | info MB | " + " | ".join(f"{o} s | {o} MB" for o in orderings) + " |\n")
        fh.write("|---|---:|---:|---:|" + "---:|---:|" * len(orderings) + "\n")
        for kind, n, t, m in loads:
            cells = []
            for o in orderings:
                r = [x for x in rows if x[0] == kind and x[1] == o and x[2] == n][0]
                cells.append(f"{r[3]:.3f} | {r[4]:.1f}" if r[3] >= 0 else f"failed | {r[4]:.1f}")
            fh.write(f"| {kind} | {n} | {t:.3f} | {m:.1f} | " + " | ".join(cells) + " |\n")
    with open(os.path.join(a.out, "scale.svg"), "w") as fh:
        fh.write(svg_plot([r for r in rows if r[3] >= 0], sizes))


if __name__ == "__main__":
    main()
