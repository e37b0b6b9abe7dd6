#!/usr/bin/env python3
"""Writes docs/bench/README.md from docs/bench/*.json (see run.sh)."""
import datetime, json, pathlib, re, subprocess

here = pathlib.Path(__file__).parent
models = ["puma560_std", "ur5", "panda", "talos_reduced"]
anchor = {"inverse": "rnea", "forward": "aba"}
classic_peer = {"rnea": "rnea", "aba": "aba", "fd_crba": "fd_crba_llt", "crba": "crba"}

def rows(d, method):
    return [r for r in d["rows"] if r["method"] == method]

def find(d, method, ordering):
    return next(r for r in d["rows"] if r["method"] == method and r["ordering"] == ordering)

lscpu = subprocess.run("lscpu | head", shell=True, capture_output=True, text=True).stdout
out = []
w = out.append
w("# fgdyn bench: factor-graph dynamics vs classical algorithms vs Pinocchio\n")
w(f"Generated {datetime.date.today().isoformat()} by `docs/bench/make_readme.py` from the JSON files here "
  "(each written by `docs/bench/run.sh`).\n")
w("Machine (`lscpu | head`):\n\n```\n" + lscpu.rstrip() + "\n```\n")
w("""Commands (workspace root; `fgdyn` = `target/release/fgdyn`, i.e. `cargo run --release -p fgdyn-cli --`):

```
taskset -c 1 fgdyn bench tests/reference/models/MODEL.urdf --problem inverse --rounds 3 --vs-pinocchio target/peers/bench_pin --json
taskset -c 1 fgdyn bench tests/reference/models/MODEL.urdf --problem forward --rounds 3 --vs-pinocchio target/peers/bench_pin --json
taskset -c 1 fgdyn bench --plot docs/bench/scaling.svg
```

Defaults: orderings rnea,crba,aba,colamd,nd,md; 30 timed batches per method (each a whole number of
cycles over 1024 seeded random states, >= 2 ms), after a warm-up; bench_pin with `--reps 30`
(its batches are ~40 ms). `--rounds 3`: our timing and Pinocchio's alternate three times and every
row keeps its round with the lowest median, so a slow spell of the shared machine hits both sides. Times are ns per call; our graph times include filling the factor values
from (q, qd, known qdd/tau) - the kinematics and all blocks - plus elimination and back-substitution,
with the plan made once and the workspace reused.

**Caveat: noise.** The tables below come from the run described in `run_info.txt` (date, load);
on the shared machine, with builds running beside it, medians can
be inflated 2-3x against the minima in some rows. Ratios of
**minima** (the least-disturbed batch of each) are the steadier comparison and are given next to the
median ratios. Compare ratios, not absolute times. Run to run, a ratio moves by up to ~30%.

**Generic orderings** (colamd, nd, md) are far slower in forward dynamics than their flop counts
suggest (puma560_std: colamd 3.2x the flops of aba, ~12x the time): their plans contain QR steps
(`fgdyn algorithm ... --ordering colamd` shows `[qr]`), which the compiled executor of fgdyn-elim does
not cover, so the whole solve runs on the general executor. The paper's orderings (rnea, crba, aba)
are substitution + dense-LU only.
""")

summary = []

def table_ratios(kind):
    start = len(out)
    w(f"\n## Ratios ours / Pinocchio: {kind} dynamics (Pinocchio `{anchor[kind]}`)\n")
    w("| model | fastest graph ordering (median) | graph / pin (median) | graph / pin (min) | classic / pin (median) | classic / pin (min) |")
    w("|---|---|---|---|---|---|")
    for m in models:
        d = json.load(open(here / f"{m}_{kind}.json"))
        pin = find(d, "pinocchio", anchor[kind])
        g = min(rows(d, "graph"), key=lambda r: r["median_ns"])
        gmin = min(rows(d, "graph"), key=lambda r: r["min_ns"])
        cl = [r for r in rows(d, "classic")]
        cmed = "; ".join(f"{r['ordering']} {r['median_ns'] / find(d, 'pinocchio', classic_peer[r['ordering']])['median_ns']:.2f}" for r in cl)
        cmin = "; ".join(f"{r['ordering']} {r['min_ns'] / find(d, 'pinocchio', classic_peer[r['ordering']])['min_ns']:.2f}" for r in cl)
        w(f"| {m} | {g['ordering']} | {g['median_ns'] / pin['median_ns']:.2f} | "
          f"{gmin['min_ns'] / pin['min_ns']:.2f} ({gmin['ordering']}) | {cmed} | {cmin} |")
    w("\nclassic fd_crba (CRBA + dense Cholesky) is compared with Pinocchio's fd_crba_llt (CRBA + dense LLT); "
      "classic crba (M(q) only) with Pinocchio's crba.")
    summary.extend(out[start:])

table_ratios("inverse")
table_ratios("forward")

def batch_ratios():
    """Per state / Pinocchio per call: x1 from the pinned JSON runs, x2 from threads.txt."""
    x2 = {}
    tt = here / "threads.txt"
    cur = None
    for line in (tt.read_text().splitlines() if tt.exists() else []):
        m = re.search(r"models/(\w+)\.urdf --problem (\w+)", line)
        if line.startswith("$ ") and m:
            cur = (m[1], m[2])
        m = re.match(r"ours/pinocchio: (graph-batch(?:-joints)?) \w+ x2 per state / pinocchio \w+ per call = ([\d.]+)", line)
        if m and cur:
            x2[(cur, m[1])] = float(m[2])
    start = len(out)
    w("\n## Batches: time per state / Pinocchio's time per call (<= 0.25 is 4x its single-call rate)\n")
    w("`joints`: `solve_batch_joints_into` (q̈ and τ); `whole`: `solve_batch_into` (every V, V̇, F, q̈, τ). "
      "x1: one thread pinned to one core (`*.json`); x2: two threads on both cores (`threads.txt`).\n")
    w("| model | problem | joints x1 | whole x1 | joints x2 | whole x2 |")
    w("|---|---|---|---|---|---|")
    for m in models:
        for kind in ["inverse", "forward"]:
            d = json.load(open(here / f"{m}_{kind}.json"))
            pin = find(d, "pinocchio", anchor[kind])["median_ns"]
            one = lambda meth: next((f"{r['median_ns'] / pin:.2f}" for r in d["rows"] if r["method"] == meth and r.get("threads") == 1), "-")
            two = lambda meth: f"{x2[((m, kind), meth)]:.2f}" if ((m, kind), meth) in x2 else "-"
            w(f"| {m} | {kind} | {one('graph-batch-joints')} | {one('graph-batch')} | {two('graph-batch-joints')} | {two('graph-batch')} |")
    summary.extend(out[start:])

batch_ratios()

w("\n## Full tables (µs per call: median [min, max]; flops of the elimination plan)\n")
for m in models:
    for kind in ["inverse", "forward"]:
        d = json.load(open(here / f"{m}_{kind}.json"))
        w(f"\n### {m}, {kind} dynamics (`{m}_{kind}.json`)\n")
        w("| method | ordering / algorithm | flops | median µs | min µs | max µs |")
        w("|---|---|---|---|---|---|")
        f = lambda x: "-" if x is None else f"{x / 1e3:.3f}"
        for r in d["rows"]:
            w(f"| {r['method']} | {r['ordering']} | {r['flops'] if r['flops'] is not None else '-'} | "
              f"{f(r['median_ns'])} | {f(r['min_ns'])} | {f(r['max_ns'])} |")

human = here / "puma560_std_inverse.txt"
if human.exists():
    w("\n## Human output (a separate run of the same command without --json)\n\n```\n" + human.read_text().rstrip() + "\n```")
cb = here / "cargo_bench.txt"
if cb.exists():
    w("\n## `cargo bench` (criterion: ns per call; batch bench: ns per state)\n\n```\n" + cb.read_text().rstrip() + "\n```")
extra = here / "threads.txt"
if extra.exists():
    w("\n## Batch throughput (`--threads 2`)\n\n```\n" + extra.read_text().rstrip() + "\n```")
w("\n## Scaling\n\n![time per link vs number of links](scaling.svg)\n")
w("Generated chains of 1-200 links (revolute joints about alternating x/y axes, unit rods); "
  "ns per link = median solve time / number of links. Points: `scaling.txt`.\n")
(here / "README.md").write_text("\n".join(out) + "\n")

# README.md's performance section, between the markers.
info = (here / "run_info.txt").read_text().strip().splitlines() if (here / "run_info.txt").exists() else ["?"]
readme = here.parent.parent / "README.md"
text = readme.read_text()
begin, end = "<!-- bench:begin -->", "<!-- bench:end -->"
if begin in text and end in text:
    simd = json.load(open(here / f"{models[0]}_inverse.json")).get("simd", "?")
    section = [begin, "", f"Run of {info[0]} (`{info[-1].strip()}`), `lscpu`: " +
               next((l.split(':', 1)[1].strip() for l in lscpu.splitlines() if l.startswith('Model name')), '?') +
               f", 2 cores; kernels: {simd} (`fgdyn_elim::simd::level`)."]
    section += [l.replace("\n## ", "\n### ") for l in summary]
    batch = [l for l in (here / "threads.txt").read_text().splitlines() if l.startswith(("$", "graph-batch", "ours/pinocchio: graph-batch"))] if (here / "threads.txt").exists() else []
    if batch:
        section += ["", "### Batches (`solve_batch_into`: whole outputs; `solve_batch_joints_into`: q̈ and τ only; 8 states per lane group, chunks on the caller and persistent worker threads; `x1`: one core, `x2`: both)", "", "```"] + batch + ["```"]
    if cb.exists():
        section += ["", "### `cargo bench` (criterion, bencher format: ns per call; batch bench: ns per state; \"lanes\" = `solve_batch_into`, \"joints\" = `solve_batch_joints_into`)", "", "```"] + cb.read_text().rstrip().splitlines() + ["```"]
    section += ["", end]
    a, b = text.index(begin), text.index(end) + len(end)
    readme.write_text(text[:a] + "\n".join(section) + text[b:])
