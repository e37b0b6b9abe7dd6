//! Classical algorithms against Pinocchio's values in tests/reference: RNEA τ, ABA q̈,
//! CRBA M, h, g, CRBA forward dynamics and hybrid dynamics, every case of every robot.

use fgdyn_classic::*;
use fgdyn_model::Robot;
use fgdyn_spatial::Vec3;
use fgdyn_testdata::{assert_close, Reference, ROBOTS};

fn check(name: &str) {
    let r = Reference::load(name);
    let robot = Robot::from_urdf_file(r.urdf_path()).unwrap();
    assert_eq!(robot.joint_names(), r.joint_names);
    let g = Gravity(Vec3::from(r.gravity));
    let n = robot.dof();
    let mut data = Data::new(&robot);
    let mut worst = [0.0f64; 7];
    for case in &r.cases {
        let tau = rnea(&robot, &case.q, &case.v, &case.a, &g, None).unwrap();
        worst[0] = worst[0].max(assert_close("rnea", &tau, &case.tau_rnea));
        let qdd = aba(&robot, &case.q, &case.v, &case.tau, &g, None).unwrap();
        worst[1] = worst[1].max(assert_close("aba", &qdd, &case.a_aba));
        let qdd = forward_dynamics_crba(&robot, &case.q, &case.v, &case.tau, &g, None).unwrap();
        worst[2] = worst[2].max(assert_close("crba fd", &qdd, &case.a_aba));
        crba_into(&robot, &mut data, &case.q).unwrap();
        let m: Vec<f64> = (0..n * n)
            .map(|k| data.mass_matrix[(k / n, k % n)])
            .collect();
        let m_ref: Vec<f64> = case.mass_matrix.iter().flatten().copied().collect();
        worst[3] = worst[3].max(assert_close("crba M", &m, &m_ref));
        let h = bias_forces(&robot, &case.q, &case.v, &g).unwrap();
        worst[4] = worst[4].max(assert_close("h", &h, &case.h));
        let gt = gravity_torques(&robot, &case.q, &g).unwrap();
        worst[5] = worst[5].max(assert_close("g", &gt, &case.g));
        let hy = &case.hybrid;
        let mut known = vec![Known::Tau; n];
        for &j in &hy.acc_known_idx {
            known[j] = Known::Qdd;
        }
        let (a, t) = hybrid(
            &robot,
            &case.q,
            &case.v,
            &known,
            &hy.a_full,
            &hy.tau_full,
            &g,
            None,
        )
        .unwrap();
        worst[6] = worst[6].max(assert_close("hybrid qdd", &a, &hy.a_full));
        worst[6] = worst[6].max(assert_close("hybrid tau", &t, &hy.tau_full));
    }
    eprintln!(
        "{name}: max error rnea {:.1e} aba {:.1e} crba-fd {:.1e} M {:.1e} h {:.1e} g {:.1e} hybrid {:.1e}",
        worst[0], worst[1], worst[2], worst[3], worst[4], worst[5], worst[6]
    );
}

#[test]
fn all_reference_robots() {
    for name in ROBOTS {
        check(name);
    }
}

/// `rnea_magnitudes` bounds every sum RNEA forms: `|τ|`, `|M q̈|` and `|h|` joint by joint, on
/// every reference robot's cases; and it is tight where nothing cancels (one link, q̇ = 0).
#[test]
fn rnea_magnitudes_bound_every_term() {
    for name in ROBOTS {
        let r = Reference::load(name);
        let robot = Robot::from_urdf_file(r.urdf_path()).unwrap();
        let g = Gravity(Vec3::from(r.gravity));
        let zero = vec![0.0; robot.dof()];
        for case in &r.cases {
            let m = rnea_magnitudes(&robot, &case.q, &case.v, &case.a, &g).unwrap();
            let tau = rnea(&robot, &case.q, &case.v, &case.a, &g, None).unwrap();
            let inertial = rnea(
                &robot,
                &case.q,
                &zero,
                &case.a,
                &Gravity(Vec3::zeros()),
                None,
            );
            let bias = rnea(&robot, &case.q, &case.v, &zero, &g, None).unwrap();
            for (j, &mj) in m.iter().enumerate() {
                for (what, x) in [
                    ("tau", tau[j]),
                    ("M qdd", inertial.as_ref().unwrap()[j]),
                    ("h", bias[j]),
                ] {
                    assert!(
                        x.abs() <= mj * (1.0 + 1e-12),
                        "{name} joint {j}: |{what}| {x} > {mj}"
                    );
                }
            }
        }
    }
    // A point mass of 2 kg 0.5 m out along x on a joint about z, q̈ = 3: |τ| = m r² q̈ = 1.5.
    let one = Robot::from_urdf_str(
        r#"<robot name="one"><link name="base"/><link name="l"><inertial><origin xyz="0.5 0 0"/>
        <mass value="2"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
        <joint name="j" type="revolute"><parent link="base"/><child link="l"/><axis xyz="0 0 1"/>
        <limit lower="-3" upper="3" effort="1" velocity="1"/></joint></robot>"#,
        "one.urdf",
    )
    .unwrap();
    let m = rnea_magnitudes(&one, &[0.0], &[0.0], &[3.0], &Gravity(Vec3::zeros())).unwrap();
    assert!((m[0] - 1.5).abs() < 1e-12, "{m:?}");
}
