"""Call overhead of fgdyn from Python against Pinocchio's Python bindings (pin), PUMA 560;
with --solo12-ff, batches of solo12 with a free-flyer (floating base) instead.

    taskset -c 1 target/pyvenv/bin/python tools/python_bench.py          # one pinned core
    target/pyvenv/bin/python tools/python_bench.py                       # batches on all cores
    target/pyvenv/bin/python tools/python_bench.py --solo12-ff           # floating-base batches

Times (best of several repeats): one robot.inverse(q, qd, qdd) call vs one pin.rnea call; a
batch of 10^4 states in one robot.inverse call vs a Python loop over pin.rnea and vs Pinocchio's
own batch, pin.rneaInParallel on a pin.ModelPool (states as columns; as many threads as cores are
available). Prints the ratios. A benchmark, not a test.
"""

import os
import sys
import timeit
from pathlib import Path

import numpy as np
import pinocchio as pin

import fgdyn

MODELS = Path(__file__).resolve().parents[1] / "tests" / "reference" / "models"
URDF = str(MODELS / "puma560_std.urdf")
B = 10_000


def best(stmt, number, repeat=7):
    return min(timeit.repeat(stmt, number=number, repeat=repeat)) / number


def main():
    robot = fgdyn.Robot.from_file(URDF)
    model = pin.buildModelFromUrdf(URDF)
    data = model.createData()
    rng = np.random.default_rng(0)
    n = robot.nv
    q, qd, qdd = (rng.uniform(-1, 1, (B, n)) for _ in range(3))
    # Same answers first.
    ref = np.array([pin.rnea(model, data, q[k], qd[k], qdd[k]) for k in range(B)])
    ours = robot.inverse(q, qd, qdd)
    assert np.max(np.abs(ours - ref)) < 1e-9 * max(1.0, np.max(np.abs(ref)))
    q0, qd0, qdd0 = q[0].copy(), qd[0].copy(), qdd[0].copy()
    out = np.empty(n)
    single_ours = best(lambda: robot.inverse(q0, qd0, qdd0), 20000)
    single_out = best(lambda: robot.inverse(q0, qd0, qdd0, out=out), 20000)
    single_pin = best(lambda: pin.rnea(model, data, q0, qd0, qdd0), 20000)
    batch_ours = best(lambda: robot.inverse(q, qd, qdd), 20)
    batch_pin = best(lambda: [pin.rnea(model, data, q[k], qd[k], qdd[k]) for k in range(B)], 2, 5)
    # Pinocchio's own batch: one column per state, OpenMP threads over a pool of Data.
    threads = len(os.sched_getaffinity(0))
    pool = pin.ModelPool(model, threads)
    qc, qdc, qddc = (np.asfortranarray(x.T) for x in (q, qd, qdd))
    tau_c = np.asfortranarray(np.empty((n, B)))
    pin.rneaInParallel(threads, pool, qc, qdc, qddc, tau_c)
    assert np.max(np.abs(tau_c.T - ref)) < 1e-9 * max(1.0, np.max(np.abs(ref)))
    batch_par = best(lambda: pin.rneaInParallel(threads, pool, qc, qdc, qddc, tau_c), 20)
    cpu = "AVX-512" if "avx512f" in open("/proc/cpuinfo").read() else "AVX2"
    cores = len(os.sched_getaffinity(0))
    print(f"PUMA 560 ({n} joints), {cpu}, {cores} core(s) available, pin {pin.__version__}")
    print(f"single call:  fgdyn {single_ours * 1e6:.3f} us (out= {single_out * 1e6:.3f} us), "
          f"pin.rnea {single_pin * 1e6:.3f} us, ratio fgdyn/pin {single_ours / single_pin:.2f}")
    print(f"batch of {B}: fgdyn {batch_ours * 1e3:.3f} ms ({batch_ours / B * 1e9:.0f} ns/state), "
          f"Python loop over pin.rnea {batch_pin * 1e3:.1f} ms ({batch_pin / B * 1e9:.0f} ns/state), "
          f"speed-up {batch_pin / batch_ours:.1f}x")
    print(f"batch of {B}: pin.rneaInParallel ({threads} thread(s)) {batch_par * 1e3:.3f} ms "
          f"({batch_par / B * 1e9:.0f} ns/state), fgdyn/pin ratio {batch_ours / batch_par:.2f}")


def floating():
    """solo12 with a free-flyer: a batch of 10^4 random states (unit quaternions) in one
    robot.inverse / robot.forward call against a Python loop over pin.rnea / pin.aba with
    Pinocchio's JointModelFreeFlyer."""
    urdf = str(MODELS / "solo12.urdf")
    robot = fgdyn.Robot.from_file(urdf, floating_base=True)
    model = pin.buildModelFromUrdf(urdf, pin.JointModelFreeFlyer())
    data = model.createData()
    rng = np.random.default_rng(0)
    q = np.empty((B, robot.nq))
    q[:, :3] = rng.uniform(-0.5, 0.5, (B, 3))
    quat = rng.normal(size=(B, 4))
    q[:, 3:7] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    q[:, 7:] = rng.uniform(-2, 2, (B, robot.nq - 7))
    qd, qdd, tau = (rng.uniform(-1, 1, (B, robot.nv)) for _ in range(3))
    ref = np.array([pin.rnea(model, data, q[k], qd[k], qdd[k]) for k in range(B)])
    ours = robot.inverse(q, qd, qdd)
    assert np.max(np.abs(ours - ref)) < 1e-9 * max(1.0, np.max(np.abs(ref)))
    ref = np.array([pin.aba(model, data, q[k], qd[k], tau[k]) for k in range(B)])
    ours = robot.forward(q, qd, tau)
    assert np.max(np.abs(ours - ref)) < 1e-9 * max(1.0, np.max(np.abs(ref)))
    inv = best(lambda: robot.inverse(q, qd, qdd), 20)
    fwd = best(lambda: robot.forward(q, qd, tau), 20)
    pin_inv = best(lambda: [pin.rnea(model, data, q[k], qd[k], qdd[k]) for k in range(B)], 2, 5)
    pin_fwd = best(lambda: [pin.aba(model, data, q[k], qd[k], tau[k]) for k in range(B)], 2, 5)
    cpu = "AVX-512" if "avx512f" in open("/proc/cpuinfo").read() else "AVX2"
    cores = len(os.sched_getaffinity(0))
    print(f"solo12 free-flyer (nq {robot.nq}, nv {robot.nv}), {cpu}, {cores} core(s), "
          f"pin {pin.__version__}, fgdyn from {Path(fgdyn.__file__).parent}")
    for what, ours, theirs in [("inverse / pin.rnea", inv, pin_inv), ("forward / pin.aba", fwd, pin_fwd)]:
        print(f"batch of {B}, {what}: fgdyn {ours * 1e3:.3f} ms ({ours / B * 1e9:.0f} ns/state), "
              f"Python loop {theirs * 1e3:.1f} ms ({theirs / B * 1e9:.0f} ns/state), "
              f"speed-up {theirs / ours:.1f}x")


if __name__ == "__main__":
    if "--solo12-ff" in sys.argv[1:]:
        floating()
    else:
        main()
