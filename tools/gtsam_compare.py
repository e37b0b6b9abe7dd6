#!/usr/bin/env python3
"""Rebuild fgdyn's linear dynamics factor graphs in GTSAM, eliminate them under the same
ordering, check both give the same solution, and time GTSAM per solve next to fgdyn.

For every model x problem x ordering this runs
    crates/dynamics/examples/export_graph.rs  (built once, release)
which prints the numeric linear graph of eqs. (5)-(7) of Xie & Dellaert for a fixed seeded
state, our elimination ordering, our solution and our time per solve. The graph is rebuilt as
a gtsam.GaussianFactorGraph of gtsam.JacobianFactor (key = variable index), eliminated with
eliminateSequential(gtsam.Ordering(same keys)) and back-substituted with .optimize().

Noise model: every row of a dynamics graph is an exact equality (FactorKind::Hard), so the
default is gtsam.noiseModel.Constrained.All(rows) (sigma = 0). GTSAM then treats the rows as
hard constraints: eliminateSequential's default EliminatePreferCholesky switches to QR for any
clique holding a constrained factor, and Constrained::QR does weighted Gram-Schmidt (exact
elimination of the constraint rows), which is the same algebra fgdyn uses. With
`--noise unit` (noiseModel.Unit) the rows become unit-weight least squares and GTSAM uses
Cholesky on the normal equations of each clique (A^T A: condition number squared); for a square,
consistent, nonsingular system both give the exact solution up to rounding.

GTSAM's Python JacobianFactor constructors take at most 3 keys. A factor with more blocks (the
wrench balance (6) of a body with >= 2 children, e.g. Talos' torso/base) is produced by
linearizing a gtsam.CustomFactor (error = sum A_k x_k - b, Jacobians A_k) at x = 0, which gives a
JacobianFactor with exactly those blocks and rhs b (for the constrained model the rows are left
unwhitened). Its Python callback is counted in the "build" timing only.

Timings (process pinned to one core with taskset / sched_setaffinity when available):
  * ours: median over batches of DynamicsPlan::solve_into on a reused workspace (fill the values
    from the state + numeric elimination + back-substitution), measured by the example;
  * GTSAM elim+solve: eliminateSequential(ordering).optimize() on the prebuilt graph;
  * GTSAM build+elim+solve: also constructing every JacobianFactor and the graph from
    prebuilt numpy arrays (GTDynamics rebuilds the graph per solve). Python/pybind overhead is
    included here, so this column overstates what C++ would pay.
Both GTSAM timings: timeit, number from autorange (>= --min-time s), median of --repeat.

Exit status: 0 if every case agrees to --tol (default 1e-9, max abs difference over all
variables) or to --tol/10 relative to the largest |x| (the tolerance of our Rust tests for large
values), 1 otherwise, 2 on usage/build/export errors. The table also shows the relative
difference, max diff / max |x| (forward dynamics of e.g. the Puma has |qdd| ~ 1e4 for torques in
[-1, 1], where a 1e-9 absolute difference is ~1e-13 relative).
"""

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import timeit

import numpy as np

try:
    import gtsam
except ImportError:  # pragma: no cover
    sys.exit("gtsam_compare: the gtsam Python package is missing (pip install gtsam)")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODELS_DIR = "tests/reference/models"
DEFAULT_MODELS = [
    os.path.join(MODELS_DIR, m)
    for m in ("puma560_std.urdf", "ur5.urdf", "panda.urdf", "talos_reduced.urdf")
]
DEFAULT_ORDERINGS = {"inverse": ["rnea", "colamd"], "forward": ["aba", "colamd"]}
EXAMPLE = os.path.join(ROOT, "target", "release", "examples", "export_graph")
CORE = 1


def die(msg, code=2):
    print(f"gtsam_compare: {msg}", file=sys.stderr)
    sys.exit(code)


def build_example():
    cmd = ["cargo", "build", "--release", "-p", "fgdyn-dynamics", "--example", "export_graph"]
    print("+ " + " ".join(cmd), file=sys.stderr)
    r = subprocess.run(cmd, cwd=ROOT)
    if r.returncode != 0:
        die("building the export_graph example failed")


def export(model, problem, ordering, reps, pin):
    cmd = [EXAMPLE, model, "--problem", problem, "--ordering", ordering, "--reps", str(reps)]
    if pin:
        cmd = ["taskset", "-c", str(CORE)] + cmd
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if r.returncode != 0:
        die(f"{' '.join(cmd)} failed:\n{r.stderr.strip()}")
    try:
        return json.loads(r.stdout)
    except json.JSONDecodeError as e:
        die(f"{' '.join(cmd)}: bad JSON ({e})")


class GtsamGraph:
    """The exported linear graph, prepared as numpy arrays, rebuildable as a GTSAM graph."""

    def __init__(self, data, noise):
        self.key = {v["name"]: i for i, v in enumerate(data["variables"])}
        self.dim = [v["dim"] for v in data["variables"]]
        self.factors = []
        for f in data["factors"]:
            if f["kind"] != "hard":
                die(f"soft factor in a dynamics graph (unexpected): {f}")
            rows = f["rows"]
            terms = []
            for b in f["blocks"]:
                k = self.key[b["var"]]
                # column-major rows x dim
                a = np.array(b["values"], dtype=float).reshape(self.dim[k], rows).T.copy()
                terms.append((k, a))
            rhs = np.array(f["rhs"], dtype=float)
            model = (
                gtsam.noiseModel.Constrained.All(rows)
                if noise == "constrained"
                else gtsam.noiseModel.Unit.Create(rows)
            )
            self.factors.append((terms, rhs, model))
        self.zero = gtsam.Values()
        for k, d in enumerate(self.dim):
            self.zero.insert(k, np.zeros(d))
        self.ordering = gtsam.Ordering([self.key[n] for n in data["ordering"]])
        self.wide = sum(1 for t, _, _ in self.factors if len(t) > 3)

    def _many(self, terms, rhs, model):
        """A JacobianFactor with > 3 blocks, by linearizing a CustomFactor at x = 0."""

        def error(_this, values, H):
            e = -rhs.copy()
            for i, (k, a) in enumerate(terms):
                e += a @ values.atVector(k)
                if H is not None:
                    H[i] = a
            return e

        cf = gtsam.CustomFactor(model, [k for k, _ in terms], error)
        return cf.linearize(self.zero)

    def build(self):
        g = gtsam.GaussianFactorGraph()
        for terms, rhs, model in self.factors:
            n = len(terms)
            if n == 1:
                g.add(gtsam.JacobianFactor(terms[0][0], terms[0][1], rhs, model))
            elif n == 2:
                (k1, a1), (k2, a2) = terms
                g.add(gtsam.JacobianFactor(k1, a1, k2, a2, rhs, model))
            elif n == 3:
                (k1, a1), (k2, a2), (k3, a3) = terms
                g.add(gtsam.JacobianFactor(k1, a1, k2, a2, k3, a3, rhs, model))
            else:
                g.add(self._many(terms, rhs, model))
        return g

    def solve(self, g):
        return g.eliminateSequential(self.ordering).optimize()


def time_per_call(fn, repeat, min_time):
    t = timeit.Timer(fn)
    number = 1
    while True:  # like Timer.autorange, but to min_time
        if t.timeit(number) >= min_time:
            break
        number *= 2
    return statistics.median(t.repeat(repeat=repeat, number=number)) / number


def compare(data, noise, repeat, min_time):
    gg = GtsamGraph(data, noise)
    g = gg.build()
    x = gg.solve(g)
    diff = 0.0
    scale = 0.0
    for name, k in gg.key.items():
        ours = np.array(data["solution"][name])
        theirs = np.asarray(x.at(k)).reshape(-1)
        if theirs.shape != ours.shape:
            die(f"{name}: GTSAM dim {theirs.shape} vs ours {ours.shape}")
        d = float(np.max(np.abs(ours - theirs)))
        diff = max(diff, d if np.isfinite(d) else float("inf"))
        scale = max(scale, float(np.max(np.abs(ours))))
    t_solve = time_per_call(lambda: gg.solve(g), repeat, min_time)
    t_build = time_per_call(lambda: gg.solve(gg.build()), repeat, min_time)
    return diff, scale, t_solve, t_build, gg.wide


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("models", nargs="*", default=DEFAULT_MODELS, help="URDF files")
    p.add_argument("--problems", default="inverse,forward", help="comma list (inverse,forward)")
    p.add_argument(
        "--orderings",
        help="comma list used for every problem "
        "(default: rnea,colamd for inverse; aba,colamd for forward)",
    )
    p.add_argument("--noise", choices=["constrained", "unit"], default="constrained")
    p.add_argument("--reps", type=int, default=100000, help="our timed solves (export_graph)")
    p.add_argument("--repeat", type=int, default=7, help="timeit repeats for GTSAM")
    p.add_argument("--min-time", type=float, default=0.2, help="s per timeit repeat")
    p.add_argument("--tol", type=float, default=1e-9)
    p.add_argument("--no-build", action="store_true", help="use the existing example binary")
    p.add_argument("--no-pin", action="store_true", help="do not pin to one core")
    p.add_argument("--json", action="store_true", help="print JSON records instead of a table")
    a = p.parse_args()

    problems = [s.strip() for s in a.problems.split(",") if s.strip()]
    for pr in problems:
        if pr not in DEFAULT_ORDERINGS:
            die(f"unknown problem {pr!r} (inverse or forward)")
    for m in a.models:
        if not os.path.isfile(m):
            die(f"no such model file: {m}")

    if not a.no_build:
        build_example()  # before pinning: the build may use every core
    if not os.path.isfile(EXAMPLE):
        die(f"{EXAMPLE} is missing (run without --no-build)")
    pin = not a.no_pin and shutil.which("taskset") is not None
    if pin:
        os.sched_setaffinity(0, {CORE})  # what `taskset -c 1` does, for this process (GTSAM)

    records = []
    failed = False
    for model in a.models:
        for pr in problems:
            ords = (
                [s.strip() for s in a.orderings.split(",") if s.strip()]
                if a.orderings
                else DEFAULT_ORDERINGS[pr]
            )
            for o in ords:
                data = export(model, pr, o, a.reps, pin)
                diff, scale, ts, tb, wide = compare(data, a.noise, a.repeat, a.min_time)
                # The project's tolerance: 1e-9 absolute, or 1e-10 relative to the largest
                # value for large solutions (as in the Rust reference tests).
                ok = diff <= a.tol or diff <= 0.1 * a.tol * scale
                failed |= not ok
                rec = {
                    "model": os.path.basename(model),
                    "dof": data["dof"],
                    "problem": pr,
                    "ordering": o,
                    "max_diff": diff,
                    "max_abs_x": scale,
                    "rel_diff": diff / scale if scale > 0 else diff,
                    "ok": ok,
                    "ours_ns_per_solve": data["ours_ns_per_solve"],
                    "flops": data["flops"],
                    "gtsam_us_elim_solve": ts * 1e6,
                    "gtsam_us_build_elim_solve": tb * 1e6,
                    "ratio_gtsam_over_ours": ts * 1e9 / data["ours_ns_per_solve"],
                    "factors_over_3_keys": wide,
                    "noise": a.noise,
                    "pinned_core": CORE if pin else None,
                }
                records.append(rec)
                if not a.json:
                    print(
                        f"  done {rec['model']} {pr} {o}: diff {diff:.1e}",
                        file=sys.stderr,
                    )

    if a.json:
        print(json.dumps(records, indent=1))
    else:
        hdr = (
            f"{'model':<20} {'dof':>3} {'problem':<8} {'ordering':<8} {'max diff':>9} {'rel diff':>8} "
            f"{'ours ns/solve':>13} {'GTSAM us e+s':>12} {'GTSAM us b+e+s':>14} "
            f"{'GTSAM/ours':>10}"
        )
        print(hdr)
        print("-" * len(hdr))
        for r in records:
            flag = "" if r["ok"] else "  FAIL"
            print(
                f"{r['model']:<20} {r['dof']:>3} {r['problem']:<8} {r['ordering']:<8} "
                f"{r['max_diff']:>9.1e} {r['rel_diff']:>8.0e} {r['ours_ns_per_solve']:>13.0f} "
                f"{r['gtsam_us_elim_solve']:>12.1f} {r['gtsam_us_build_elim_solve']:>14.1f} "
                f"{r['ratio_gtsam_over_ours']:>9.1f}x{flag}"
            )
        print(
            f"noise model {a.noise}; tol {a.tol:g}; "
            + (f"pinned to core {CORE}" if pin else "not pinned")
        )
    if failed:
        print(f"gtsam_compare: some cases differ by more than {a.tol:g}", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
