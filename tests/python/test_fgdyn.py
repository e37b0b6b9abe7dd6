"""The Python package against the shared references (tests/reference: Pinocchio's values) and
against Pinocchio itself (the `pin` pip package) on the same states.

Run by tools/test.sh (README's test command) in a virtual environment with the package
installed by `pip install .`.
"""

import json
import pickle
import threading
from pathlib import Path

import numpy as np
import pytest

import fgdyn

REF = Path(__file__).resolve().parents[1] / "reference"
MODELS = REF / "models"
TREES = ["planar_rr", "puma560_std", "ur5", "panda", "talos_reduced"]
TOL = 1e-9


def load_ref(name):
    return json.loads((REF / f"{name}.json").read_text())


def robot_of(name):
    return fgdyn.Robot.from_file(MODELS / f"{name}.urdf")


def reorder(robot, ref):
    """Indices into the reference vectors for the robot's joint order (matched by name)."""
    assert sorted(robot.joint_names) == sorted(ref["joint_names"])
    return np.array([ref["joint_names"].index(j) for j in robot.joint_names])


def close(a, b, tol=TOL):
    a, b = np.asarray(a), np.asarray(b)
    scale = max(1.0, float(np.max(np.abs(b))))
    err = float(np.max(np.abs(a - b))) / scale
    assert err <= tol, f"max relative error {err:.3e} > {tol}"


def cases(name):
    ref = load_ref(name)
    robot = robot_of(name)
    p = reorder(robot, ref)
    return robot, p, ref["cases"]


@pytest.mark.parametrize("name", TREES)
@pytest.mark.parametrize("method", ["graph", "classic"])
def test_reference_single(name, method):
    robot, p, cs = cases(name)
    for c in cs:
        q, v, a = (np.array(c[k])[p] for k in ("q", "v", "a"))
        close(robot.inverse(q, v, a, method=method), np.array(c["tau_rnea"])[p])
        tau = np.array(c["tau"])[p]
        close(robot.forward(q, v, tau, method=method), np.array(c["a_aba"])[p])
        h = c["hybrid"]
        known = np.isin(p, h["acc_known_idx"])
        qdd = np.array(h["a_full"])[p]
        tau_in = np.array(h["tau_full"])[p]
        # Unknown slots are not read: fill them with NaN to prove it.
        qdd_in = np.where(known, qdd, np.nan)
        tau_in = np.where(known, np.nan, tau_in)
        a_out, t_out = robot.hybrid(q, v, qdd_in, tau_in, known, method=method)
        close(a_out, qdd)
        close(t_out, np.array(h["tau_full"])[p])


@pytest.mark.parametrize("name", TREES)
def test_reference_batch_equals_single(name):
    robot, p, cs = cases(name)
    q = np.array([np.array(c["q"])[p] for c in cs])
    v = np.array([np.array(c["v"])[p] for c in cs])
    a = np.array([np.array(c["a"])[p] for c in cs])
    tau_ref = np.array([np.array(c["tau_rnea"])[p] for c in cs])
    # 10 reference states, repeated to 37 (several lane groups and a partial one).
    idx = np.arange(37) % len(cs)
    tau = robot.inverse(q[idx], v[idx], a[idx])
    assert tau.shape == (37, robot.nv)
    close(tau, tau_ref[idx])
    single = np.array([robot.inverse(q[k], v[k], a[k]) for k in idx])
    assert np.max(np.abs(tau - single)) <= 1e-10 * max(1.0, np.max(np.abs(single)))
    qdd = robot.forward(q[idx], v[idx], tau)
    close(qdd, a[idx], 1e-8)
    # out= buffers are written and returned.
    buf = np.empty_like(tau)
    res = robot.inverse(q[idx], v[idx], a[idx], out=buf)
    assert res is buf and np.array_equal(buf, tau)
    # Fortran-ordered and strided inputs are read in logical order.
    close(robot.inverse(np.asfortranarray(q[idx]), v[idx], a[idx]), tau, 1e-15)
    qq = np.zeros((37, 2 * robot.nv))
    qq[:, ::2] = q[idx]
    close(robot.inverse(qq[:, ::2], v[idx], a[idx]), tau, 1e-15)
    # 1-D arguments broadcast over the batch.
    zeros = np.zeros(robot.nv)
    close(robot.inverse(q, zeros, zeros), [robot.inverse(x, zeros, zeros) for x in q], 1e-12)


def test_every_ordering_agrees():
    robot, p, cs = cases("ur5")
    c = cs[3]
    q, v, a = (np.array(c[k])[p] for k in ("q", "v", "a"))
    for o in ["rnea", "crba", "aba", "natural", "colamd", "amd", "nd", "md"]:
        close(robot.inverse(q, v, a, ordering=o), np.array(c["tau_rnea"])[p])
        close(robot.forward(q, v, np.array(c["tau"])[p], ordering=o), np.array(c["a_aba"])[p], 1e-8)


def test_gravity_and_external_wrenches():
    """tau = g(q) - J^T f identities: a wrench on the tip equals gravity of an added mass."""
    robot = robot_of("planar_rr")
    info = robot.info()
    tip = info["bodies"][-1]["name"]
    q = np.array([0.3, -0.7])
    z = np.zeros(2)
    no_g = robot.inverse(q, z, z, gravity=[0, 0, 0])
    assert np.allclose(no_g, 0, atol=1e-14)
    # A pure moment about the joint axis (y) on the last link is felt by both joints.
    m = 2.5
    t = robot.inverse(q, z, z, gravity=[0, 0, 0], external_wrenches={tip: [0, 0, 0, 0, m, 0]})
    close(t, [-m, -m], 1e-12)
    # The same wrench given in world axes about the world origin (a moment is frame-free
    # in direction for rotations about y here).
    t_world = robot.inverse(
        q, z, z, gravity=[0, 0, 0], external_wrenches={tip: ([0, 0, 0, 0, m, 0], "world")}
    )
    close(t_world, t, 1e-12)
    # Batched wrenches: one per state.
    w = np.array([[0, 0, 0, 0, m, 0], [0, 0, 0, 0, -m, 0]], float)
    tb = robot.inverse(np.stack([q, q]), z, z, gravity=[0, 0, 0], external_wrenches={tip: w})
    close(tb, [[-m, -m], [m, m]], 1e-12)


def test_against_pinocchio():
    pin = pytest.importorskip("pinocchio")
    rng = np.random.default_rng(7)
    for name in ["puma560_std", "ur5", "panda", "talos_reduced"]:
        path = str(MODELS / f"{name}.urdf")
        model = pin.buildModelFromUrdf(path)
        data = model.createData()
        robot = fgdyn.Robot.from_file(path)
        names = [model.names[i] for i in range(1, model.njoints)]
        assert names == robot.joint_names
        n = robot.nv
        q = rng.uniform(-np.pi, np.pi, (16, n))
        v = rng.normal(size=(16, n))
        a = rng.normal(size=(16, n))
        ref = np.array([pin.rnea(model, data, q[k], v[k], a[k]) for k in range(16)])
        close(robot.inverse(q, v, a), ref)
        tau = rng.normal(size=(16, n))
        ref_a = np.array([pin.aba(model, data, q[k], v[k], tau[k]) for k in range(16)])
        close(robot.forward(q, v, tau), ref_a, 1e-8 if name == "talos_reduced" else TOL)


def test_closed_loop_fourbar():
    ref = load_ref("fourbar")
    urdf = fgdyn.Robot.from_file(MODELS / "fourbar_tree.urdf", loops=MODELS / "fourbar_loop.json")
    sdf = fgdyn.Robot.from_file(MODELS / "fourbar.sdf")
    for robot in (urdf, sdf):
        assert robot.joint_names == ref["joint_names"]
        assert robot.loop_joint_names == ["jC"]
        info = robot.info()
        assert info["mobility"] == 1 and info["loop_joints"][0]["name"] == "jC"
        for c in ref["cases"]:
            q, v = np.array(c["q"]), np.array(c["v"])
            f = c["forward"]
            close(robot.forward(q, v, f["tau"]), f["a"])
            inv = c["inverse"]
            tau = robot.inverse(q, v, inv["a"])
            if robot is urdf:
                # The loop description actuates jA only (jB, jD passive: effort limit 0).
                expected = np.zeros(3)
                expected[inv["actuated_idx"]] = inv["tau_actuated"]
                close(tau, expected)
            else:
                # The SDF names no actuation: every tree joint is actuated, the torques are the
                # minimum-norm ones; forward dynamics under them gives the accelerations back.
                close(robot.forward(q, v, tau), inv["a"], 1e-8)
        # A batch of consistent states.
        q = np.array([c["q"] for c in ref["cases"]])
        v = np.array([c["v"] for c in ref["cases"]])
        t = np.array([c["forward"]["tau"] for c in ref["cases"]])
        close(robot.forward(q, v, t), [c["forward"]["a"] for c in ref["cases"]])
        plan = robot.plan("forward")
        assert plan.ordering_name == "colamd" and plan.flops > 0
        assert plan.svg("graph").startswith("<svg") or "<svg" in plan.svg("graph")
        with pytest.raises(ValueError, match="for trees"):
            robot.plan("forward", ordering="aba")


def test_plan_object(tmp_path):
    robot = robot_of("puma560_std")
    plan = robot.plan("inverse", ordering="rnea")
    assert plan.compiled and plan.problem == "inverse" and plan.ordering_name == "rnea"
    assert plan.flops > 0 and plan.width >= 1
    assert len(plan.conditionals) == len(plan.ordering) == 3 * robot.nv
    assert plan.conditionals[0]["frontal"] == plan.ordering[0]
    for kind in ["graph", "matrix", "filled", "dag", "tree"]:
        assert "<svg" in plan.svg(kind)
        assert "graph" in plan.dot(kind) or "digraph" in plan.dot(kind)
    assert plan._repr_svg_() == plan.svg("dag")
    assert plan.algorithm().startswith("Algorithm: inverse dynamics")
    assert f"{plan.flops} flops" in plan.algorithm()
    with pytest.raises(ValueError, match="kind"):
        plan.svg("nope")
    ref = load_ref("puma560_std")
    c = ref["cases"][0]
    close(plan.solve(c["q"], c["v"], c["a"]), c["tau_rnea"])
    h = plan_h = robot.plan("hybrid", known_qdd=[True, False, True, False, True, False])
    assert list(h.known_qdd) == [True, False, True, False, True, False]
    a, t = plan_h.solve(c["q"], c["v"], c["a"], c["tau"])
    close(robot.inverse(c["q"], c["v"], a), t)
    # A custom ordering by variable names (the rnea one, spelled out).
    custom = robot.plan("inverse", ordering=plan.ordering)
    assert custom.ordering == plan.ordering and custom.ordering_name == "custom"
    out = tmp_path / "report.html"
    robot.explain(out, "forward")
    text = out.read_text()
    assert text.startswith("<!DOCTYPE html>") or "<html" in text[:200]


def test_pickle_round_trip():
    robot = robot_of("ur5")
    plan = robot.plan("hybrid", ordering="crba", known_qdd=[True] * 3 + [False] * 3)
    r2, p2 = pickle.loads(pickle.dumps((robot, plan)))
    assert r2.joint_names == robot.joint_names and r2.info() == robot.info()
    assert p2.ordering == plan.ordering and p2.ordering_name == "crba"
    assert list(p2.known_qdd) == list(plan.known_qdd)
    q = np.linspace(-1, 1, 6)
    assert np.array_equal(r2.inverse(q, q, q), robot.inverse(q, q, q))
    loop = fgdyn.Robot.from_file(MODELS / "fourbar_tree.urdf", loops=MODELS / "fourbar_loop.json")
    assert pickle.loads(pickle.dumps(loop)).loop_joint_names == ["jC"]


def test_threads_share_a_robot():
    robot = robot_of("panda")
    rng = np.random.default_rng(1)
    q, v, a = (rng.normal(size=(500, robot.nv)) for _ in range(3))
    expected = robot.inverse(q, v, a)
    results = {}

    def work(k):
        out = []
        for _ in range(5):
            out.append(robot.inverse(q, v, a))
            out.append(robot.inverse(q[k], v[k], a[k])[None, :])
        results[k] = out

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for k, out in results.items():
        for r in out:
            if r.shape[0] == 500:
                assert np.array_equal(r, expected)  # every batch gives the same bits
            else:  # a single solve: equal to the lanes' result up to rounding
                assert np.allclose(r[0], expected[k], rtol=1e-12, atol=1e-12)


def test_errors():
    robot = robot_of("puma560_std")
    z = np.zeros(6)
    with pytest.raises(ValueError, match=r"qd: expected shape \(6,\) or \(B, 6\)"):
        robot.inverse(z, np.zeros(5), z)
    with pytest.raises(ValueError, match=r'qdd\[2\] \(joint "[^"]+"\) is not finite: (?i:nan)'):
        robot.inverse(z, z, [0, 0, np.nan, 0, 0, 0])
    with pytest.raises(ValueError, match=r"q\[1, 4\]"):
        robot.inverse(np.array([z, [0, 0, 0, 0, np.inf, 0]]), z, z)
    with pytest.raises(ValueError, match="batches must have the same length"):
        robot.inverse(np.zeros((3, 6)), np.zeros((4, 6)), z)
    with pytest.raises(TypeError, match="q: expected an array"):
        robot.inverse("abc", z, z)
    with pytest.raises(ValueError, match="gravity"):
        robot.inverse(z, z, z, gravity=[0, 0])
    with pytest.raises(ValueError, match='has no link named "nope"'):
        robot.inverse(z, z, z, external_wrenches={"nope": np.zeros(6)})
    with pytest.raises(ValueError, match="ordering"):
        robot.inverse(z, z, z, ordering="fastest")
    with pytest.raises(ValueError, match="method"):
        robot.inverse(z, z, z, method="magic")
    with pytest.raises(ValueError, match=r"out: expected shape \[6\]"):
        robot.inverse(z, z, z, out=np.zeros(5))
    with pytest.raises(ValueError, match="qdd_known"):
        robot.hybrid(z, z, z, z, [True, False])
    assert issubclass(fgdyn.SolveError, ValueError)
    with pytest.raises(fgdyn.ModelError) as e:
        fgdyn.Robot.from_file(MODELS / "nope.urdf")
    assert "nope.urdf" in str(e.value) and isinstance(e.value, ValueError)


def test_model_error_names_file_and_element(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text(
        '<robot name="r"><link name="a"/><link name="b"/>'
        '<joint name="j" type="revolute"><parent link="a"/><child link="c"/>'
        '<axis xyz="0 0 1"/></joint></robot>'
    )
    with pytest.raises(fgdyn.ModelError) as e:
        fgdyn.Robot.from_file(bad)
    msg = str(e.value)
    assert "bad.urdf" in msg and 'joint "j"' in msg, msg
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='r'><link name='a'>")
    with pytest.raises(fgdyn.ModelError, match="broken.urdf: malformed XML"):
        fgdyn.Robot.from_file(broken)


def test_solve_error(tmp_path):
    """Forward dynamics of a joint moving nothing with mass is singular: a SolveError."""
    urdf = tmp_path / "massless.urdf"
    urdf.write_text(
        '<robot name="m"><link name="base"/><link name="l1"/>'
        '<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>'
        '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        "</robot>"
    )
    robot = fgdyn.Robot.from_file(urdf)
    with pytest.raises(fgdyn.SolveError, match="j1|qdd"):
        robot.forward([0.0], [0.0], [1.0])
    with pytest.raises(fgdyn.SolveError, match="state 0"):
        robot.forward(np.zeros((9, 1)), np.zeros((9, 1)), np.ones((9, 1)))
    assert np.allclose(robot.inverse([0.0], [0.0], [1.0]), 0.0)


def test_info_matches_cli_fields():
    robot = robot_of("panda")
    info = robot.info()
    assert info["dof"] == robot.nv == robot.nq == 9
    assert [j["name"] for j in info["joints"]] == robot.joint_names
    assert info["robot"] == robot.name
    assert abs(info["total_mass"] - sum(l["mass"] for l in info["links"])) < 1e-9


# A robot made (and used for a batch, starting its worker threads) before a fork.
_FORKED = {}


def _forked_batch(seed):
    robot = _FORKED["robot"]
    q = np.random.default_rng(seed).normal(size=(64, robot.nv))
    return robot.inverse(q, q, q)


def test_fork_and_process_pools():
    import multiprocessing as mp

    robot = robot_of("ur5")
    _FORKED["robot"] = robot
    q = np.random.default_rng(3).normal(size=(64, robot.nv))
    expected = robot.inverse(q, q, q)
    if "fork" in mp.get_all_start_methods():
        with mp.get_context("fork").Pool(2) as pool:
            for r in pool.map(_forked_batch, [3, 3]):
                assert np.array_equal(r, expected)
    # Pickled robots (spawn, Dask, Ray) rebuild themselves from the model text.
    with mp.get_context("spawn").Pool(1) as pool:
        r = pool.apply(fgdyn.Robot.inverse, (robot, q, q, q))
        assert np.array_equal(r, expected)
        clone = pool.apply(pickle.loads, (pickle.dumps(robot),))
        assert clone.joint_names == robot.joint_names


@pytest.mark.parametrize("name,urdf", [("solo12_ff", "solo12"), ("g1_ff", "g1_29dof")])
@pytest.mark.parametrize("method", ["graph", "classic"])
def test_floating_base_against_pinocchio(name, urdf, method):
    """floating_base=True: Pinocchio's free-flyer layout (root first, q = [x y z qx qy qz qw],
    v = [v; w] in the base frame), inverse, forward and the reference's hybrid split."""
    ref = load_ref(name)
    robot = fgdyn.Robot.from_file(MODELS / f"{urdf}.urdf", floating_base=True)
    assert robot.joint_names == ref["joint_names"]
    assert (robot.nq, robot.nv) == (ref["nq"], ref["nv"])
    for c in ref["cases"]:
        q, v, a, tau = (np.array(c[k]) for k in ("q", "v", "a", "tau"))
        close(robot.inverse(q, v, a, method=method), c["tau_rnea"])
        close(robot.forward(q, v, tau, method=method), c["a_aba"])
        hy = c["hybrid"]
        mask = np.zeros(robot.nv, dtype=bool)
        mask[hy["acc_known_idx"]] = True
        qdd, t = robot.hybrid(q, v, hy["a_full"], hy["tau_full"], mask, method=method)
        close(qdd, hy["a_full"])
        close(t, hy["tau_full"])


def test_floating_base_batches_pickling_and_errors():
    ref = load_ref("solo12_ff")
    robot = fgdyn.Robot.from_file(MODELS / "solo12.urdf", floating_base=True)
    q = np.array([c["q"] for c in ref["cases"]])
    v = np.array([c["v"] for c in ref["cases"]])
    a = np.array([c["a"] for c in ref["cases"]])
    tau = robot.inverse(q, v, a, ordering="nd")
    assert tau.shape == (len(ref["cases"]), 18)
    for k, c in enumerate(ref["cases"]):
        close(tau[k], c["tau_rnea"])
    back = pickle.loads(pickle.dumps(robot))
    assert back.nq == 19
    close(back.forward(q[0], v[0], tau[0]), a[0])
    # A plan solves nv-long vectors too (the root's 6 entries first).
    plan = robot.plan("forward", ordering="aba")
    close(plan.solve(q[0], v[0], tau=tau[0]), a[0])
    close(plan.solve(q, v, tau=tau)[1], a[1])
    bad = q[0].copy()
    bad[6] *= 1.01
    with pytest.raises(ValueError, match="not a unit quaternion"):
        robot.inverse(bad, v[0], a[0])
    with pytest.raises(ValueError, match=r"shape \(19,\)"):
        robot.inverse(q[0][:18], v[0], a[0])
    mask = np.zeros(18, dtype=bool)
    mask[2] = True
    with pytest.raises(ValueError, match="root joint"):
        robot.hybrid(q[0], v[0], a[0], tau[0], mask)
    # A wrench on the base (a link fixed to the root link) moves the base.
    w = {"base_link": [0.0, 0.0, 10.0, 0.0, 0.0, 0.0]}
    free = robot.forward(q[0], v[0], np.zeros(18))
    pushed = robot.forward(q[0], v[0], np.zeros(18), external_wrenches=w)
    assert abs(pushed[2] - free[2]) > 1e-3
    close(robot.forward(q[0], v[0], np.zeros(18), external_wrenches=w, method="classic"), pushed)


@pytest.mark.parametrize("name,urdf", [("solo12_contacts", "solo12"), ("g1_contacts", "g1_29dof")])
@pytest.mark.parametrize("method", ["graph", "classic"])
def test_contacts_against_pinocchio(name, urdf, method):
    """forward_contacts = Pinocchio's constraintDynamics, inverse_contacts = minimum-norm
    wrenches (point forces in world axes, 6d wrenches [m; f] in link axes = Pinocchio's [f; m])."""
    ref = load_ref(name)
    robot = fgdyn.Robot.from_file(MODELS / f"{urdf}.urdf", floating_base=True)
    contacts = [
        {"link": c["link"], "type": c["type"], "frame": "world" if c["type"] == "point" else "link"}
        for c in ref["contacts"]
    ]

    def ours(wrenches):
        out = []
        for c, w in zip(ref["contacts"], wrenches):
            out.extend(w if c["type"] == "point" else np.concatenate([w[3:], w[:3]]))
        return np.array(out)

    for c in ref["cases"]:
        fw, iv = c["forward"], c["inverse"]
        tau = np.concatenate([np.zeros(6), fw["tau"]])
        qdd, w = robot.forward_contacts(c["q"], c["v"], tau, contacts, method=method)
        close(qdd, fw["a"])
        close(ours(w), fw["lam"])
        t, w = robot.inverse_contacts(c["q"], c["v"], iv["a"], contacts, method=method)
        close(t[6:], iv["tau"])
        assert np.all(t[:6] == 0.0)
        close(ours(w), iv["lam"])
    with pytest.raises(ValueError, match="no link named"):
        robot.forward_contacts(c["q"], c["v"], tau, [{"link": "nope", "type": "point"}])


def close_matrix(a, b, tol=TOL):
    """Max error relative to the reference matrix's largest entry."""
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape, f"shape {a.shape} != {b.shape}"
    err = float(np.max(np.abs(a - b))) / float(np.max(np.abs(b)))
    assert err <= tol, f"max error relative to the largest entry {err:.3e} > {tol}"


@pytest.mark.parametrize(
    "name,urdf,floating",
    [("ur5", "ur5", False), ("panda", "panda", False), ("solo12_ff", "solo12", True)],
)
def test_derivatives_against_reference(name, urdf, floating):
    """inverse_derivatives / forward_derivatives against Pinocchio's computeRNEADerivatives /
    computeABADerivatives (tests/reference/*_derivatives.json; a free-flyer's q columns in the
    tangent space), one state at a time and as one batch."""
    ref = load_ref(f"{name}_derivatives")
    robot = fgdyn.Robot.from_file(MODELS / f"{urdf}.urdf", floating_base=floating)
    assert (robot.nq, robot.nv) == (ref["nq"], ref["nv"])
    if floating:
        assert robot.joint_names == ref["joint_names"]
        p = pv = np.arange(robot.nv)
        pq = np.arange(robot.nq)
    else:
        p = reorder(robot, ref)
        pv = pq = p
    keys = {
        "inverse": ("dtau_dq", "dtau_dv", "dtau_da"),
        "forward": ("ddq_dq", "ddq_dv", "ddq_dtau"),
    }
    cs = ref["cases"]
    q = np.array([np.array(c["q"])[pq] for c in cs])
    v = np.array([np.array(c["v"])[pv] for c in cs])
    a = np.array([np.array(c["a"])[pv] for c in cs])
    tau = np.array([np.array(c["tau"])[pv] for c in cs])
    batch = {
        "inverse": robot.inverse_derivatives(q, v, a),
        "forward": robot.forward_derivatives(q, v, tau),
    }
    for k, c in enumerate(cs):
        single = {
            "inverse": robot.inverse_derivatives(q[k], v[k], a[k]),
            "forward": robot.forward_derivatives(q[k], v[k], tau[k]),
        }
        for problem, names in keys.items():
            for got, many, key in zip(single[problem], batch[problem], names):
                expected = np.array(c[key])[np.ix_(pv, pv)]
                assert got.shape == (robot.nv, robot.nv)
                close_matrix(got, expected)
                # The batch's value solves run eight states at a time on the lanes: the same
                # operations, rounded differently.
                close_matrix(many[k], got, 1e-11)


@pytest.mark.parametrize("urdf,floating", [("panda", False), ("solo12", True)])
def test_derivative_batches_equal_single_calls(urdf, floating):
    """A batch of 21 states (threads, eight at a time through the lanes) gives each state's
    single-call Jacobians to rounding, for inverse, forward and hybrid dynamics; a bad state
    is reported by its index."""
    robot = fgdyn.Robot.from_file(MODELS / f"{urdf}.urdf", floating_base=floating)
    rng = np.random.default_rng(7)
    b, n = 21, robot.nv
    q = rng.uniform(-2, 2, (b, robot.nq))
    if floating:
        q[:, 3:7] /= np.linalg.norm(q[:, 3:7], axis=1, keepdims=True)
    v, a, tau = (rng.normal(size=(b, n)) for _ in range(3))
    known = np.arange(n) % 3 != 1
    if floating:
        known[:6] = True  # the root joint's q̈ given (its six entries one choice)
    calls = {
        "inverse": lambda *x: robot.inverse_derivatives(x[0], x[1], x[2]),
        "forward": lambda *x: robot.forward_derivatives(x[0], x[1], x[3]),
        "hybrid": lambda *x: robot.hybrid_derivatives(x[0], x[1], x[2], x[3], known),
    }
    for name, call in calls.items():
        many = call(q, v, a, tau)
        for k in range(b):
            for m_, g_ in zip(many, call(q[k], v[k], a[k], tau[k])):
                assert m_.shape == (b, n, n)
                close_matrix(m_[k], g_, 1e-11)
        bad = v.copy()
        bad[13, 0] = 1e200
        with pytest.raises(Exception, match="state 13"):
            call(q, bad, a, tau)


def pin_derivatives(pin, model, q, v, a, tau):
    data = model.createData()
    rnea = [np.array(m, copy=True) for m in pin.computeRNEADerivatives(model, data, q, v, a)]
    data = model.createData()
    aba = [np.array(m, copy=True) for m in pin.computeABADerivatives(model, data, q, v, tau)]
    # M and M⁻¹ may be stored upper-triangular only.
    for m in (rnea, aba):
        m[2] = np.triu(m[2]) + np.triu(m[2], 1).T
    return rnea, aba


@pytest.mark.parametrize("name", ["puma560_std", "ur5"])
def test_derivatives_against_pinocchio(name):
    pin = pytest.importorskip("pinocchio")
    path = str(MODELS / f"{name}.urdf")
    model = pin.buildModelFromUrdf(path)
    robot = fgdyn.Robot.from_file(path)
    assert [model.names[i] for i in range(1, model.njoints)] == robot.joint_names
    rng = np.random.default_rng(16)
    n, b = robot.nv, 8
    q = rng.uniform(-np.pi, np.pi, (b, n))
    v, a, tau = (rng.normal(size=(b, n)) for _ in range(3))
    inv = robot.inverse_derivatives(q, v, a)
    fwd = robot.forward_derivatives(q, v, tau, ordering="crba")
    for k in range(b):
        rnea, aba = pin_derivatives(pin, model, q[k], v[k], a[k], tau[k])
        for got, expected in zip(inv, rnea):
            close_matrix(got[k], expected)
        for got, expected in zip(fwd, aba):
            close_matrix(got[k], expected)
    # Another gravity changes the derivatives as in Pinocchio.
    g = np.array([0.3, -1.0, -9.0])
    model.gravity.linear = g
    rnea, _ = pin_derivatives(pin, model, q[0], v[0], a[0], tau[0])
    for got, expected in zip(robot.inverse_derivatives(q[0], v[0], a[0], gravity=g), rnea):
        close_matrix(got, expected)


def hybrid_block_formula(dq, dv, M, known):
    """The Jacobians of the hybrid solved values from inverse dynamics' (at the full state)."""
    n = len(known)
    K, U = np.flatnonzero(known), np.flatnonzero(~known)
    Muu_inv = np.linalg.inv(M[np.ix_(U, U)])
    expected = []
    for d in (dq, dv):
        e = np.zeros((n, n))
        e[U] = -Muu_inv @ d[U]
        e[K] = d[K] + M[np.ix_(K, U)] @ e[U]
        expected.append(e)
    e = np.zeros((n, n))
    e[np.ix_(U, K)] = -Muu_inv @ M[np.ix_(U, K)]
    e[np.ix_(K, K)] = M[np.ix_(K, K)] + M[np.ix_(K, U)] @ e[np.ix_(U, K)]
    e[np.ix_(U, U)] = Muu_inv
    e[np.ix_(K, U)] = M[np.ix_(K, U)] @ Muu_inv
    expected.append(e)
    return expected


def test_hybrid_derivatives():
    """hybrid_derivatives against the block formula on Pinocchio's inverse-dynamics derivatives
    (M q̈ + h = τ with q̈ given on K, τ on U: ∂q̈_U = M_UU⁻¹ (∂τ_U − ∂RNEA_U), ∂τ_K = ∂RNEA_K +
    M_KU ∂q̈_U), against central differences of `hybrid`, and the two pure cases."""
    pin = pytest.importorskip("pinocchio")
    path = str(MODELS / "ur5.urdf")
    model = pin.buildModelFromUrdf(path)
    robot = fgdyn.Robot.from_file(path)
    n = robot.nv
    rng = np.random.default_rng(3)
    q = rng.uniform(-2, 2, n)
    v, a, tau = (rng.normal(size=n) for _ in range(3))
    known = np.array([True, False, True, False, False, True])
    qdd, t = robot.hybrid(q, v, a, tau, known)
    # The full state: q̈ given on K, solved on U.
    rnea, _ = pin_derivatives(pin, model, q, v, qdd, tau)
    expected = hybrid_block_formula(*rnea, known)
    got = robot.hybrid_derivatives(q, v, a, tau, known)
    for g_, e_ in zip(got, expected):
        close_matrix(g_, e_)

    # Central differences of the solved values.
    def solved(q_, v_, a_, t_):
        x, y = robot.hybrid(q_, v_, a_, t_, known)
        return np.where(known, y, x)

    h = 1e-6
    eye = np.eye(n)
    fd = [np.zeros((n, n)) for _ in range(3)]
    for j in range(n):
        dx = h * eye[j]
        fd[0][:, j] = (solved(q + dx, v, a, tau) - solved(q - dx, v, a, tau)) / (2 * h)
        fd[1][:, j] = (solved(q, v + dx, a, tau) - solved(q, v - dx, a, tau)) / (2 * h)
        da, dt = (h * eye[j], 0 * eye[j]) if known[j] else (0 * eye[j], h * eye[j])
        fd[2][:, j] = (solved(q, v, a + da, tau + dt) - solved(q, v, a - da, tau - dt)) / (2 * h)
    for g_, f_ in zip(got, fd):
        close_matrix(g_, f_, 1e-6)

    # All q̈ known: inverse dynamics; none: forward dynamics. A batch equals its states.
    for mask, pure in ((np.ones(n, bool), robot.inverse_derivatives(q, v, a)),
                       (np.zeros(n, bool), robot.forward_derivatives(q, v, tau))):
        for g_, p_ in zip(robot.hybrid_derivatives(q, v, a, tau, mask), pure):
            close_matrix(g_, p_, 1e-12)
    many = robot.hybrid_derivatives(np.stack([q, -q]), v, a, tau, known)
    for g_, m_ in zip(got, many):
        assert m_.shape == (2, n, n)
        close_matrix(m_[0], g_, 1e-11)
    assert not np.array_equal(many[0][0], many[0][1])


def test_hybrid_derivatives_floating_base():
    """solo12 with a free-flyer: the reference's hybrid split (root τ-known) against the block
    formula on Pinocchio's computeRNEADerivatives at the full state, every matrix nv × nv."""
    pin = pytest.importorskip("pinocchio")
    ref = load_ref("solo12_ff")
    path = str(MODELS / "solo12.urdf")
    model = pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer())
    robot = fgdyn.Robot.from_file(path, floating_base=True)
    assert [model.names[i] for i in range(1, model.njoints)] == robot.joint_names
    for c in ref["cases"]:
        q, v = np.array(c["q"]), np.array(c["v"])
        hy = c["hybrid"]
        known = np.zeros(robot.nv, dtype=bool)
        known[hy["acc_known_idx"]] = True
        a, t = np.array(hy["a_full"]), np.array(hy["tau_full"])
        rnea, _ = pin_derivatives(pin, model, q, v, a, t)
        got = robot.hybrid_derivatives(q, v, a, t, known)
        for g_, e_ in zip(got, hybrid_block_formula(*rnea, known)):
            assert g_.shape == (robot.nv, robot.nv)
            close_matrix(g_, e_)


def test_loop_derivatives_fourbar():
    """forward_derivatives of the closed four-bar (tests/reference/fourbar.json, Pinocchio's
    M, J): along the independent coordinate (the crank), the dependent columns zero; ∂q̈/∂τ is
    the constrained inverse inertia M⁻¹ − M⁻¹Jᵀ(J M⁻¹ Jᵀ)⁻¹ J M⁻¹; the q̇ column against central
    differences along the velocity closure (J dv = 0, dv[0] = 1: exact, the closure is linear
    in v). Inverse dynamics of the loop, the q̈ of jB, jD surplus (following the closure, their
    known columns zero): from the URDF with the closure file only jA is actuated (jB, jD
    passive: τ = 0 held, their rows zero); from fourbar.sdf (no effort limits) every joint is,
    the minimum-norm torques. The crank's known column against central differences along
    consistent q̈ (at q̇ = 0, J q̈ = 0: q̈ = a · null(J) with null[0] = 1; linear in a)."""
    ref = load_ref("fourbar")
    for robot, redundant in (
        (fgdyn.Robot.from_file(MODELS / "fourbar_tree.urdf", loops=MODELS / "fourbar_loop.json"), False),
        (fgdyn.Robot.from_file(MODELS / "fourbar.sdf"), True),
    ):
        for c in ref["cases"]:
            q, v, tau = np.array(c["q"]), np.array(c["v"]), np.array(c["forward"]["tau"])
            m, j = np.array(c["M"]), np.array(c["J"])
            dq, dv, dtau = robot.forward_derivatives(q, v, tau)
            assert np.all(dq[:, 1:] == 0.0) and np.all(dv[:, 1:] == 0.0)
            mi = np.linalg.inv(m)
            want = mi - mi @ j.T @ np.linalg.inv(j @ mi @ j.T) @ j @ mi
            close_matrix(dtau, want, 1e-9)
            null = np.linalg.svd(j)[2][-1]
            null = null / null[0]
            h = 1e-6
            fd = (robot.forward(q, v + h * null, tau) - robot.forward(q, v - h * null, tau)) / (2 * h)
            err = np.max(np.abs(dv[:, 0] - fd)) / max(1.0, np.max(np.abs(fd)))
            assert err < 1e-6, f"d qdd / d qd_crank: {err:.3e}"
        z = np.zeros(robot.nv)
        for c in ref["cases"]:
            q, j = np.array(c["q"]), np.array(c["J"])
            null = np.linalg.svd(j)[2][-1]
            null = null / null[0]
            a, h = 0.7, 1e-4
            dq, dv, dknown = robot.inverse_derivatives(q, z, a * null)
            assert np.all(dknown[:, 1:] == 0.0), dknown
            if not redundant:
                assert np.all(dq[1:] == 0.0) and np.all(dv[1:] == 0.0) and np.all(dknown[1:] == 0.0)
            fd = (robot.inverse(q, z, (a + h) * null) - robot.inverse(q, z, (a - h) * null)) / (2 * h)
            err = np.max(np.abs(dknown[:, 0] - fd)) / max(1.0, np.max(np.abs(fd)))
            assert err < 1e-8, f"d tau / d qdd_crank: {err:.3e}"


def test_derivatives_errors():
    robot = robot_of("ur5")
    z = np.zeros(robot.nv)
    with pytest.raises(ValueError, match="qd"):
        robot.inverse_derivatives(z, z[:3], z)
    with pytest.raises(ValueError, match="ordering"):
        robot.forward_derivatives(z, z, z, ordering="nonsense")


def random_ff_states(robot, count, seed):
    """Random free-flyer states: root position, unit quaternion [qx qy qz qw], joints; q̇, q̈, τ."""
    rng = np.random.default_rng(seed)
    q = np.empty((count, robot.nq))
    q[:, :3] = rng.uniform(-0.5, 0.5, (count, 3))
    quat = rng.normal(size=(count, 4))
    q[:, 3:7] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    q[:, 7:] = rng.uniform(-2.0, 2.0, (count, robot.nq - 7))
    v, a, tau = (rng.uniform(-s, s, (count, robot.nv)) for s in (2.0, 5.0, 10.0))
    return q, v, a, tau


def test_floating_base_batch_equals_single():
    """solo12 with a free-flyer: a batch (the lane executor, several lane groups and a short
    one, on every core) equals one call per state, inverse, forward and hybrid, to 1e-12; and
    the inverse batch agrees with pin.rnea on the same states."""
    robot = fgdyn.Robot.from_file(MODELS / "solo12.urdf", floating_base=True)
    q, v, a, tau = random_ff_states(robot, 37, 5)
    mask = np.zeros(robot.nv, dtype=bool)
    mask[:6] = True
    mask[8] = True
    batch_t = robot.inverse(q, v, a)
    batch_a = robot.forward(q, v, tau)
    batch_h = robot.hybrid(q, v, a, tau, mask)
    for k in range(len(q)):
        close(batch_t[k], robot.inverse(q[k], v[k], a[k]), 1e-12)
        close(batch_a[k], robot.forward(q[k], v[k], tau[k]), 1e-12)
        qdd, t = robot.hybrid(q[k], v[k], a[k], tau[k], mask)
        close(batch_h[0][k], qdd, 1e-12)
        close(batch_h[1][k], t, 1e-12)
    # A failing state (not a unit quaternion) is named.
    bad = q.copy()
    bad[20, 3] = 2.0
    with pytest.raises(ValueError, match="state 20"):
        robot.inverse(bad, v, a)
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromUrdf(str(MODELS / "solo12.urdf"), pin.JointModelFreeFlyer())
    data = model.createData()
    assert list(model.names)[1:] == robot.joint_names
    for k in range(len(q)):
        close(batch_t[k], pin.rnea(model, data, q[k], v[k], a[k]))


@pytest.mark.parametrize("name,urdf", [("solo12_contacts", "solo12"), ("g1_contacts", "g1_29dof")])
def test_contacts_batch_equals_single(name, urdf):
    """forward_contacts / inverse_contacts on a batch (B, n): the same as one call per state
    (qdd or tau of shape (B, nv), each contact's wrenches (B, 3) or (B, 6)), 1-D arguments
    shared by every state, and a failing state named."""
    ref = load_ref(name)
    robot = fgdyn.Robot.from_file(MODELS / f"{urdf}.urdf", floating_base=True)
    contacts = [
        {"link": c["link"], "type": c["type"], "frame": "world" if c["type"] == "point" else "link"}
        for c in ref["contacts"]
    ]
    cs = ref["cases"]
    q = np.array([c["q"] for c in cs] * 3)
    v = np.array([c["v"] for c in cs] * 3)
    a = np.array([c["inverse"]["a"] for c in cs] * 3)
    tau = np.array([np.concatenate([np.zeros(6), c["forward"]["tau"]]) for c in cs] * 3)
    for method in ["graph", "classic"]:
        for inverse in [False, True]:
            call = robot.inverse_contacts if inverse else robot.forward_contacts
            given = a if inverse else tau
            x, w = call(q, v, given, contacts, method=method)
            assert x.shape == (len(q), robot.nv)
            assert [wk.shape for wk in w] == [
                (len(q), 3 if c["type"] == "point" else 6) for c in contacts
            ]
            for k in range(len(q)):
                xk, wk = call(q[k], v[k], given[k], contacts, method=method)
                close(x[k], xk, 1e-12)
                for many, one in zip(w, wk):
                    close(many[k], one, 1e-12)
            if not inverse:
                # 1-D τ shared by every state (inverse dynamics: q̈ must hold each state's
                # contacts, so it is not shared).
                x2, _ = call(q[:4], v[:4], given[0], contacts, method=method)
                for k in range(4):
                    close(x2[k], call(q[k], v[k], given[0], contacts, method=method)[0], 1e-12)
    bad = tau.copy()
    bad[7, 9] = np.nan
    with pytest.raises(ValueError, match=r"tau\[7, 9\]"):
        robot.forward_contacts(q, v, bad, contacts)
    with pytest.raises(ValueError, match="states but"):
        robot.forward_contacts(q[:3], v[:4], tau[:3], contacts)


def test_derivatives_out():
    """out=(A, B, C) for the derivatives: written in place and returned, the values of the call
    without out=; wrong shapes, dtypes and read-only arrays refused before anything is written."""
    robot = fgdyn.Robot.from_file(MODELS / "solo12.urdf", floating_base=True)
    q, v, a, tau = random_ff_states(robot, 5, 9)
    n = robot.nv
    mask = np.zeros(n, dtype=bool)
    mask[:6] = True
    calls = [
        ("inverse_derivatives", (q, v, a)),
        ("forward_derivatives", (q, v, tau)),
        ("hybrid_derivatives", (q, v, a, tau, mask)),
    ]
    for name, args in calls:
        f = getattr(robot, name)
        expected = f(*args)
        out = tuple(np.full((len(q), n, n), np.nan) for _ in range(3))
        got = f(*args, out=out)
        for g, o, e in zip(got, out, expected):
            assert g is o
            assert np.array_equal(o, e)
        # One state: (nv, nv); a transposed (non C-contiguous) buffer is written correctly too.
        one = tuple(np.empty((n, n)) for _ in range(2)) + (np.empty((n, n)).T,)
        single_args = tuple(x[1] if x is not mask else x for x in args)
        f(*single_args, out=one)
        for o, e in zip(one, expected):
            # A single call against a batch's lane solve: equal to rounding.
            close_matrix(o, e[1], 1e-11)
        with pytest.raises(ValueError, match=r"out\[1\]: expected shape"):
            f(*args, out=(out[0], np.empty((n, n)), out[2]))
        with pytest.raises(TypeError, match=r"out\[2\]: expected a float64"):
            f(*args, out=(out[0], out[1], np.empty((len(q), n, n), dtype=np.float32)))
        with pytest.raises(TypeError, match="triple"):
            f(*args, out=out[:2])
        ro = np.zeros((len(q), n, n))
        ro.flags.writeable = False
        with pytest.raises(ValueError, match="not writeable"):
            f(*args, out=(out[0], out[1], ro))
