"""fgdyn: robot dynamics by factor-graph elimination (Xie & Dellaert), from NumPy.

Inverse, forward and hybrid dynamics of URDF/SDFormat robots, one state (arrays of shape
``(n,)``) or a batch (``(B, n)``, solved on every core with the GIL released)::

    import numpy as np, fgdyn
    robot = fgdyn.Robot.from_file("models/puma560_std.urdf")
    tau = robot.inverse(q, qd, qdd)            # like pinocchio.rnea
    qdd = robot.forward(q, qd, tau)            # like pinocchio.aba
    plan = robot.plan("inverse", ordering="rnea")
    plan.flops, plan.width, plan.svg("dag")

The package is a thin layer over the Rust crates (``fgdyn._fgdyn``); see docs/python.md.
"""

from ._fgdyn import ModelError, Plan, Robot, SolveError, __version__

__all__ = ["ModelError", "Plan", "Robot", "SolveError", "__version__"]
