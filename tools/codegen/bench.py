#!/usr/bin/env python3
"""Generated solvers against the plan executor and Pinocchio, side by side on one pinned core.

    python3 tools/codegen/bench.py [--fgdyn target/release/fgdyn] [--pin target/peers/bench_pin]
                                   [--core 1] [--out docs/bench/codegen.md]

For PUMA 560, UR5, Panda and Talos: `fgdyn codegen` writes the C solver of inverse dynamics
(ordering rnea) and forward dynamics (ordering aba); tools/codegen/bench_gen.c times it
(cc -O3 -march=native); `fgdyn bench --vs-pinocchio` times the plan executor under the same
ordering and Pinocchio's rnea / aba (tools/pinocchio/build.sh builds bench_pin). Everything runs
under `taskset -c CORE`, one after the other in one session. Writes a Markdown table.
"""
import argparse
import json
import os
import platform
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ROBOTS = [
    ("PUMA 560", "tests/reference/models/puma560_std.urdf"),
    ("UR5", "tests/reference/models/ur5.urdf"),
    ("Panda", "tests/reference/models/panda.urdf"),
    ("Talos", "tests/reference/models/talos_reduced.urdf"),
]
PROBLEMS = [("inverse", "rnea", "rnea", 5.0), ("forward", "aba", "aba", 20.0)]


def run(cmd, **kw):
    return subprocess.run(cmd, check=True, capture_output=True, text=True, cwd=ROOT, **kw).stdout


def cpu():
    name, flags = platform.processor(), ""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name") and not name.strip():
                    name = line.split(":", 1)[1].strip()
                if line.startswith("model name"):
                    name = line.split(":", 1)[1].strip()
                if line.startswith("flags"):
                    flags = line
                    break
    except OSError:
        pass
    isa = "AVX-512" if "avx512f" in flags else ("AVX2" if "avx2" in flags else "no AVX2")
    return f"{name} ({isa})"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--fgdyn", default="target/release/fgdyn")
    ap.add_argument("--pin", default="target/peers/bench_pin")
    ap.add_argument("--core", default="1")
    ap.add_argument("--work", default="target/codegen-bench")
    ap.add_argument("--out", default="docs/bench/codegen.md")
    a = ap.parse_args()
    work = os.path.join(ROOT, a.work)
    os.makedirs(work, exist_ok=True)
    pin = ["taskset", "-c", a.core]
    cc = os.environ.get("CC", "cc")
    rows = []
    for label, model in ROBOTS:
        stem = os.path.splitext(os.path.basename(model))[0]
        for problem, ordering, anchor, rng in PROBLEMS:
            src = os.path.join(work, f"{stem}_{problem}.c")
            err = subprocess.run(
                [a.fgdyn, "codegen", model, "--problem", problem, "--ordering", ordering,
                 "--lang", "c", "-o", src], check=True, capture_output=True, text=True, cwd=ROOT).stderr
            ops = int(err.split("operations generated")[0].split(",")[-1].split()[-1])
            flops = int(err.split(" plan flops")[0].split()[-1])
            exe = os.path.join(work, f"{stem}_{problem}")
            run([cc, "-std=c99", "-O3", "-march=native", f'-DGEN="{src}"',
                 os.path.join(ROOT, "tools/codegen/bench_gen.c"), "-o", exe, "-lm"])
            gen_ns, gen_min, failed = run(pin + [exe, str(rng)]).split()
            bench = json.loads(run(pin + [a.fgdyn, "bench", model, "--problem", problem,
                                          "--orderings", ordering, "--vs-pinocchio", a.pin, "--json"]))
            graph = [r for r in bench["rows"] if r["ordering"] == ordering and "pinocchio" not in r["method"].lower()
                     and r.get("threads") is None]
            pino = [r for r in bench["rows"] if "pinocchio" in r["method"].lower() and r["ordering"] == anchor]
            if not pino:
                pino = [r for r in bench["rows"] if "pinocchio" in r["method"].lower() and anchor in json.dumps(r)]
            g_ns = min(r["median_ns"] for r in graph) if graph else float("nan")
            p_ns = pino[0]["median_ns"] if pino else float("nan")
            rows.append((label, problem, ordering, flops, ops, float(gen_ns), g_ns, p_ns, int(failed)))
            print(f"{label:9} {problem:8} generated {float(gen_ns):8.1f} ns  executor {g_ns:8.1f} ns  "
                  f"pinocchio {anchor} {p_ns:8.1f} ns  ratio {float(gen_ns) / p_ns:.2f}", file=sys.stderr)
    lines = [
        "# Generated solvers against the plan executor and Pinocchio",
        "",
        f"Made by `python3 tools/codegen/bench.py` on {cpu()}, one pinned core (`taskset -c {a.core}`),",
        "all timings in one session: generated C (`fgdyn codegen --lang c`, cc -O3 -march=native),",
        "the plan executor (`fgdyn bench`, same ordering) and Pinocchio 4.1.0 (`bench_pin`, rnea for",
        "inverse and aba for forward dynamics). Median ns per solve over 1024 random states; a shared",
        "machine makes single numbers noisy, the ratios are from the same run.",
        "",
        "| robot | problem | ordering | plan flops | generated ops | generated ns | executor ns | Pinocchio ns | generated / Pinocchio | executor / Pinocchio |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for label, problem, ordering, flops, ops, gen_ns, g_ns, p_ns, failed in rows:
        lines.append(f"| {label} | {problem} | {ordering} | {flops} | {ops} | {gen_ns:.1f} | {g_ns:.1f} | {p_ns:.1f} | "
                     f"{gen_ns / p_ns:.2f} | {g_ns / p_ns:.2f} |")
    if any(r[-1] for r in rows):
        lines.append("")
        lines.append("Some generated solves failed (non-zero return): " +
                     ", ".join(f"{r[0]} {r[1]}: {r[-1]}" for r in rows if r[-1]))
    with open(os.path.join(ROOT, a.out), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
