//! Free-flyer algorithms against Pinocchio's values (tests/reference/solo12_ff.json,
//! g1_ff.json): RNEA τ, ABA q̈, M, h, g and hybrid dynamics, every case; and identities
//! (aba(rnea) = id, τ = M q̈ + h, the fixed-base algorithms refuse a floating base).

use fgdyn_classic::*;
use fgdyn_model::Robot;
use fgdyn_spatial::Vec3;
use fgdyn_testdata::{assert_close, Reference};

fn check(name: &str) {
    let r = Reference::load(name);
    let robot = Robot::from_urdf_file(r.urdf_path())
        .unwrap()
        .with_floating_base();
    let layout: Vec<String> = robot.joint_layout().into_iter().map(|s| s.name).collect();
    assert_eq!(layout, r.joint_names);
    let g = Gravity(Vec3::from(r.gravity));
    let nv = robot.nv();
    let mut data = Data::new(&robot);
    let mut worst = [0.0f64; 7];
    for case in &r.cases {
        let mut tau = vec![0.0; nv];
        rnea_ff_into(
            &robot, &mut data, &case.q, &case.v, &case.a, &g, None, &mut tau,
        )
        .unwrap();
        worst[0] = worst[0].max(assert_close("rnea", &tau, &case.tau_rnea));
        let mut qdd = vec![0.0; nv];
        aba_ff_into(
            &robot, &mut data, &case.q, &case.v, &case.tau, &g, None, &mut qdd,
        )
        .unwrap();
        worst[1] = worst[1].max(assert_close("aba", &qdd, &case.a_aba));
        let m = mass_matrix_ff(&robot, &case.q).unwrap();
        let m_flat: Vec<f64> = (0..nv * nv).map(|k| m[(k / nv, k % nv)]).collect();
        let m_ref: Vec<f64> = case.mass_matrix.iter().flatten().copied().collect();
        worst[2] = worst[2].max(assert_close("M", &m_flat, &m_ref));
        let h = bias_forces_ff(&robot, &case.q, &case.v, &g).unwrap();
        worst[3] = worst[3].max(assert_close("h", &h, &case.h));
        let gt = gravity_torques_ff(&robot, &case.q, &g).unwrap();
        worst[4] = worst[4].max(assert_close("g", &gt, &case.g));
        // Hybrid dynamics with `known` (the given q̈ and τ) against the expected (q̈, τ); the
        // larger error.
        let hybrid_err =
            |what: &str, known: &[Known], given: [&[f64]; 2], expected: [&[f64]; 2]| {
                let (a, t) = hybrid_ff(
                    &robot, &case.q, &case.v, known, given[0], given[1], &g, None,
                )
                .unwrap();
                let e_a = assert_close(&format!("{what} qdd"), &a, expected[0]);
                e_a.max(assert_close(&format!("{what} tau"), &t, expected[1]))
            };
        // Hybrid: the reference's known-q̈ set is joints only; the root is force-known.
        let hy = &case.hybrid;
        let mut known = vec![Known::Tau; robot.dof() + 1];
        for &k in &hy.acc_known_idx {
            assert!(k >= 6, "the reference root is force-known");
            known[k - 5] = Known::Qdd;
        }
        let full = [&hy.a_full[..], &hy.tau_full];
        worst[5] = worst[5].max(hybrid_err("hybrid", &known, full, full));
        // The root q̈-known (every joint too): inverse dynamics.
        let all_qdd = vec![Known::Qdd; robot.dof() + 1];
        let (zeros, rnea) = (vec![0.0; nv], [&case.a[..], &case.tau_rnea]);
        let e = hybrid_err("hybrid as rnea", &all_qdd, [&case.a, &zeros], rnea);
        worst[6] = worst[6].max(e);
        // The root q̈-known, the joints τ-known: Pinocchio's values again.
        let mut known = vec![Known::Tau; robot.dof() + 1];
        known[0] = Known::Qdd;
        let aba = [&case.a_aba[..], &case.tau];
        worst[6] = worst[6].max(hybrid_err("hybrid root-acc", &known, aba, aba));
    }
    eprintln!(
        "{name}: max error rnea {:.1e} aba {:.1e} M {:.1e} h {:.1e} g {:.1e} hybrid {:.1e} hybrid (root q̈ known) {:.1e}",
        worst[0], worst[1], worst[2], worst[3], worst[4], worst[5], worst[6]
    );
}

#[test]
fn solo12_ff() {
    check("solo12_ff");
}

#[test]
fn g1_ff() {
    check("g1_ff");
}

/// aba(rnea(q̈)) = q̈ and τ = M q̈ + h, with external wrenches on a leg and on the base.
#[test]
fn identities() {
    let r = Reference::load("solo12_ff");
    let robot = Robot::from_urdf_file(r.urdf_path())
        .unwrap()
        .with_floating_base();
    let g = Gravity::default();
    let n = robot.dof();
    let mut ext = vec![fgdyn_spatial::Wrench::zeros(); n + 1];
    ext[2] = fgdyn_spatial::Wrench::new(0.1, -0.2, 0.3, 1.0, 2.0, -3.0);
    ext[n] = fgdyn_spatial::Wrench::new(-0.4, 0.5, 0.1, 3.0, -1.0, 2.0);
    for case in &r.cases {
        let tau = rnea_ff(&robot, &case.q, &case.v, &case.a, &g, Some(&ext)).unwrap();
        let a = aba_ff(&robot, &case.q, &case.v, &tau, &g, Some(&ext)).unwrap();
        let scale = case.a.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        for (x, y) in a.iter().zip(&case.a) {
            assert!((x - y).abs() <= 1e-10 * scale, "aba(rnea) {x} vs {y}");
        }
        let m = mass_matrix_ff(&robot, &case.q).unwrap();
        let h = bias_forces_ff(&robot, &case.q, &case.v, &g).unwrap();
        let tau0 = rnea_ff(&robot, &case.q, &case.v, &case.a, &g, None).unwrap();
        let ma = &m * nalgebra::DVector::from_column_slice(&case.a);
        for k in 0..robot.nv() {
            assert!((ma[k] + h[k] - tau0[k]).abs() <= 1e-9 * scale, "M a + h");
        }
    }
}

#[test]
fn errors() {
    let r = Reference::load("solo12_ff");
    let fixed = Robot::from_urdf_file(r.urdf_path()).unwrap();
    let free = fixed.clone().with_floating_base();
    let g = Gravity::default();
    let c = &r.cases[0];
    let e = rnea(&free, &c.q[7..], &c.v[6..], &c.a[6..], &g, None).unwrap_err();
    assert!(matches!(e, ClassicError::FloatingBase { .. }), "{e}");
    assert!(crba(&free, &c.q[7..]).is_err());
    let e = rnea_ff(&fixed, &c.q, &c.v, &c.a, &g, None).unwrap_err();
    assert!(e.to_string().contains("no floating base"), "{e}");
    let mut q = c.q.clone();
    q[6] *= 1.001;
    let e = rnea_ff(&free, &q, &c.v, &c.a, &g, None).unwrap_err();
    assert!(e.to_string().contains("not a unit quaternion"), "{e}");
    let e = aba_ff(&free, &c.q, &c.v[1..], &c.tau, &g, None).unwrap_err();
    assert!(
        e.to_string().contains("qd has 17 entries, expected 18"),
        "{e}"
    );
    let mut v = c.v.clone();
    v[4] = f64::NAN;
    let e = aba_ff(&free, &c.q, &v, &c.tau, &g, None).unwrap_err();
    assert!(e.to_string().contains("qd[4] (root_joint)"), "{e}");
}
