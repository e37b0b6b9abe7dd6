#!/usr/bin/env python3
"""Generate models/puma560.urdf for fgdyn.

    python3 tools/make_puma560.py            # writes models/puma560.urdf
    python3 tools/make_puma560.py --check    # only runs the self-checks, writes nothing

Kinematics: the standard (distal, Denavit-Hartenberg 1955 / Paul) PUMA 560 table

    i  theta_i   d_i       a_i      alpha_i
    1  q1        0         0        +pi/2
    2  q2        0         0.4318   0
    3  q3        0.15005   0.0203   -pi/2
    4  q4        0.4318    0        +pi/2
    5  q5        0         0        -pi/2
    6  q6        0         0        0

  with  T_{i-1,i} = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)  (d1 = 0: the base frame is at the
  shoulder, on the joint-1 axis; d6 = 0: tool0 is at the wrist centre, no flange offset).
  URDF layout: the frame of URDF link i sits on joint i's axis (z = joint axis), i.e. it is the
  DH frame i-1 rotated by q_i; joint i+1's <origin> is the constant part Tz(d_i) Tx(a_i) Rx(alpha_i).
  At q = 0 the upper arm points along +x, the forearm straight up (+z), the shoulder offset d3
  is along -y.

Inertial parameters: B. Armstrong, O. Khatib, J. Burdick, "The Explicit Dynamic Model and
  Inertial Parameters of the PUMA 560 Arm", IEEE ICRA 1986, pp. 510-518: the measured link
  masses, centre-of-gravity locations and principal inertias about the centre of gravity
  (values below; the paper's measurement tolerances are omitted). They are expressed in the
  paper's own link frames, which follow modified (proximal, Craig) DH with

    i  alpha_{i-1}  a_{i-1}   d_i
    1  0            0         0
    2  -pi/2        0         0.2435
    3  0            0.4318    -0.0934
    4  +pi/2        -0.0203   0.4331
    5  -pi/2        0         0
    6  +pi/2        0         0

  (T_{i-1,i} = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)). Those frames are attached to
  the same bodies as our URDF link frames; with q_AKB = q_std + (pi, pi, pi, 0, 0, 0) the two
  chains describe the same arm (this script verifies that numerically). The constant pose of
  AKB frame i in URDF link frame i (FRAME_AKB_IN_URDF below) is a rotation about z (identity
  or Rz(pi)) plus an offset along the joint axis to the feature the AKB frame sits on.

  The two sources' geometry differs slightly (AKB: d2 + d3 = 0.1501 and d4 = 0.4331; standard
  table: d3 = 0.15005 and d4 = 0.4318): the AKB frames are anchored at the standard table's
  features (forearm plane at z = d3, wrist centre at z = d4), so CoG offsets relative to those
  features are kept as published.

Values that are assumed or inherited (documented in the URDF comment too):
  * link 1: the paper gives no mass (link 1 only rotates about the fixed joint-1 axis, so its
    mass does not enter the joint-space dynamics); we use mass 0 and only Izz = 0.35 about the
    joint-1 axis. This tensor is PSD but not a physical rigid body (triangle inequality).
  * link 3: the published principal inertias (0.066, 0.0125, 0.086) violate the triangle
    inequality Ixx + Iyy >= Izz (0.0785 < 0.086); kept as published (still PSD).
  * motor/drive (armature) inertias and friction from the paper are NOT included (our URDF
    subset has no armature field).
  * joint limits: Unimation spec ranges (320, 250, 270, 280, 200, 532 deg) centred on the DH
    zero; efforts: peak torques commonly quoted for the PUMA 560 (97.6, 186.4, 89.4, 24.2, 20.1,
    21.3 N m); velocities: rough values. These are approximate, not measured hardware stops.
"""
import math
import sys
from pathlib import Path

import numpy as np

PI = math.pi

# ---------------------------------------------------------------- kinematics (standard DH)
#        d         a        alpha
DH_STD = [
    (0.0,     0.0,    +PI / 2),
    (0.0,     0.4318,  0.0),
    (0.15005, 0.0203, -PI / 2),
    (0.4318,  0.0,    +PI / 2),
    (0.0,     0.0,    -PI / 2),
    (0.0,     0.0,     0.0),
]

# ---------------------------------------------------------------- AKB 1986 frames (modified DH)
#        alpha_{i-1}  a_{i-1}   d_i
MDH_AKB = [
    (0.0,     0.0,     0.0),
    (-PI / 2, 0.0,     0.2435),
    (0.0,     0.4318, -0.0934),
    (+PI / 2, -0.0203, 0.4331),
    (-PI / 2, 0.0,     0.0),
    (+PI / 2, 0.0,     0.0),
]
Q_OFFSET_AKB = np.array([PI, PI, PI, 0.0, 0.0, 0.0])   # q_AKB = q_std + offset

# ---------------------------------------------------------------- AKB 1986 inertial table
# mass [kg]; CoG [m] in AKB frame i; principal inertias about the CoG [kg m^2] along AKB frame i
AKB = [
    dict(m=0.0,   c=(0.0,  0.0,    0.0),   I=(0.0,    0.0,    0.35)),   # link 1: no mass given
    dict(m=17.40, c=(0.068, 0.006, -0.016), I=(0.130,  0.524,  0.539)),
    dict(m=4.80,  c=(0.0, -0.070,  0.014), I=(0.066,  0.0125, 0.086)),
    dict(m=0.82,  c=(0.0,  0.0,   -0.019), I=(1.80e-3, 1.80e-3, 1.30e-3)),
    dict(m=0.34,  c=(0.0,  0.0,    0.0),   I=(0.30e-3, 0.30e-3, 0.40e-3)),
    dict(m=0.09,  c=(0.0,  0.0,    0.032), I=(0.15e-3, 0.15e-3, 0.04e-3)),
]

# pose of AKB frame i in URDF link frame i: (rotation about z [rad], offset along z [m])
#   link 2: AKB frame 2 is d2 = 0.2435 out along the shoulder axis;
#   link 3: AKB frame 3 lies in the plane of the forearm axis, z = d3 (std);
#   links 4-6: AKB frames 4, 5, 6 are at the wrist centre (z = d4 in link 4's frame, 0 in 5, 6).
FRAME_AKB_IN_URDF = [
    (PI, 0.0),
    (0.0, 0.2435),
    (PI, DH_STD[2][0]),
    (PI, DH_STD[3][0]),
    (PI, 0.0),
    (PI, 0.0),
]

LIMITS_DEG = [160, 125, 135, 140, 100, 266]
EFFORT = [97.6, 186.4, 89.4, 24.2, 20.1, 21.3]
VELOCITY = [3.0, 3.0, 3.0, 5.0, 5.0, 5.0]


def rx(a):
    c, s = math.cos(a), math.sin(a)
    T = np.eye(4); T[1:3, 1:3] = [[c, -s], [s, c]]; return T


def rz(a):
    c, s = math.cos(a), math.sin(a)
    T = np.eye(4); T[0:2, 0:2] = [[c, -s], [s, c]]; return T


def tx(x):
    T = np.eye(4); T[0, 3] = x; return T


def tz(z):
    T = np.eye(4); T[2, 3] = z; return T


def urdf_link_frames(q):
    """World poses of URDF link frames 1..6 (standard DH chain)."""
    T, out = np.eye(4), []
    for qi, (d, a, al) in zip(q, DH_STD):
        L = T @ rz(qi); out.append(L)
        T = L @ tz(d) @ tx(a) @ rx(al)
    return out


def akb_frames(q_akb):
    T, out = np.eye(4), []
    for qi, (al, a, d) in zip(q_akb, MDH_AKB):
        T = T @ rx(al) @ tx(a) @ rz(qi) @ tz(d); out.append(T)
    return out


def akb_in_urdf(i):
    ang, off = FRAME_AKB_IN_URDF[i]
    return tz(off) @ rz(ang)


def check_frame_map(n=50, tol=2.5e-3):
    """The stated AKB-frame poses agree with both kinematic chains at random q (rotation exactly,
    translation up to the sources' ~1.3 mm geometry difference)."""
    rng = np.random.default_rng(1)
    worst_r = worst_p = 0.0
    for _ in range(n):
        q = rng.uniform(-PI, PI, 6)
        U, A = urdf_link_frames(q), akb_frames(q + Q_OFFSET_AKB)
        for i in range(6):
            pred = U[i] @ akb_in_urdf(i)
            worst_r = max(worst_r, np.abs(pred[:3, :3] - A[i][:3, :3]).max())
            worst_p = max(worst_p, np.abs(pred[:3, 3] - A[i][:3, 3]).max())
    assert worst_r < 1e-12, worst_r
    assert worst_p < tol, worst_p
    return worst_r, worst_p


def link_inertials():
    """(mass, com, 3x3 inertia about com) of each link in URDF link frame i."""
    out = []
    for i, p in enumerate(AKB):
        X = akb_in_urdf(i)
        R, t = X[:3, :3], X[:3, 3]
        com = R @ np.array(p["c"]) + t
        I = R @ np.diag(p["I"]) @ R.T
        I[np.abs(I) < 1e-15] = 0.0
        com[np.abs(com) < 1e-15] = 0.0
        out.append((p["m"], com, I))
    return out


def check_inertials(inertials):
    notes = []
    for i, (m, c, I) in enumerate(inertials, 1):
        assert m >= 0.0
        ev = np.linalg.eigvalsh(I)
        assert ev.min() >= -1e-15, (i, ev)          # positive semi-definite
        a, b, cc = np.sort(ev)
        if a + b < cc - 1e-12:
            notes.append(f"link{i}: principal inertias {np.sort(ev)} violate the triangle inequality")
    return notes


def fmt(x):
    x = float(x)
    if x == 0.0:
        return "0"
    return f"{x:.15g}"


def vec(v):
    return " ".join(fmt(x) for x in v)


def build_urdf():
    inertials = link_inertials()
    notes = check_inertials(inertials)
    lines = [
        '<?xml version="1.0"?>',
        "<!-- fgdyn bundled model: puma560 - Unimation PUMA 560, 6R, fixed base. GENERATED by",
        "     tools/make_puma560.py (edit that script, not this file).",
        "     Kinematics: standard (distal) DH table, T = Rz(q) Tz(d) Tx(a) Rx(alpha):",
        "       d = [0, 0, 0.15005, 0.4318, 0, 0], a = [0, 0.4318, 0.0203, 0, 0, 0],",
        "       alpha = [pi/2, 0, -pi/2, pi/2, -pi/2, 0]; base frame at the shoulder (d1 = 0),",
        "       tool0 at the wrist centre (d6 = 0). URDF link i's frame is on joint i's axis.",
        "     Inertials: Armstrong, Khatib & Burdick, 'The Explicit Dynamic Model and Inertial",
        "       Parameters of the PUMA 560 Arm', ICRA 1986: measured masses, CoG and principal",
        "       inertias about the CoG, transformed from the paper's modified-DH link frames",
        "       (q_AKB = q + [pi, pi, pi, 0, 0, 0]) into these link frames.",
        "     Assumed / inherited: link1 has no published mass (0 here, only Izz = 0.35 about the",
        "       joint-1 axis); link3's published inertias violate the triangle inequality (kept);",
        "       motor/armature inertia and friction omitted; limits, efforts and velocities are",
        "       approximate spec values, not measured stops. -->",
        '<robot name="puma560">',
        '  <link name="base_link"/>',
    ]
    parent = "base_link"
    for i in range(6):
        if i == 0:
            xyz, rpy = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        else:
            d, a, al = DH_STD[i - 1]
            xyz, rpy = (a, 0.0, d), (al, 0.0, 0.0)   # Tz(d) Tx(a) Rx(alpha)
        lim = math.radians(LIMITS_DEG[i])
        m, c, I = inertials[i]
        lines += [
            f'  <joint name="joint{i + 1}" type="revolute">',
            f'    <parent link="{parent}"/>',
            f'    <child link="link{i + 1}"/>',
            f'    <origin xyz="{vec(xyz)}" rpy="{vec(rpy)}"/>',
            '    <axis xyz="0 0 1"/>',
            f'    <limit lower="{fmt(-lim)}" upper="{fmt(lim)}" effort="{fmt(EFFORT[i])}" '
            f'velocity="{fmt(VELOCITY[i])}"/>',
            "  </joint>",
            f'  <link name="link{i + 1}">',
            "    <inertial>",
            f'      <origin xyz="{vec(c)}" rpy="0 0 0"/>',
            f'      <mass value="{fmt(m)}"/>',
            f'      <inertia ixx="{fmt(I[0, 0])}" ixy="{fmt(I[0, 1])}" ixz="{fmt(I[0, 2])}" '
            f'iyy="{fmt(I[1, 1])}" iyz="{fmt(I[1, 2])}" izz="{fmt(I[2, 2])}"/>',
            "    </inertial>",
            "  </link>",
        ]
        parent = f"link{i + 1}"
    d, a, al = DH_STD[5]
    lines += [
        '  <joint name="tool0_joint" type="fixed">',
        '    <parent link="link6"/>',
        '    <child link="tool0"/>',
        f'    <origin xyz="{vec((a, 0.0, d))}" rpy="{vec((al, 0.0, 0.0))}"/>',
        "  </joint>",
        '  <link name="tool0"/>',
        "</robot>",
        "",
    ]
    return "\n".join(lines), inertials, notes


def main():
    wr, wp = check_frame_map()
    text, inertials, notes = build_urdf()
    print(f"frame map check: max rotation error {wr:.1e}, max translation error {wp * 1e3:.2f} mm "
          "(geometry difference between the two sources)")
    for i, (m, c, I) in enumerate(inertials, 1):
        print(f"link{i}: m={m:g} com={np.round(c, 5).tolist()} I_diag={np.round(np.diag(I), 6).tolist()}")
    for n in notes:
        print("note:", n)
    if "--check" in sys.argv:
        return
    out = Path(__file__).resolve().parent.parent / "models" / "puma560.urdf"
    out.write_text(text)
    print("wrote", out)


if __name__ == "__main__":
    main()
