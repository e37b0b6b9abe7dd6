#!/usr/bin/env python3
"""Generated solvers against the plan executor and Pinocchio, side by side on one pinned core.

    python3 tools/codegen/bench.py [--fgdyn target/release/fgdyn] [--pin target/peers/bench_pin]
                                   [--core 1] [--out docs/bench/codegen.md]

For PUMA 560, UR5, Panda and Talos: `fgdyn codegen` writes the C solver of inverse dynamics
(ordering rnea) and forward dynamics (ordering aba); tools/codegen/bench_gen.c times it
(cc -O3 -march=native, GCC's default C dialect, so multiply-adds may contract to FMA; the
tests compile the same files with -std=c99); `fgdyn bench` times the plan executor under the
same ordering, and bench_pin (tools/pinocchio/build.sh builds it) Pinocchio's rnea / aba; with
valgrind installed, callgrind counts the generated solver's instructions per call
(tools/codegen/count_gen.c). Everything runs under `taskset -c CORE`, one after the other in one session, in
--rounds rounds over all rows (the machine is shared: each quantity keeps its lowest median over
the rounds, the least disturbed one). Writes a Markdown table. `--loops-only`: the closed-loop
rows alone (LOOPS: generated against the executor, bench_pin has no closed loops; bench_gen's
states are random, not assembled: the work of a straight-line solve does not depend on them).
"""
import argparse
import json
import os
import platform
import shutil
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
# Closed loops (no Pinocchio counterpart in bench_pin: generated against the executor only):
# (label, model, problem, codegen problem arguments, ordering, known range).
LOOPS = [
    ("fourbar (loop)", "tests/reference/models/fourbar.sdf", "forward",
     ["--problem", "forward"], "aba", 20.0),
    ("fourbar (loop)", "tests/reference/models/fourbar.sdf", "hybrid, q̈ at jA",
     ["--problem", "hybrid", "--known-qdd", "jA"], "aba", 5.0),
]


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
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--note", default="", help="a sentence on the machine's load, for the table")
    ap.add_argument("--executor-fgdyn", default=None,
                    help="the fgdyn binary that times the executor (default: --fgdyn)")
    ap.add_argument("--loops-only", action="store_true",
                    help="time the closed-loop rows (LOOPS) only, without Pinocchio")
    a = ap.parse_args()
    if a.loops_only:
        return loops_only(a)
    work = os.path.join(ROOT, a.work)
    os.makedirs(work, exist_ok=True)
    pin = ["taskset", "-c", a.core]
    cc = os.environ.get("CC", "cc")
    cases = []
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
            run([cc, "-O3", "-march=native", f'-DGEN="{src}"',
                 os.path.join(ROOT, "tools/codegen/bench_gen.c"), "-o", exe, "-lm"])
            cases.append((label, model, problem, ordering, anchor, rng, flops, ops, exe))
    best = {}
    pin_cols = None
    for rnd in range(a.rounds):
        for label, model, problem, ordering, anchor, rng, flops, ops, exe in cases:
            gen_ns, gen_min, failed = run(pin + [exe, str(rng), "41", "5"]).split()
            # Pinocchio's harness directly (rnea, aba, ... in one line: medians, then [mins]).
            text = run(pin + [a.pin, "--reps", "41", "--target-ms", "5", model]).splitlines()
            pin_cols = text[0].split("|")[1].split("(")[0].split()
            line = text[1].split("|")[1]
            medians = [float(x) for x in line.split("[")[0].split()]
            mins = [float(x) for x in line.split("[")[1].split("]")[0].split()]
            k = pin_cols.index(anchor)
            bench = json.loads(run(pin + [a.fgdyn, "bench", model, "--problem", problem,
                                          "--orderings", ordering, "--json"]))
            graph = [r for r in bench["rows"] if r["ordering"] == ordering and r["method"] == "graph"]
            nan = float("nan")
            got = {
                "gen": (float(gen_ns), float(gen_min)),
                "exe": (graph[0]["median_ns"], graph[0]["min_ns"]) if graph else (nan, nan),
                "pin": (medians[k], mins[k]),
                "failed": int(failed),
            }
            key = (label, problem)
            old = best.setdefault(key, got)
            for q in ("gen", "exe", "pin"):
                if got[q][0] < old[q][0]:
                    old[q] = got[q]
            old["failed"] = max(old["failed"], got["failed"])
            g, e, p = old["gen"][0], old["exe"][0], old["pin"][0]
            print(f"round {rnd + 1}: {label:9} {problem:8} generated {g:8.1f} ns  executor {e:8.1f} ns  "
                  f"pinocchio {anchor} {p:8.1f} ns  ratio {g / p:.2f}", file=sys.stderr)
    # Instructions per generated solve (callgrind), if valgrind is installed: not disturbed by
    # the other processes of a shared machine.
    instr = {}
    if shutil.which("valgrind"):
        for label, model, problem, ordering, anchor, rng, flops, ops, exe in cases:
            src = exe + ".c"
            cnt = exe + "_count"
            run([cc, "-O3", "-march=native", "-fno-inline", f'-DGEN="{src}"',
                 os.path.join(ROOT, "tools/codegen/count_gen.c"), "-o", cnt, "-lm"])
            out = subprocess.run(["valgrind", "--tool=callgrind", "--toggle-collect=fgdyn_solve",
                                  f"--callgrind-out-file={cnt}.callgrind", cnt, str(rng)],
                                 check=True, capture_output=True, text=True, cwd=ROOT).stderr
            total = int(out.split("Collected :")[1].split()[0])
            instr[(label, problem)] = total / 1024
    rows = []
    for label, model, problem, ordering, anchor, rng, flops, ops, exe in cases:
        b = best[(label, problem)]
        rows.append((label, problem, ordering, flops, ops, b["gen"], b["exe"], b["pin"], b["failed"],
                     instr.get((label, problem))))
    lines = [
        "# Generated solvers against the plan executor and Pinocchio",
        "",
        f"Made by `python3 tools/codegen/bench.py --rounds {a.rounds}` on {cpu()}, one pinned core",
        f"(`taskset -c {a.core}`), all timings in one session: generated C (`fgdyn codegen --lang c`,",
        "cc -O3 -march=native), the plan executor (`fgdyn bench`, same ordering, compiled executor)",
        "and Pinocchio 4.1.0 (`bench_pin --reps 41 --target-ms 5`, built by tools/pinocchio/build.sh",
        "with g++ -O3; rnea for inverse and aba for forward dynamics), one after the other per row and",
        "round. ns per solve over 1024 random states cycled: the",
        f"median of 41 batches of about 5 ms (the fastest batch in parentheses; the generated solver",
        f"timed the same way, `bench_gen KNOWN_RANGE 41 5`), each the lowest of {a.rounds} rounds.",
        "Ratios: median / median, (min / min). Plan flops: multiply-adds of the plan's numeric",
        "elimination; generated ops: arithmetic operations of the generated code (fill of eqs. (4)-(7)",
        "and elimination, after constant folding; sin/cos not counted).",
        "",
        "Instructions: per generated solve, callgrind (`tools/codegen/count_gen.c`), independent of",
        "the machine's load.",
        "",
        "| robot | problem | ordering | plan flops | generated ops | generated instructions | generated ns | executor ns | Pinocchio ns | generated / Pinocchio | executor / Pinocchio |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for label, problem, ordering, flops, ops, gen, exe, pin_, failed, ins in rows:
        ins = f"{ins:.0f}" if ins else "-"
        lines.append(f"| {label} | {problem} | {ordering} | {flops} | {ops} | {ins} | {gen[0]:.0f} ({gen[1]:.0f}) | "
                     f"{exe[0]:.0f} ({exe[1]:.0f}) | {pin_[0]:.0f} ({pin_[1]:.0f}) | "
                     f"{gen[0] / pin_[0]:.2f} ({gen[1] / pin_[1]:.2f}) | {exe[0] / pin_[0]:.2f} ({exe[1] / pin_[1]:.2f}) |")
    if a.note:
        lines += ["", a.note]
    if any(r[8] for r in rows):
        lines.append("")
        lines.append("Some generated solves failed (non-zero return): " +
                     ", ".join(f"{r[0]} {r[1]}: {r[8]}" for r in rows if r[8]))
    with open(os.path.join(ROOT, a.out), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))


def loops_only(a):
    """The closed-loop rows: generated C against the plan executor (same ordering)."""
    work = os.path.join(ROOT, a.work)
    os.makedirs(work, exist_ok=True)
    pin = ["taskset", "-c", a.core]
    cc = os.environ.get("CC", "cc")
    cases = []
    for k, (label, model, problem, args, ordering, rng) in enumerate(LOOPS):
        src = os.path.join(work, f"loop{k}.c")
        err = subprocess.run([a.fgdyn, "codegen", model, *args, "--ordering", ordering, "--lang",
                              "c", "-o", src], check=True, capture_output=True, text=True,
                             cwd=ROOT).stderr
        ops = int(err.split("operations generated")[0].split(",")[-1].split()[-1])
        flops = int(err.split(" plan flops")[0].split()[-1])
        exe = os.path.join(work, f"loop{k}")
        run([cc, "-O3", "-march=native", f'-DGEN="{src}"',
             os.path.join(ROOT, "tools/codegen/bench_gen.c"), "-o", exe, "-lm"])
        cases.append((label, model, problem, args, ordering, rng, flops, ops, exe))
    best = {}
    for _ in range(a.rounds):
        for k, (label, model, problem, args, ordering, rng, flops, ops, exe) in enumerate(cases):
            gen_ns, gen_min, failed = run(pin + [exe, str(rng), "41", "5"]).split()
            bench = json.loads(run(pin + [a.executor_fgdyn or a.fgdyn, "bench", model, *args,
                                          "--orderings", ordering, "--json"]))
            graph = [r for r in bench["rows"] if r["ordering"] == ordering and r["method"] == "graph"]
            got = {"gen": (float(gen_ns), float(gen_min)),
                   "exe": (graph[0]["median_ns"], graph[0]["min_ns"]), "failed": int(failed)}
            old = best.setdefault(k, got)
            for q in ("gen", "exe"):
                if got[q][0] < old[q][0]:
                    old[q] = got[q]
    lines = [
        f"Made by `python3 tools/codegen/bench.py --loops-only --rounds {a.rounds}` on {cpu()},",
        f"`taskset -c {a.core}`; ns per solve as above (median of 41 batches of about 5 ms, fastest",
        "in parentheses, the lowest of the rounds).",
        "",
        "| mechanism | problem | ordering | plan flops | generated ops | generated ns | executor ns | generated / executor | failed solves |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for k, (label, model, problem, args, ordering, rng, flops, ops, exe) in enumerate(cases):
        b = best[k]
        g, e = b["gen"], b["exe"]
        lines.append(f"| {label} | {problem} | {ordering} | {flops} | {ops} | {g[0]:.0f} ({g[1]:.0f}) | "
                     f"{e[0]:.0f} ({e[1]:.0f}) | {g[0] / e[0]:.2f} ({g[1] / e[1]:.2f}) | {b['failed']} |")
    with open(os.path.join(ROOT, a.out), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
