"""A script using fgdyn through its type stubs: `mypy --strict` must accept it (tools/test.sh).
It also runs (pytest imports nothing from here; `python tests/python/typed_usage.py` works)."""

import pickle
from pathlib import Path
from typing import Dict, List, Tuple

import numpy as np
import numpy.typing as npt

import fgdyn

MODELS = Path(__file__).resolve().parents[1] / "reference" / "models"


def torques_along(robot: fgdyn.Robot, q: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    qd = np.gradient(q, axis=0)
    qdd = np.gradient(qd, axis=0)
    tau: npt.NDArray[np.float64] = robot.inverse(q, qd, qdd, gravity=[0.0, 0.0, -9.81])
    return tau


def main() -> Tuple[float, int]:
    robot: fgdyn.Robot = fgdyn.Robot.from_file(MODELS / "puma560_std.urdf")
    names: List[str] = robot.joint_names
    info: Dict[str, object] = robot.info()
    q = np.linspace(0.0, 1.0, 50)[:, None] * np.ones((1, robot.nv))
    tau = torques_along(robot, q)
    qdd = robot.forward(q, np.zeros(robot.nv), tau, ordering="aba")
    mask = np.zeros(robot.nv, dtype=bool)
    mask[0] = True
    a, t = robot.hybrid(q[0], q[0], q[0], q[0], mask, method="classic")
    dtau_dq, dtau_dqd, m = robot.inverse_derivatives(q[0], q[0], q[0])
    dqdd_dq, _, minv = robot.forward_derivatives(q, np.zeros(robot.nv), tau)
    _, _, d_known = robot.hybrid_derivatives(q[0], q[0], q[0], q[0], mask, ordering="aba")
    assert dtau_dq.shape == dtau_dqd.shape == m.shape == d_known.shape == (robot.nv, robot.nv)
    assert dqdd_dq.shape == minv.shape == (len(q), robot.nv, robot.nv)
    assert float(np.max(np.abs(m @ minv[0] - np.eye(robot.nv)))) < 1e-9  # M M⁻¹ at q[0]
    shape = (robot.nv, robot.nv)
    bufs = (np.empty(shape), np.empty(shape), np.empty(shape))
    written = robot.inverse_derivatives(q[0], q[0], q[0], out=bufs)
    assert written[2] is bufs[2] and np.array_equal(bufs[2], m)
    plan: fgdyn.Plan = robot.plan("inverse", ordering="rnea")
    svg: str = plan.svg("tree")
    flops: int = plan.flops
    again: fgdyn.Robot = pickle.loads(pickle.dumps(robot))
    try:
        fgdyn.Robot.from_file("missing.urdf")
    except fgdyn.ModelError as e:
        message: str = str(e)
        assert "missing.urdf" in message
    assert len(names) == robot.nv and info["dof"] == robot.nv and again.nq == robot.nq
    assert svg.startswith("<") and a.shape == t.shape == (robot.nv,)
    return float(np.max(np.abs(qdd))), flops


if __name__ == "__main__":
    print(main())
