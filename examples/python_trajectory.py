"""Notebook-style example: joint torques of the PUMA 560 along a trajectory, from Python.

    pip install .            # at the repository root (needs a Rust toolchain)
    python examples/python_trajectory.py [--plot torques.png]

Computes tau along a smooth joint trajectory with one batched call (every core, the GIL
released), checks it by forward dynamics, prints the Bayes net the RNEA ordering builds, and
plots tau(t) with matplotlib when it is installed.
"""

import argparse
import time
from pathlib import Path

import numpy as np

import fgdyn

ROOT = Path(__file__).resolve().parents[1]

# %% Load the robot (URDF; the joint order of every vector is robot.joint_names).
robot = fgdyn.Robot.from_file(ROOT / "tests" / "reference" / "models" / "puma560_std.urdf")
print(robot)
print("joints:", robot.joint_names)

# %% A trajectory: 2 s, 1 kHz, each joint a different sinusoid.
t = np.linspace(0.0, 2.0, 2001)
w = np.linspace(1.0, 2.0, robot.nv)
amp = np.linspace(0.8, 0.3, robot.nv)
q = amp * np.sin(np.outer(t, w))
qd = amp * w * np.cos(np.outer(t, w))
qdd = -amp * w**2 * np.sin(np.outer(t, w))

# %% Inverse dynamics of every sample in one call: shape (2001, 6) in, (2001, 6) out.
start = time.perf_counter()
tau = robot.inverse(q, qd, qdd)
elapsed = time.perf_counter() - start
print(f"tau for {len(t)} states in {elapsed * 1e3:.2f} ms ({elapsed / len(t) * 1e9:.0f} ns/state)")
print("peak |tau| per joint [N m]:", np.round(np.max(np.abs(tau), axis=0), 3))

# %% Forward dynamics gives the accelerations back.
err = np.max(np.abs(robot.forward(q, qd, tau) - qdd))
print(f"max |forward(inverse(qdd)) - qdd| = {err:.2e}")

# %% The plan behind it: the paper's RNEA ordering as a Bayes net (plan.svg("dag") in a notebook).
plan = robot.plan("inverse", ordering="rnea")
print(plan)
for c in plan.conditionals[:4]:
    print(f"  {c['frontal']} | {', '.join(c['parents'])}")

# %% Plot (optional).
parser = argparse.ArgumentParser()
parser.add_argument("--plot", metavar="FILE", help="save the plot (default: show it)")
args = parser.parse_args()
try:
    import matplotlib

    if args.plot:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:
    print("matplotlib is not installed: no plot")
else:
    fig, ax = plt.subplots(figsize=(8, 4))
    for j, name in enumerate(robot.joint_names):
        ax.plot(t, tau[:, j], label=name)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("tau [N m]")
    ax.set_title(f"{robot.name}: inverse dynamics along the trajectory (fgdyn)")
    ax.legend(ncol=3)
    fig.tight_layout()
    if args.plot:
        fig.savefig(args.plot)
        print("wrote", args.plot)
    else:
        plt.show()
