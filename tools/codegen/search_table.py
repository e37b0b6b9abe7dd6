#!/usr/bin/env python3
"""Named orderings against `fgdyn search` for every bundled robot and problem.

    python3 tools/codegen/search_table.py [--fgdyn target/release/fgdyn] [--budget 10]
                                          [--out docs/search.md]

Runs `fgdyn search MODEL --problem P --json` on every model of models/ (inverse, forward, and
hybrid with q̈ known at the first joint, the paper's Table III case) and writes a Markdown table
of the flops of every named ordering next to the searched one. Models with closed loops are
listed as skipped (the search handles kinematic trees).
"""
import argparse
import glob
import json
import os
import subprocess

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
NAMED = ["rnea", "crba", "aba", "natural", "colamd", "amd", "nd", "md"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--fgdyn", default="target/release/fgdyn")
    ap.add_argument("--budget", default="10")
    ap.add_argument("--out", default="docs/search.md")
    a = ap.parse_args()
    lines = [
        "# Searched elimination orderings against the named ones",
        "",
        "Made by `python3 tools/codegen/search_table.py` (`fgdyn search --budget "
        f"{a.budget} --json` per row). Flops are `Plan::flops` (multiply-adds of one numeric solve);",
        "`optimal` marks an exhaustive branch and bound that finished (the searched ordering is the",
        "best of all orderings made of substitution and dense-LU steps); otherwise local search seeded",
        "with every named ordering. Hybrid: q̈ known at the first joint, τ at the others (Table III).",
        "A dash: the named ordering needs QR steps or cannot be planned for that problem.",
        "",
        "| model | problem | " + " | ".join(NAMED) + " | searched | width | fill-in | optimal | seconds |",
        "|---|---|" + "---:|" * (len(NAMED) + 5),
    ]
    skipped = []
    for model in sorted(glob.glob(os.path.join(ROOT, "models", "*"))):
        rel = os.path.relpath(model, ROOT)
        for problem in ["inverse", "forward", "hybrid"]:
            p = subprocess.run([a.fgdyn, "search", rel, "--problem", problem, "--budget", a.budget, "--json"],
                               capture_output=True, text=True, cwd=ROOT)
            if p.returncode != 0:
                skipped.append(f"{rel} {problem}: {p.stderr.strip().splitlines()[-1]}")
                continue
            r = json.loads(p.stdout)
            named = [str(r["named"].get(n)) if r["named"].get(n) is not None else "–" for n in NAMED]
            lines.append(f"| {os.path.basename(rel)} | {problem} | " + " | ".join(named) +
                         f" | **{r['flops']}** | {r['width']} | {r['fill_in']} | "
                         f"{'yes' if r['optimal'] else 'no'} | {r['seconds']:.1f} |")
            print(lines[-1])
    if skipped:
        lines += ["", "Skipped:", ""] + [f"- {s}" for s in skipped]
    with open(os.path.join(ROOT, a.out), "w") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
