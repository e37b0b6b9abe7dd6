//! Property test: on random trees (1–40 links, random joint types, axes, origins and inertias,
//! fixed joints included) graph dynamics equals the classical algorithms under every ordering,
//! and forward(inverse(q̈)) = q̈.

use fgdyn_classic as classic;
use fgdyn_dynamics::{DynamicsGraph, Input, Known, Ordering};
use fgdyn_model::{JointKind, Limits, RawJoint, RawJointKind, RawLink, RawModel, Robot};
use fgdyn_spatial::{Inertia, Mat3, Pose, Vec3};
use proptest::prelude::*;

#[derive(Debug, Clone)]
struct LinkSpec {
    parent_pick: f64,
    kind: u8,
    axis: [f64; 3],
    xyz: [f64; 3],
    rpy: [f64; 3],
    mass: f64,
    com: [f64; 3],
    principal: [f64; 3],
    inertia_rpy: [f64; 3],
}

fn arb3(r: f64) -> impl Strategy<Value = [f64; 3]> {
    [-r..r, -r..r, -r..r]
}

fn arb_link() -> impl Strategy<Value = LinkSpec> {
    (
        0.0..1.0f64,
        0u8..8,
        arb3(1.0),
        arb3(0.5),
        arb3(3.1),
        (0.2..3.0f64, arb3(0.3)),
        ([0.01..0.2f64, 0.01..0.2, 0.01..0.2], arb3(3.1)),
    )
        .prop_map(
            |(parent_pick, kind, axis, xyz, rpy, (mass, com), (principal, inertia_rpy))| LinkSpec {
                parent_pick,
                kind,
                axis,
                xyz,
                rpy,
                mass,
                com,
                principal,
                inertia_rpy,
            },
        )
}

fn robot_from(specs: &[LinkSpec]) -> Robot {
    robot_with_base(specs, None)
}

/// The random tree with this inertia on its root link `base` (a free base needs one).
fn robot_with_base(specs: &[LinkSpec], base: Option<Inertia>) -> Robot {
    let mut model = RawModel {
        name: "random".into(),
        file: "random.urdf".into(),
        ..Default::default()
    };
    model.links.push(RawLink {
        name: "base".into(),
        line: 0,
        inertia: base,
    });
    for (k, s) in specs.iter().enumerate() {
        let name = format!("l{k}");
        let d = Mat3::from_diagonal(&Vec3::from(s.principal));
        model.links.push(RawLink {
            name: name.clone(),
            line: 0,
            inertia: Some(Inertia::from_inertial_frame(
                s.mass,
                &Pose::from_xyz_rpy(Vec3::from(s.com), Vec3::from(s.inertia_rpy)),
                &d,
            )),
        });
        // the first link is never fixed so that there is at least one joint
        let kind = match (k, s.kind) {
            (_, 0..=3) | (0, _) => RawJointKind::Movable(JointKind::Revolute),
            (_, 4) => RawJointKind::Movable(JointKind::Continuous),
            (_, 5 | 6) => RawJointKind::Movable(JointKind::Prismatic),
            _ => RawJointKind::Fixed,
        };
        let parent = (s.parent_pick * (k + 1) as f64) as usize; // 0 = base
        let mut axis = Vec3::from(s.axis);
        if axis.norm() < 0.1 {
            axis = Vec3::new(0.3, -0.2, 1.0);
        }
        model.joints.push(RawJoint {
            name: format!("j{k}"),
            line: 0,
            kind,
            parent: if parent == 0 {
                "base".into()
            } else {
                format!("l{}", parent - 1)
            },
            child: name,
            parent_T_joint: Pose::from_xyz_rpy(Vec3::from(s.xyz), Vec3::from(s.rpy)),
            axis,
            limits: Some(Limits {
                lower: -3.0,
                upper: 3.0,
                effort: 10.0,
                velocity: 1.0,
            }),
        });
    }
    model.build().unwrap()
}

fn state(n: usize, seed: &[f64], k: usize) -> Vec<f64> {
    (0..n).map(|j| seed[(j * 7 + k) % seed.len()]).collect()
}

fn close(a: &[f64], b: &[f64], what: &str) -> Result<(), TestCaseError> {
    for (j, (x, y)) in a.iter().zip(b).enumerate() {
        let tol = 1e-8 * (1.0 + y.abs());
        prop_assert!((x - y).abs() <= tol, "{what}[{j}]: {x} vs {y}");
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, .. ProptestConfig::default() })]
    #[test]
    fn graph_equals_classic_under_every_ordering(
        specs in prop::collection::vec(arb_link(), 1..=40),
        seed in prop::collection::vec(-1.0..1.0f64, 16),
        mask in prop::collection::vec(any::<bool>(), 40),
    ) {
        let robot = robot_from(&specs);
        let n = robot.dof();
        let g = classic::Gravity::default();
        let (q, qd, qdd) = (state(n, &seed, 0), state(n, &seed, 3), state(n, &seed, 5));
        let tau_ref = classic::rnea(&robot, &q, &qd, &qdd, &g, None).unwrap();
        let qdd_ref = classic::aba(&robot, &q, &qd, &tau_ref, &g, None).unwrap();
        close(&qdd_ref, &qdd, "aba(rnea)")?;
        let known: Vec<classic::Known> = (0..n)
            .map(|j| if mask[j] { classic::Known::Qdd } else { classic::Known::Tau })
            .collect();
        let (hy_qdd, hy_tau) = classic::hybrid(&robot, &q, &qd, &known, &qdd, &tau_ref, &g, None).unwrap();
        let dyn_known: Vec<Known> = (0..n).map(|j| if mask[j] { Known::Qdd } else { Known::Tau }).collect();
        let inverse = DynamicsGraph::new(&robot, &vec![Known::Qdd; n]).unwrap();
        let forward = DynamicsGraph::new(&robot, &vec![Known::Tau; n]).unwrap();
        let hybrid = DynamicsGraph::new(&robot, &dyn_known).unwrap();
        for ordering in Ordering::all() {
            let name = ordering.name();
            let out = inverse.plan(&ordering).unwrap().solve(&Input::new(&q, &qd, &qdd, &tau_ref)).unwrap();
            close(&out.tau, &tau_ref, &format!("{name} inverse tau"))?;
            let out = forward.plan(&ordering).unwrap().solve(&Input::new(&q, &qd, &qdd, &tau_ref)).unwrap();
            close(&out.qdd, &qdd_ref, &format!("{name} forward qdd"))?;
            let out = hybrid.plan(&ordering).unwrap().solve(&Input::new(&q, &qd, &qdd, &tau_ref)).unwrap();
            close(&out.qdd, &hy_qdd, &format!("{name} hybrid qdd"))?;
            close(&out.tau, &hy_tau, &format!("{name} hybrid tau"))?;
        }
    }
}

/// A random unit quaternion and base position from the seed, then the joints' q.
fn floating_q(n: usize, seed: &[f64]) -> Vec<f64> {
    let quat: Vec<f64> = (0..4).map(|k| seed[k] + 0.05).collect();
    let norm = quat.iter().map(|x| x * x).sum::<f64>().sqrt();
    let mut q = vec![seed[5], seed[6], seed[7]];
    q.extend(quat.iter().map(|x| x / norm));
    q.extend(state(n, seed, 1));
    q
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 16, .. ProptestConfig::default() })]
    /// The same random trees with a floating base (the root joint q̈-known, τ-known or random):
    /// graph == free-flyer classical algorithms under every ordering, with external wrenches on
    /// a body and on the base.
    #[test]
    fn floating_graph_equals_classic_under_every_ordering(
        specs in prop::collection::vec(arb_link(), 1..=25),
        seed in prop::collection::vec(-1.0..1.0f64, 16),
        mask in prop::collection::vec(any::<bool>(), 41),
    ) {
        let base = Inertia::new(
            2.0,
            Vec3::new(0.05, -0.02, 0.03),
            Mat3::from_diagonal(&Vec3::new(0.1, 0.15, 0.2)),
        );
        let robot = robot_with_base(&specs, Some(base)).with_floating_base();
        let (n, nv) = (robot.dof(), robot.nv());
        let g = classic::Gravity::default();
        let q = floating_q(n, &seed);
        let (qd, qdd) = (state(nv, &seed, 3), state(nv, &seed, 5));
        let mut ext = vec![fgdyn_spatial::Wrench::zeros(); n + 1];
        ext[n] = fgdyn_spatial::Wrench::new(0.1, -0.2, 0.3, 1.0, -2.0, 0.5);
        ext[0] = fgdyn_spatial::Wrench::new(-0.3, 0.1, 0.2, 0.5, 0.4, -1.0);
        let tau_ref = classic::rnea_ff(&robot, &q, &qd, &qdd, &g, Some(&ext)).unwrap();
        let qdd_ref = classic::aba_ff(&robot, &q, &qd, &tau_ref, &g, Some(&ext)).unwrap();
        close(&qdd_ref, &qdd, "aba_ff(rnea_ff)")?;
        let known: Vec<classic::Known> = (0..=n)
            .map(|j| if mask[j] { classic::Known::Qdd } else { classic::Known::Tau })
            .collect();
        let (hy_qdd, hy_tau) =
            classic::hybrid_ff(&robot, &q, &qd, &known, &qdd, &tau_ref, &g, Some(&ext)).unwrap();
        let dyn_known: Vec<Known> =
            (0..=n).map(|j| if mask[j] { Known::Qdd } else { Known::Tau }).collect();
        let inverse = DynamicsGraph::new(&robot, &vec![Known::Qdd; n + 1]).unwrap();
        let forward = DynamicsGraph::new(&robot, &vec![Known::Tau; n + 1]).unwrap();
        let hybrid = DynamicsGraph::new(&robot, &dyn_known).unwrap();
        for ordering in Ordering::all() {
            let name = ordering.name();
            let mut input = Input::new(&q, &qd, &qdd, &tau_ref);
            input.ext = Some(&ext);
            let out = inverse.plan(&ordering).unwrap().solve(&input).unwrap();
            close(&out.tau, &tau_ref, &format!("{name} inverse tau"))?;
            let out = forward.plan(&ordering).unwrap().solve(&input).unwrap();
            close(&out.qdd, &qdd_ref, &format!("{name} forward qdd"))?;
            let out = hybrid.plan(&ordering).unwrap().solve(&input).unwrap();
            close(&out.qdd, &hy_qdd, &format!("{name} hybrid qdd"))?;
            close(&out.tau, &hy_tau, &format!("{name} hybrid tau"))?;
        }
    }
}
