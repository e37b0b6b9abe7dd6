#!/usr/bin/env python3
"""Scale of load, plan and solve in the number of links: generated chains and binary trees of
1 to 10,000 links, written as a table (docs/bench/scale.md), the raw numbers
(docs/bench/scale.json) and a plot (docs/bench/scale.svg, by tools/scale_plot.py).

    cargo build --release -p fgdyn-cli
    cargo build --release -p fgdyn-dynamics --example scale_phases
    python3 tools/scale.py [--max 10000] [--out docs/bench]

Two kinds of numbers per model and size:
  processes  each command in its own process, CPU time (user + system) and peak resident memory (/usr/bin/time):
             `fgdyn info`, `fgdyn plan --problem P --ordering O` (load + graph + plan) and
             `fgdyn forward|inverse --ordering O` (load + graph + plan + one solve + print),
             for forward/aba, forward/md and inverse/rnea;
  phases     the same work split in one process (target/release/examples/scale_phases):
             model loading, graph, plan and one solve (median of 5), wall time (noisy on a
             loaded machine: the process table's CPU times are the steady ones), each with
             the peak RSS it adds.
And the streaming check: `fgdyn solve` on 10^3, 10^4 and 10^5 PUMA 560 case lines, peak RSS;
and `fgdyn explain` (the HTML report of every ordering) of chains of 10 to 300 links and of Talos
(tests/reference/models/talos_reduced.urdf), forward and inverse dynamics: CPU seconds, peak RSS
and the report's bytes.
Linear scale shows as a flat line of time and memory per link. Not a test (minutes to run).
"""

import argparse
import json
import os
import random
import subprocess
import sys
import tempfile
import time

INERTIAL = (
    '<inertial><origin xyz="0.05 0.01 0.02"/><mass value="1"/>'
    '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.015"/></inertial>'
)
SPECS = [("forward", "aba"), ("forward", "md"), ("inverse", "rnea")]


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


def run_measured(cmd, stdin=None, discard=True):
    """(CPU seconds, peak RSS MB, exit code, stdout) of one process, from `/usr/bin/time`: user +
    system time (the machine is shared: wall time measures the other jobs) and the command's
    own peak RSS (wait4 on a child forked from Python counts Python's pages from before the
    exec)."""
    with tempfile.NamedTemporaryFile(mode="r", suffix=".rss") as rss:
        t0 = time.perf_counter()
        p = subprocess.run(
            ["/usr/bin/time", "-f", "%U %S %M", "-o", rss.name, *cmd],
            stdin=subprocess.DEVNULL if stdin is None else open(stdin, "rb"),
            stdout=subprocess.DEVNULL if discard else subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        wall = time.perf_counter() - t0
        text = rss.read().strip().splitlines()
        try:
            user, system, kb = (float(x) for x in text[-1].split())
            dt = user + system
        except (IndexError, ValueError):
            dt, kb = wall, float("nan")
    if p.returncode != 0:
        print(f"  exit {p.returncode}: {' '.join(cmd[:3])}: {p.stderr.decode(errors='replace')[:200]}", file=sys.stderr)
    return dt, kb / 1024.0, p.returncode, (p.stdout or b"")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fgdyn", default="target/release/fgdyn")
    ap.add_argument("--phases", default="target/release/examples/scale_phases")
    ap.add_argument("--max", type=int, default=10000)
    ap.add_argument("--out", default="docs/bench")
    ap.add_argument("--stream", type=int, default=100000, help="most solve lines of the streaming check")
    ap.add_argument("--explain-max", type=int, default=300, help="most links of the explain check")
    ap.add_argument("--explain-only", action="store_true",
                    help="rerun the explain check alone; the other rows are kept from OUT/scale.json")
    a = ap.parse_args()
    if a.explain_only:
        with open(os.path.join(a.out, "scale.json")) as fh:
            old = json.load(fh)
        with tempfile.TemporaryDirectory() as tmp:
            explain = measure_explain(a.fgdyn, tmp, [n for n in EXPLAIN_SIZES if n <= a.explain_max])
        old["explain"] = explain
        old["meta"]["explain_date"] = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
        old["meta"]["explain_load_average"] = os.getloadavg()
        with open(os.path.join(a.out, "scale.json"), "w") as fh:
            json.dump(old, fh, indent=1)
        write_table(os.path.join(a.out, "scale.md"), old["rows"], old["stream"], old["meta"], explain)
        return
    sizes = [n for n in [1, 10, 100, 300, 1000, 3000, 10000] if n <= a.max]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for tree in (False, True):
            kind = "tree" if tree else "chain"
            for n in sizes:
                f = os.path.join(tmp, f"{kind}{n}.urdf")
                with open(f, "w") as fh:
                    fh.write(urdf(n, tree))
                row = {"model": kind, "links": n, "file_bytes": os.path.getsize(f)}
                t, m, code, _ = run_measured([a.fgdyn, "info", f])
                row["info"] = [t, m] if code == 0 else None
                t, m, code, _ = run_measured([a.fgdyn, "info", "--json", f])
                row["info_json"] = [t, m] if code == 0 else None
                q = ",".join("0.1" for _ in range(n))
                for problem, o in SPECS:
                    t, m, code, _ = run_measured([a.fgdyn, "plan", f, "--problem", problem, "--ordering", o])
                    row[f"plan {problem}/{o}"] = [t, m] if code == 0 else None
                    given = ["--tau", q] if problem == "forward" else ["--qdd", q]
                    t, m, code, _ = run_measured([a.fgdyn, problem, f, "--q", q, "--qd", q, *given, "--ordering", o])
                    row[f"solve {problem}/{o}"] = [t, m] if code == 0 else None
                specs = [f"{p}:{o}" for p, o in SPECS]
                t, m, code, out = run_measured([a.phases, f, *specs], discard=False)
                row["phases"] = json.loads(out) if code == 0 else None
                row["phases_process"] = [t, m]
                rows.append(row)
                cells = ", ".join(
                    f"{k} {row[k][0]:.3f} s {row[k][1]:.0f} MB"
                    for k in row
                    if isinstance(row[k], list) and k != "phases_process"
                )
                print(f"{kind} {n:6} {cells}", flush=True)
        # Streaming: 10^3 .. 10^5 case lines through one `fgdyn solve` process.
        stream = []
        puma = "models/puma560.urdf"
        rng = random.Random(5)
        k = 1000
        while k <= a.stream:
            path = os.path.join(tmp, f"cases{k}.jsonl")
            with open(path, "w") as fh:
                for _ in range(k):
                    v = lambda: [round(rng.uniform(-2, 2), 6) for _ in range(6)]
                    fh.write(json.dumps({"q": v(), "qd": v(), "tau": v()}) + "\n")
            t, m, code, _ = run_measured([a.fgdyn, "solve", puma, "--cases", path])
            stream.append({"lines": k, "cpu_seconds": t, "peak_mb": m, "exit": code})
            print(f"solve {k:7} lines {t:.2f} s {m:.1f} MB", flush=True)
            k *= 10
        explain = measure_explain(a.fgdyn, tmp, [n for n in EXPLAIN_SIZES if n <= a.explain_max])
    meta = {
        "cpu": cpu_name(),
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "load_average": os.getloadavg(),
    }
    with open(os.path.join(a.out, "scale.json"), "w") as fh:
        json.dump({"meta": meta, "rows": rows, "stream": stream, "explain": explain}, fh, indent=1)
    write_table(os.path.join(a.out, "scale.md"), rows, stream, meta, explain)
    subprocess.run([sys.executable, os.path.join(os.path.dirname(__file__), "scale_plot.py"), a.out], check=True)


EXPLAIN_SIZES = [10, 30, 100, 300]
TALOS = "tests/reference/models/talos_reduced.urdf"


def measure_explain(fgdyn, tmp, sizes):
    """`fgdyn explain MODEL --problem P -o FILE` of chains of `sizes` links and of Talos:
    (CPU seconds, peak RSS MB, bytes) per problem."""
    out = []
    models = [("chain", n, None) for n in sizes] + [("talos_reduced", 32, TALOS)]
    for kind, n, path in models:
        if path is None:
            path = os.path.join(tmp, f"explain_chain{n}.urdf")
            with open(path, "w") as fh:
                fh.write(urdf(n, False))
        row = {"model": kind, "links": n}
        for problem in ("forward", "inverse"):
            html = os.path.join(tmp, "explain.html")
            t, m, code, _ = run_measured([fgdyn, "explain", path, "--problem", problem, "-o", html])
            row[problem] = [t, m, os.path.getsize(html)] if code == 0 else None
        out.append(row)
        print(f"explain {kind} {n:4} " + ", ".join(
            f"{p} {row[p][0]:.2f} s {row[p][1]:.0f} MB {row[p][2] / 1e6:.1f} MB out" for p in ("forward", "inverse") if row[p]
        ), flush=True)
    return out


def write_explain(fh, explain, meta):
    fh.write("\n## `fgdyn explain MODEL --problem P -o report.html`: CPU seconds / peak RSS MB / report MB\n\n")
    fh.write(
        "Every ordering that applies (forward: crba, aba, colamd, amd, nd, md, natural; inverse: rnea and the "
        "five generic ones). CRBA's dense mass matrix makes its plan, Bayes net and filled matrix quadratic "
        "in the links (its symbolic plan is most of the forward time at 300 links); the rest is linear. "
        "Beside the selected ordering (aba, rnea), the report embeds the others' pictures within a budget "
        "of 4 MB (`fgdyn_viz::PICTURE_BUDGET`), in table order; past it an ordering keeps its table row "
        "and step labels and its pictures are replaced by a note (CRBA's from about 60 links).\n\n"
    )
    fh.write("| model | links | forward | inverse |\n|---|---:|---:|---:|\n")
    c = lambda v: "failed" if v is None else f"{v[0]:.2f} / {v[1]:.0f} / {v[2] / 1e6:.1f}"
    for r in explain:
        fh.write(f"| {r['model']} | {r['links']} | {c(r['forward'])} | {c(r['inverse'])} |\n")
    if "explain_date" in meta:
        fh.write(
            f"\nMeasured {meta['explain_date']} by `python3 tools/scale.py --explain-only` (load average "
            f"{meta['explain_load_average'][0]:.1f}: the machine was shared).\n"
        )
    fh.write(
        "\nHistory (issue #13, forward): before the routing grid and the in-place factors (main 4dcf71a) a "
        "100-link chain took over 300 s (with the grid alone 74.5 s and 154.6 MB: 849,394 factor edges in "
        "CRBA's picture of all steps, now 47,194); on 2026-12-21 it took 2.31 s and wrote 23.1 MB, 16 MB of "
        "them CRBA's pictures, now left out past the budget. At 300 links `fgdyn plan --ordering crba` alone "
        "takes about 50 CPU s and 6.8 GB (the dense mass matrix's plan, crates/elim).\n"
    )


def cpu_name():
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


def cell(v, digits=3):
    return "failed" if v is None else f"{v[0]:.{digits}f} / {v[1]:.0f}"


def write_table(path, rows, stream, meta, explain):
    with open(path, "w") as fh:
        fh.write("# Scale in the number of links\n\n")
        fh.write(
            "Generated by `python3 tools/scale.py` (release build; plot: `docs/bench/scale.svg`, raw numbers: "
            "`scale.json`). Generated chains (joint k's parent is k−1) and binary trees (parent (k−1)/2) of "
            "revolute joints, 1 kg links.\n\n"
        )
        fh.write(
            f"Machine: {meta['cpu']} (AVX2, no AVX-512), 2 cores shared with two other engineers' builds "
            f"(load average {meta['load_average'][0]:.1f} at the end of the run): times are CPU times, not wall "
            "times; memory is exact.\n\n"
        )
        fh.write("## Processes: CPU seconds (user + system) / peak RSS MB of one command\n\n")
        fh.write(
            "`info`: load + tables; `plan P/O`: load + graph + symbolic plan; `solve P/O`: "
            "`fgdyn forward|inverse --ordering O` (load + graph + plan + one solve + print).\n\n"
        )
        keys = ["info", "info_json"] + [f"plan {p}/{o}" for p, o in SPECS] + [f"solve {p}/{o}" for p, o in SPECS]
        fh.write("| model | links | " + " | ".join(k.replace("_", " --") for k in keys) + " |\n")
        fh.write("|---|---:|" + "---:|" * len(keys) + "\n")
        for r in rows:
            fh.write(f"| {r['model']} | {r['links']} | " + " | ".join(cell(r[k]) for k in keys) + " |\n")
        fh.write("\n## Phases in one process (scale_phases): wall milliseconds / MB of peak RSS added\n\n")
        specs = [f"{p}:{o}" for p, o in SPECS]
        fh.write("| model | links | load | " + " | ".join(f"{s} graph | {s} plan | {s} solve" for s in specs) + " |\n")
        fh.write("|---|---:|---:|" + "---:|---:|---:|" * len(specs) + "\n")
        ms = lambda v: f"{1e3 * v[0]:.3f} / {v[1]:.1f}"
        for r in rows:
            p = r["phases"]
            if p is None:
                fh.write(f"| {r['model']} | {r['links']} | failed |\n")
                continue
            cells = [ms(p["load"])]
            for s in specs:
                cells += [ms(p[s]["graph"]), ms(p[s]["plan"]), ms(p[s]["solve"])]
            fh.write(f"| {r['model']} | {r['links']} | " + " | ".join(cells) + " |\n")
        fh.write("\n## Streaming: `fgdyn solve models/puma560.urdf CASES` (forward cases)\n\n")
        fh.write("| lines | CPU seconds | peak RSS MB |\n|---:|---:|---:|\n")
        for s in stream:
            fh.write(f"| {s['lines']} | {s['cpu_seconds']:.2f} | {s['peak_mb']:.1f} |\n")
        write_explain(fh, explain, meta)


if __name__ == "__main__":
    main()
