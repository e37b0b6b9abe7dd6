#!/usr/bin/env python3
"""Sanity-check every models/*.urdf with Pinocchio (pip package `pin`).

    python3 tools/check_models.py [--seed N] [files...]

For each model: DoF, joint names in Pinocchio's order, total mass, per-link inertia checks
(PSD, triangle inequality), and RNEA / ABA / CRBA at a seeded random state to show the dynamics
are well-posed (ABA finite, M symmetric positive definite, ABA(RNEA(a)) == a).
Gravity (0, 0, -9.81), fixed base. Exits non-zero if a model fails a hard check.
"""
import argparse
import glob
import os
import sys

import numpy as np
import pinocchio as pin

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def check(path, rng):
    model = pin.buildModelFromUrdf(path)
    model.gravity.linear = np.array([0.0, 0.0, -9.81])
    data = model.createData()
    names = [model.names[j] for j in range(1, model.njoints)]
    total_mass = sum(model.inertias[j].mass for j in range(1, model.njoints))
    print(f"== {os.path.relpath(path, ROOT)}: nq={model.nq} nv={model.nv} "
          f"total mass={total_mass:.6g} kg")
    print("   joints (Pinocchio order):", " ".join(names))

    ok = True
    for j in range(1, model.njoints):
        Y = model.inertias[j]
        ev = np.sort(np.linalg.eigvalsh(Y.inertia))
        if Y.mass < 0 or ev[0] < -1e-12:
            print(f"   FAIL body of {names[j - 1]}: mass {Y.mass}, inertia eigenvalues {ev}")
            ok = False
        elif ev[0] + ev[1] < ev[2] - 1e-12:
            print(f"   note: body of {names[j - 1]} (m={Y.mass:g}): principal inertias "
                  f"{np.round(ev, 6).tolist()} violate the triangle inequality")

    lo = np.where(np.isfinite(model.lowerPositionLimit), model.lowerPositionLimit, -np.pi)
    hi = np.where(np.isfinite(model.upperPositionLimit), model.upperPositionLimit, np.pi)
    q = rng.uniform(lo, hi)
    v = rng.uniform(-1.0, 1.0, model.nv)
    a = rng.uniform(-1.0, 1.0, model.nv)

    tau = pin.rnea(model, data, q, v, a).copy()
    ddq = pin.aba(model, data, q, v, tau).copy()
    M = pin.crba(model, data, q).copy()
    M = np.triu(M) + np.triu(M, 1).T
    g = pin.computeGeneralizedGravity(model, data, q).copy()
    eig = np.linalg.eigvalsh(M)
    roundtrip = np.abs(ddq - a).max()
    print("   q   =", np.array2string(q, precision=4, max_line_width=200))
    print("   tau = rnea(q, v, a) =", np.array2string(tau, precision=4, max_line_width=200))
    print("   g(q) =", np.array2string(g, precision=4, max_line_width=200))
    print(f"   aba finite: {bool(np.all(np.isfinite(ddq)))}, |aba(q,v,rnea(q,v,a)) - a|_inf = "
          f"{roundtrip:.2e}")
    print(f"   M: eig min {eig[0]:.4g}, max {eig[-1]:.4g}, cond {eig[-1] / eig[0]:.3g}, "
          f"positive definite: {bool(eig[0] > 0)}")
    if not (np.all(np.isfinite(ddq)) and eig[0] > 0 and roundtrip < 1e-8):
        print("   FAIL: dynamics not well-posed")
        ok = False
    return ok


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("files", nargs="*")
    args = ap.parse_args()
    files = args.files or sorted(glob.glob(os.path.join(ROOT, "models", "*.urdf")))
    print(f"pinocchio {pin.__version__}, gravity (0, 0, -9.81), seed {args.seed}")
    rng = np.random.default_rng(args.seed)
    ok = all([check(f, rng) for f in files])
    print("all models OK" if ok else "SOME MODELS FAILED")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
