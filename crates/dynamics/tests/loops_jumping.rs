//! GTDynamics' jumping_robot.sdf (tree j0 j1 j2 j3 j5, loop joint j4; planar about x,
//! mobility 3): identities between forward, exactly actuated and redundantly actuated inverse
//! closed-loop dynamics, with every ordering method.
use fgdyn_dynamics::{DynamicsGraph, Input, LoopProblem, OrderingMethod};
use fgdyn_model::Robot;
use fgdyn_testdata::reference_dir;

const METHODS: [OrderingMethod; 4] = [
    OrderingMethod::Colamd,
    OrderingMethod::MinDegree,
    OrderingMethod::NestedDissection,
    OrderingMethod::Natural,
];

fn diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn jumping_robot_identities() {
    let robot =
        Robot::from_file(reference_dir().join("models/gtdynamics/jumping_robot.sdf")).unwrap();
    assert_eq!(robot.joint_names(), ["j0", "j1", "j2", "j3", "j5"]);
    assert_eq!(robot.loop_joints.len(), 1);
    let fwd = DynamicsGraph::from_robot(&robot, LoopProblem::forward(&robot)).unwrap();
    assert_eq!(fwd.mobility(), 3);
    assert_eq!(fwd.closure_rows(0), 3);
    let exact = DynamicsGraph::from_robot(
        &robot,
        LoopProblem::inverse(&[true, true, false, true, false]),
    )
    .unwrap();
    assert!(!exact.is_min_norm());
    let redundant = DynamicsGraph::from_robot(&robot, LoopProblem::inverse(&[true; 5])).unwrap();
    assert!(redundant.is_min_norm());
    let z = [0.0; 5];
    let tau = [3.0, -2.0, 1.5, 0.5, -1.0];
    let mut worst = 0.0f64;
    for m in METHODS {
        let f = fwd.plan(&m).unwrap();
        let a = f.solve(&Input::new(&z, &z, &z, &tau)).unwrap().qdd;
        // exactly actuated: τ of the passive joints is 0, so feed forward(τ with those zeroed)
        let tau_e = [tau[0], tau[1], 0.0, tau[3], 0.0];
        let a_e = f.solve(&Input::new(&z, &z, &z, &tau_e)).unwrap().qdd;
        let back = exact
            .plan(&m)
            .unwrap()
            .solve(&Input::new(&z, &z, &a_e, &z))
            .unwrap();
        worst = worst.max(diff(&back.tau, &tau_e));
        // redundant: the minimum-norm τ* reproduces a and is no larger than τ
        let star = redundant
            .plan(&m)
            .unwrap()
            .solve(&Input::new(&z, &z, &a, &z))
            .unwrap();
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!(norm(&star.tau) <= norm(&tau) + 1e-12);
        let again = f.solve(&Input::new(&z, &z, &z, &star.tau)).unwrap();
        worst = worst.max(diff(&again.qdd, &a));
        eprintln!("{}: a {:?}\n  tau* {:?}", m.name(), a, star.tau);
    }
    eprintln!("jumping robot identities: {worst:.1e}");
    assert!(worst < 1e-9);
}

/// Statics of a squat, derived by hand with free-body diagrams.
///
/// Geometry (SDF, world y-z plane, every link 0.55 long, joints about ±x, masses m1..m5 =
/// 0.31, 0.28, 0.54, 0.28, 0.31 at the link midpoints): ankles A_l = (0.275, 0) (j0) and
/// A_r = (−0.275, 0) (j5) on the ground l0; lower legs l1 (left), l5 (right); knees j1 (left,
/// tree) and j4 (right, the loop joint, parent l4, child l5); upper legs l2, l4; hips j2, j3;
/// torso l3 from H_l to H_r. In a squat both lower legs lean by θ towards +y, both upper legs
/// by θ back, so the torso stays horizontal at height h = 1.1 cos θ; in tree coordinates
/// (j0, j1, j2, j3, j5) that is q = (−θ, 2θ, −θ, θ, θ) and the loop joint's θ4 = −2θ (the
/// derivation of these signs: a link's direction is (−sin α, cos α) for its absolute angle
/// α about +x; α1 = −θ, α2 = θ, α3 = π/2 (q = 0: torso along −y), α4 = π + θ, α5 = π − θ,
/// and j5 turns about −x).
///
/// Actuate the left leg (j0, j1, j2); the right leg is passive. With s = sin θ, c = cos θ,
/// L = 0.55, 2D moments (y, z) × (y, z) = y₁z₂ − z₁y₂ (the x component) and F_K the force of
/// l4 on l5 at the right knee:
/// * l5, moments about A_r (passive ankle):  L (s F_Kz − c F_Ky) = (L/2) s m5 g;
/// * l4, moments about H_r (passive hip):    s F_Kz + c F_Ky = −(1/2) s m4 g;
///   so F_Kz = g (m5 − m4)/4 and F_Ky = −s g (m4 + m5)/(4c);
/// * l4 forces: F_H (torso on l4 at H_r) = F_K + (0, m4 g);
/// * torso: F_HL (l2 on l3 at H_l) = F_H + (0, m3 g); moment of l2 on l3 (= τ2, the axis is
///   +x) τ2 = −L F_Hz − (L/2) m3 g;
/// * l2 about K_l: τ1 = τ2 − L (s F_HLz + c F_HLy) − (L/2) s m2 g, and F_K1 (l1 on l2) =
///   F_HL + (0, m2 g);
/// * l1 about A_l: τ0 = τ1 + L (s F_K1z − c F_K1y) + (L/2) s m1 g.
///
/// The loop wrench (on l5 from l4 at the knee) is the force F_K with no moment about x.
/// Released with these torques the squat holds still (q̈ = 0).
#[test]
fn jumping_robot_squat_statics() {
    let robot =
        Robot::from_file(reference_dir().join("models/gtdynamics/jumping_robot.sdf")).unwrap();
    let (m1, m2, m3, m4, m5) = (0.31, 0.28, 0.54, 0.28, 0.31);
    let (g, l) = (9.81, 0.55);
    let z = [0.0; 5];
    let inv = DynamicsGraph::from_robot(
        &robot,
        LoopProblem::inverse(&[true, true, true, false, false]),
    )
    .unwrap();
    assert!(!inv.is_min_norm());
    let fwd = DynamicsGraph::from_robot(&robot, LoopProblem::forward(&robot)).unwrap();
    let mut worst = 0.0f64;
    for theta in [0.3f64, -0.5, 0.9] {
        let (s, c) = theta.sin_cos();
        let q = [-theta, 2.0 * theta, -theta, theta, theta];
        let violation = inv.closure_violation(&q).unwrap();
        assert!(
            diff(&violation, &[0.0; 3]) < 1e-12,
            "squat closes: {violation:?}"
        );
        let (fky, fkz) = (-s * g * (m4 + m5) / (4.0 * c), g * (m5 - m4) / 4.0);
        let (fhy, fhz) = (fky, fkz + m4 * g);
        let (fly, flz) = (fhy, fhz + m3 * g);
        let tau2 = -l * fhz - 0.5 * l * m3 * g;
        let tau1 = tau2 - l * (s * flz + c * fly) - 0.5 * l * s * m2 * g;
        let (f1y, f1z) = (fly, flz + m2 * g);
        let tau0 = tau1 + l * (s * f1z - c * f1y) + 0.5 * l * s * m1 * g;
        let expected = [tau0, tau1, tau2, 0.0, 0.0];
        for m in METHODS {
            let out = inv
                .plan(&m)
                .unwrap()
                .solve(&Input::new(&q, &z, &z, &z))
                .unwrap();
            worst = worst.max(diff(&out.tau, &expected));
            worst = worst.max((out.loop_q[0] + 2.0 * theta).abs());
            let w = out.loop_wrench_world(0);
            worst = worst.max(diff(w.as_slice(), &[0.0, 0.0, 0.0, 0.0, fky, fkz]));
            let held = fwd
                .plan(&m)
                .unwrap()
                .solve(&Input::new(&q, &z, &z, &expected))
                .unwrap();
            worst = worst.max(diff(&held.qdd, &z));
        }
        eprintln!("squat θ = {theta}: τ = {expected:?}, knee force ({fky:.4}, {fkz:.4})");
    }
    eprintln!("jumping robot squat statics: max error {worst:.1e}");
    assert!(worst < 1e-9, "{worst}");
}

/// A workspace made by the plan of another robot is an error, not an out-of-bounds write.
#[test]
fn foreign_workspace_is_an_error() {
    let jump =
        Robot::from_file(reference_dir().join("models/gtdynamics/jumping_robot.sdf")).unwrap();
    let four =
        Robot::from_file(reference_dir().join("models/gtdynamics/four_bar_linkage_pure.sdf"))
            .unwrap();
    let pj = DynamicsGraph::from_robot(&jump, LoopProblem::forward(&jump))
        .unwrap()
        .plan(&OrderingMethod::Colamd)
        .unwrap();
    let pf = DynamicsGraph::from_robot(&four, LoopProblem::forward(&four))
        .unwrap()
        .plan(&OrderingMethod::Colamd)
        .unwrap();
    let mut ws = pf.new_workspace();
    let mut out = pj.new_output();
    let z = [0.0; 5];
    let e = pj
        .solve_into(&mut ws, &Input::new(&z, &z, &z, &z), &mut out)
        .unwrap_err()
        .to_string();
    assert!(e.contains("workspace"), "{e}");
    // Its own workspace works, and a wrongly shaped output is resized.
    let mut ws = pj.new_workspace();
    let mut out = pf.new_output();
    pj.solve_into(&mut ws, &Input::new(&z, &z, &z, &z), &mut out)
        .unwrap();
    assert_eq!(out.qdd.len(), 5);
    // Same graph, another ordering: every buffer has the same length, but the elimination
    // arena is laid out for the other plan, so it is refused by plan id (not by size).
    let natural = DynamicsGraph::from_robot(&jump, LoopProblem::forward(&jump))
        .unwrap()
        .plan(&OrderingMethod::Natural)
        .unwrap();
    let e = natural
        .solve_into(&mut ws, &Input::new(&z, &z, &z, &z), &mut out)
        .unwrap_err();
    assert!(
        matches!(e, fgdyn_dynamics::DynamicsError::ForeignWorkspace { .. }),
        "{e}"
    );
    // A clone of the plan shares its id: the workspace stays valid.
    pj.clone()
        .solve_into(&mut ws, &Input::new(&z, &z, &z, &z), &mut out)
        .unwrap();
}
