//! The build-time generated UR5 solvers against Pinocchio's values (tests/reference/ur5.json).
use fgdyn_compiled::{ur5_forward, ur5_inverse};
use fgdyn_testdata::{assert_close, Reference};

fn arr(v: &[f64]) -> [f64; 6] {
    v.try_into().expect("6 joints")
}

#[test]
fn generated_ur5_matches_pinocchio() {
    let r = Reference::load("ur5");
    assert_eq!(r.gravity, [0.0, 0.0, -9.81]);
    for (k, c) in r.cases.iter().enumerate() {
        let mut tau = [0.0; 6];
        ur5_inverse::solve(&arr(&c.q), &arr(&c.v), &arr(&c.a), &mut tau).unwrap();
        assert_close(&format!("case {k} tau"), &tau, &c.tau_rnea);
        let mut qdd = [0.0; 6];
        ur5_forward::solve(&arr(&c.q), &arr(&c.v), &arr(&c.tau), &mut qdd).unwrap();
        assert_close(&format!("case {k} qdd"), &qdd, &c.a_aba);
    }
}

#[test]
fn non_finite_input_is_an_error() {
    let mut out = [0.0; 6];
    let mut q = [0.1; 6];
    q[3] = f64::NAN;
    assert_eq!(
        ur5_inverse::solve(&q, &[0.0; 6], &[0.0; 6], &mut out),
        Err(ur5_inverse::SolveError::NonFinite)
    );
    assert_eq!(out, [0.0; 6], "solved is left unchanged");
}
