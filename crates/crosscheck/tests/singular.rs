//! Singular and stiff forward dynamics (cases of a fuzz campaign): every ordering of the graph
//! gives the verdict of the classical algorithms — "undetermined" when a joint moves a
//! subtree with no inertia along its axis, a solution (equal to classic's) when the problem is
//! regular, however light a link. Before, some orderings answered singular problems with
//! finite garbage (q̈₆ ≈ 2.6e17 for a PUMA without link6's inertia under `md`; q̈ = [0, 14.06]
//! for two coaxial joints around a massless link under `aba` and `crba`) and refused a
//! well-posed PUMA with a 1e-12 kg link6 under `amd` and `nd`.

use fgdyn_classic as classic;
use fgdyn_dynamics::{DynamicsGraph, Input, Known, Ordering};
use fgdyn_model::Robot;

fn puma() -> String {
    std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/puma560.urdf"
    ))
    .unwrap()
}

/// The PUMA with link6's `<link>` element rewritten by `edit`.
fn puma_with_link6(edit: impl Fn(&str) -> String) -> Robot {
    let s = puma();
    let i = s.find("<link name=\"link6\"").unwrap();
    let j = i + s[i..].find("</link>").unwrap();
    let text = format!("{}{}{}", &s[..i], edit(&s[i..j]), &s[j..]);
    Robot::from_urdf_str(&text, "puma560_edited.urdf").unwrap()
}

fn without_inertial(link: &str) -> String {
    let a = link.find("<inertial>").unwrap();
    let b = link.find("</inertial>").unwrap() + "</inertial>".len();
    format!("{}{}", &link[..a], &link[b..])
}

const LINK: &str = r#"<inertial><origin xyz="0.1 0.02 0.03"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.015"/></inertial>"#;

fn urdf(joints: &[(&str, &str, &str, bool)]) -> Robot {
    // (type, axis, origin xyz, child has inertia)
    let mut s =
        String::from("<?xml version=\"1.0\"?>\n<robot name=\"case\">\n<link name=\"l0\"/>\n");
    for (k, (kind, axis, xyz, massive)) in joints.iter().enumerate() {
        s += &format!(
            "<joint name=\"j{c}\" type=\"{kind}\"><parent link=\"l{k}\"/><child link=\"l{c}\"/><origin xyz=\"{xyz}\"/><axis xyz=\"{axis}\"/><limit lower=\"-3\" upper=\"3\" effort=\"1\" velocity=\"1\"/></joint>\n<link name=\"l{c}\">{}</link>\n",
            if *massive { LINK } else { "" },
            c = k + 1
        );
    }
    s += "</robot>\n";
    Robot::from_urdf_str(&s, "case.urdf").unwrap()
}

/// The classical verdict (ABA and CRBA + LᵀDL agree, else the case is ill-chosen) and
/// classic's q̈ when regular.
fn classic_forward(robot: &Robot, q: &[f64], qd: &[f64], tau: &[f64]) -> Option<Vec<f64>> {
    let g = classic::Gravity::default();
    let aba = classic::aba(robot, q, qd, tau, &g, None);
    let crba = classic::forward_dynamics_crba(robot, q, qd, tau, &g, None);
    assert_eq!(
        aba.is_ok(),
        crba.is_ok(),
        "classic ABA {aba:?} and CRBA {crba:?} disagree"
    );
    aba.ok()
}

fn states(n: usize) -> Vec<[Vec<f64>; 3]> {
    (0..4)
        .map(|s| {
            let f = |k: usize, a: f64| ((k * 7 + s * 13) as f64 * a).sin();
            [
                (0..n).map(|k| f(k, 0.37)).collect(),
                (0..n).map(|k| 0.5 * f(k, 0.91)).collect(),
                (0..n).map(|k| 0.2 * f(k, 1.3)).collect(),
            ]
        })
        .collect()
}

/// Every ordering's verdict is classic's; solutions agree with classic's and satisfy
/// τ = inverse(q̈).
fn same_verdict_everywhere(name: &str, robot: &Robot, expect_regular: bool) {
    let n = robot.dof();
    let inverse = DynamicsGraph::new(robot, &vec![Known::Qdd; n])
        .unwrap()
        .plan(&Ordering::Rnea)
        .unwrap();
    let forward = DynamicsGraph::new(robot, &vec![Known::Tau; n]).unwrap();
    for [q, qd, tau] in states(n) {
        let reference = classic_forward(robot, &q, &qd, &tau);
        assert_eq!(
            reference.is_some(),
            expect_regular,
            "{name}: classic verdict"
        );
        for ordering in Ordering::all()
            .into_iter()
            .filter(|o| !matches!(o, Ordering::Rnea))
        {
            let plan = forward.plan(&ordering).unwrap();
            let got = plan.solve(&Input::new(&q, &qd, &vec![0.0; n], &tau));
            let o = ordering.name();
            match (&reference, got) {
                (None, Err(_)) => {}
                (None, Ok(out)) => {
                    panic!("{name} {o}: classic says undetermined, got {:?}", out.qdd)
                }
                (Some(_), Err(e)) => panic!("{name} {o}: classic solves, got {e}"),
                (Some(r), Ok(out)) => {
                    let scale = r.iter().fold(1.0f64, |m, x| m.max(x.abs()));
                    for (j, (a, b)) in out.qdd.iter().zip(r).enumerate() {
                        assert!(
                            (a - b).abs() <= 1e-6 * scale,
                            "{name} {o}: qdd[{j}] = {a}, classic {b}"
                        );
                    }
                    // The equations hold: inverse dynamics of the answer gives τ back.
                    let back = inverse.solve(&Input::new(&q, &qd, &out.qdd, &tau)).unwrap();
                    let tscale = tau.iter().fold(1.0f64, |m, x| m.max(x.abs()));
                    for (a, b) in back.tau.iter().zip(&tau) {
                        assert!((a - b).abs() <= 1e-8 * tscale, "{name} {o}: τ {a} vs {b}");
                    }
                }
            }
        }
    }
}

#[test]
fn puma_without_link6_inertia_is_undetermined_under_every_ordering() {
    let robot = puma_with_link6(without_inertial);
    same_verdict_everywhere("puma, link6 massless", &robot, false);
}

#[test]
fn puma_with_a_1e_12_kg_link6_is_solved_under_every_ordering() {
    let robot = puma_with_link6(|l| l.replace("<mass value=\"0.09\"/>", "<mass value=\"1e-12\"/>"));
    same_verdict_everywhere("puma, link6 1e-12 kg", &robot, true);
}

#[test]
fn coaxial_joints_around_a_massless_link_are_undetermined_under_every_ordering() {
    let robot = urdf(&[
        ("revolute", "0 0 1", "0 0 0.1", true),
        ("revolute", "0 0 1", "0 0 0.2", false),
        ("revolute", "0 0 1", "0 0 0.3", true),
    ]);
    same_verdict_everywhere("coaxial", &robot, false);
    // The same chain with an inertia on the middle link is regular.
    let robot = urdf(&[
        ("revolute", "0 0 1", "0 0 0.1", true),
        ("revolute", "0 0 1", "0 0 0.2", true),
        ("revolute", "0 0 1", "0 0 0.3", true),
    ]);
    same_verdict_everywhere("coaxial, all massive", &robot, true);
}

#[test]
fn a_massless_prismatic_leaf_is_undetermined_under_every_ordering() {
    let robot = urdf(&[
        ("revolute", "0 1 0", "0 0 0.1", true),
        ("revolute", "1 0 0", "0.2 0 0", true),
        ("prismatic", "1 0 0", "0.2 0 0", false),
    ]);
    same_verdict_everywhere("prismatic leaf", &robot, false);
}

/// A link with an inertia of 1e90 kg m² about an axis no joint turns (the fuzz case: the
/// 3R arm's link2 with ixx = 1e300, joints about y; models beyond 1e100 are now refused at
/// load, `a_model_or_state_beyond_1e100_is_refused_by_every_solver`): the mass matrix is regular (its
/// Jacobi-scaled condition is about 1), so classic ABA must solve it. It refused ("moves a
/// subtree with no inertia") because its pivot test compared D_i with the largest entry of
/// the articulated inertia, 1e90, off the axis; it now falls back to the subtree's M_ii.
/// Checked against CRBA + LᵀDL (which never saw the problem) and the identity
/// rnea(aba(τ)) = τ.
#[test]
fn an_off_axis_huge_inertia_does_not_make_aba_refuse() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/rrr.urdf"
    ))
    .unwrap();
    let i = text.find("<link name=\"link2\"").unwrap();
    let j = i + text[i..].find("ixx=\"1e-4\"").unwrap();
    let text = format!(
        "{}ixx=\"1e90\"{}",
        &text[..j],
        &text[j + "ixx=\"1e-4\"".len()..]
    );
    let robot = Robot::from_urdf_str(&text, "rrr_ixx1e90.urdf").unwrap();
    let g = classic::Gravity::default();
    for [q, qd, tau] in states(robot.dof()) {
        let aba = classic::aba(&robot, &q, &qd, &tau, &g, None).expect("ABA solves");
        let crba = classic::forward_dynamics_crba(&robot, &q, &qd, &tau, &g, None).unwrap();
        for (a, b) in aba.iter().zip(&crba) {
            assert!(
                (a - b).abs() <= 1e-9 * (1.0 + a.abs()),
                "aba {aba:?} crba {crba:?}"
            );
        }
        let back = classic::rnea(&robot, &q, &qd, &aba, &g, None).unwrap();
        for (a, b) in back.iter().zip(&tau) {
            assert!(
                (a - b).abs() <= 1e-9 * (1.0 + b.abs()),
                "rnea(aba) {back:?} vs {tau:?}"
            );
        }
    }
}

/// The bundled 3R arm with `from` in link `link`'s element replaced by `to`.
fn rrr_with(link: &str, from: &str, to: &str) -> Robot {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/rrr.urdf"
    ))
    .unwrap();
    let i = text.find(&format!("<link name=\"{link}\"")).unwrap();
    let j = i + text[i..].find(from).unwrap();
    let text = format!("{}{to}{}", &text[..j], &text[j + from.len()..]);
    Robot::from_urdf_str(&text, "rrr_edited.urdf").unwrap()
}

/// `max |rnea(q, q̇, q̈) − τ|` relative to the sizes of the terms (τ, `M q̈`, the bias), the
/// fuzz harness's test of an answer (an answer may differ from classic's on a problem double
/// precision cannot decide, but it must satisfy the equations of motion).
fn relative_residual(robot: &Robot, q: &[f64], qd: &[f64], qdd: &[f64], tau: &[f64]) -> f64 {
    classic::rnea_residual(robot, (q, qd), (qdd, tau), &classic::Gravity::default()).unwrap()
}

/// The fuzz case of the 3R arm (joints about y) with iyy = 1e300 kg m² about the joints' axis
/// (now 1e90: beyond 1e100 a model is refused at load), forward dynamics: the mass matrix is
/// 1e90 in every entry the link reaches and its O(1) part
/// is lost to rounding (a problem double precision cannot decide: its Jacobi-scaled condition
/// is infinite). Under `rnea` and `crba` the graph answered q̈ = 0, which misses the equations
/// of motion: their plans' dense-LU pivots on the joint-space rows fail, and in the QR fallback
/// the Householder norm overflowed (√(3·1e600) = ∞), so `R = ∞` and every gain 0. Now they
/// refuse, or answer what classic answers, or an answer that satisfies the equations (the fuzz
/// harness's rule for a `wrong` answer: values within 1e-6 of classic's, else a residual of
/// the equations of motion ≤ 1e-6 of their terms).
#[test]
fn a_huge_inertia_about_the_joint_axes_is_not_answered_with_zero_accelerations() {
    let g = classic::Gravity::default();
    for link in ["link1", "link2", "link3"] {
        let robot = rrr_with(link, "iyy=\"", "iyy=\"1e90\" unused=\"");
        let n = robot.dof();
        let graph = DynamicsGraph::new(&robot, &vec![Known::Tau; n]).unwrap();
        for [q, qd, x] in states(n) {
            let tau: Vec<f64> = x.iter().map(|v| 10.0 * v).collect();
            let reference = classic::aba(&robot, &q, &qd, &tau, &g, None).ok();
            for ordering in [Ordering::Rnea, Ordering::Crba] {
                let plan = graph.plan(&ordering).unwrap();
                let Ok(out) = plan.solve(&Input::new(&q, &qd, &vec![0.0; n], &tau)) else {
                    continue;
                };
                let close = reference.as_ref().is_some_and(|a| {
                    a.iter()
                        .zip(&out.qdd)
                        .all(|(x, y)| (x - y).abs() <= 1e-6 * (1.0 + x.abs().max(y.abs())))
                });
                let r = relative_residual(&robot, &q, &qd, &out.qdd, &out.tau);
                assert!(
                    close || r <= 1e-6,
                    "{link} {}: residual {r:e}, qdd {:?}, classic {reference:?}",
                    ordering.name(),
                    out.qdd
                );
            }
        }
    }
}

/// The bundled planar 2R arm with link `link`'s COM moved to `xyz`.
fn planar_rr_with_com(link: &str, xyz: &str) -> Robot {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/planar_rr.urdf"
    ))
    .unwrap();
    let i = text.find(&format!("<link name=\"{link}\"")).unwrap();
    let from = "<origin xyz=\"0.5 0 0\"";
    let j = i + text[i..].find(from).unwrap();
    let text = format!(
        "{}<origin xyz=\"{xyz}\"{}",
        &text[..j],
        &text[j + from.len()..]
    );
    Robot::from_urdf_str(&text, "planar_rr_com.urdf").unwrap()
}

/// The fuzz case of the planar 2R arm with link1's COM 5e8 m out: `m c²` = 2.5e17 swamps the
/// link's rotational inertia about its COM (1/12 kg m²), but the forward problem is regular
/// (Jacobi-scaled κ(M) ≈ 19) and classic solves it. The generic orderings (`colamd`, `md`, …)
/// refuse it: they eliminate `Vdot[1]` against the link's spatial inertia block, which the fill
/// forms as `I_c + m c̃c̃ᵀ` (and `m c̃`, `m`), so `I_c` is below the block's rounding and the block
/// is singular in double; the rank test is right about that elimination, the problem is not
/// singular. (Equilibrating the stacked step's hard rows per factor made this case pass under
/// every ordering but `amd`, but turned refusals into wrong answers on the fuzz campaign.) The
/// refusal is now judged again by `second_opinion` on the whole equilibrated system, which
/// solves it under every ordering.
#[test]
fn a_far_com_does_not_make_a_stacked_step_refuse() {
    let g = classic::Gravity::default();
    for xyz in ["5e8 0 0", "0 0 5e8", "5e8 0 5e8"] {
        let robot = planar_rr_with_com("link1", xyz);
        let n = robot.dof();
        let forward = DynamicsGraph::new(&robot, &vec![Known::Tau; n]).unwrap();
        for [q, qd, tau] in states(n) {
            let reference = classic::aba(&robot, &q, &qd, &tau, &g, None).expect("classic solves");
            for ordering in Ordering::all() {
                let o = ordering.name();
                let Ok(plan) = forward.plan(&ordering) else {
                    continue;
                };
                let out = plan
                    .solve(&Input::new(&q, &qd, &vec![0.0; n], &tau))
                    .unwrap_or_else(|e| panic!("COM {xyz} {o}: classic solves, got {e}"));
                for (j, (a, b)) in out.qdd.iter().zip(&reference).enumerate() {
                    assert!(
                        (a - b).abs() <= 1e-6 * (1.0 + b.abs()),
                        "COM {xyz} {o}: qdd[{j}] = {a}, classic {b}"
                    );
                }
            }
        }
    }
}

/// A light 2R arm (0.01 kg links, 0.05 kg m² about their COMs; the fuzz case's SDF, collision
/// and visual elements left out) with joints about z then y.
const LIGHT_RR: &str = "<sdf version='1.6'><model name='light_rr'>\
    <link name='link_0'><inertial><pose>0 0 0.1 0 0 0</pose><mass>0.01</mass><inertia>\
    <ixx>0.05</ixx><ixy>0</ixy><ixz>0</ixz><iyy>0.06</iyy><iyz>0</iyz><izz>0.03</izz></inertia>\
    </inertial></link>\
    <link name='link_1'><inertial><pose>0 0 0.5 0 0 0</pose><mass>0.01</mass><inertia>\
    <ixx>0.05</ixx><ixy>0</ixy><ixz>0</ixz><iyy>0.06</iyy><iyz>0</iyz><izz>0.03</izz></inertia>\
    </inertial></link>\
    <link name='link_2'><inertial><pose>0 0 1.1 0 0 0</pose><mass>0.01</mass><inertia>\
    <ixx>0.05</ixx><ixy>0</ixy><ixz>0</ixz><iyy>0.06</iyy><iyz>0</iyz><izz>0.03</izz></inertia>\
    </inertial></link>\
    <joint name='joint_1' type='revolute'><pose>0 0 0.2 0 0 0</pose><child>link_1</child>\
    <parent>link_0</parent><axis><xyz>0 0 1</xyz></axis></joint>\
    <joint name='joint_2' type='revolute'><pose>0 0 0.8 0 0 0</pose><child>link_2</child>\
    <parent>link_1</parent><axis><xyz>0 1 0</xyz></axis></joint></model></sdf>";

/// The fuzz case of [`LIGHT_RR`] spun at q̇₂ = 1e12 rad/s, forward dynamics: velocity products
/// of ~1e22 sum to a q̈₁ of ~1e11. The elimination is backward stable relative to the system's
/// largest terms, so a generic ordering (`nd`) answered with a residual of 3e-5 of the
/// equations' terms (q̈₁ = −1.28870e11 for classic's −1.28904e11) until such inputs were
/// refined (`fgdyn_dynamics::refines`): every ordering now satisfies the equations to rounding.
#[test]
fn extreme_velocities_are_refined_to_the_equations() {
    let robot = Robot::from_sdf_str(LIGHT_RR, "light_rr.sdf").unwrap();
    let n = robot.dof();
    assert_eq!(n, 2);
    let forward = DynamicsGraph::new(&robot, &vec![Known::Tau; n]).unwrap();
    let g = classic::Gravity::default();
    let mut worst = 0.0f64;
    let tau = [0.5430120255502695, 1.396371809666081];
    let states = [
        ([0.555545592254922, -0.0913522020883315], 1e12),
        ([1.2, 2.1], -3e11),
        ([-2.9, 0.4], 1e9),
    ];
    for (q, qd2) in states {
        let qd = [-2.0426633865426904, qd2];
        let reference = classic::aba(&robot, &q, &qd, &tau, &g, None).unwrap();
        assert!(relative_residual(&robot, &q, &qd, &reference, &tau) <= 1e-12);
        for ordering in Ordering::all() {
            let Ok(plan) = forward.plan(&ordering) else {
                continue;
            };
            let out = plan.solve(&Input::new(&q, &qd, &[0.0; 2], &tau)).unwrap();
            let r = relative_residual(&robot, &q, &qd, &out.qdd, &out.tau);
            worst = worst.max(r);
            for (a, b) in out.qdd.iter().zip(&reference) {
                assert!(
                    (a - b).abs() <= 1e-9 * (1.0 + b.abs()),
                    "{}: qdd {:?}, classic {reference:?} (residual {r:e})",
                    ordering.name(),
                    out.qdd
                );
            }
        }
    }
    assert!(worst <= 1e-12, "largest residual {worst:e}");
    // A batch (the lane executor for the ordinary states) hands the extreme ones to the scalar
    // solve, which refines them: the same bits as a single solve.
    let plan = forward.plan(&Ordering::Aba).unwrap();
    assert!(plan.plan().is_compiled());
    let qds: Vec<[f64; 2]> = (0..11).map(|k| [0.3, [1e12, 0.7, -2.0][k % 3]]).collect();
    let qs: Vec<[f64; 2]> = (0..11)
        .map(|k| [0.1 * k as f64, 0.5 - 0.05 * k as f64])
        .collect();
    let inputs: Vec<Input> = (0..11)
        .map(|k| Input::new(&qs[k], &qds[k], &[0.0; 2], &tau))
        .collect();
    let mut outs = vec![plan.new_output(); inputs.len()];
    fgdyn_dynamics::solve_batch(&plan, &inputs, &mut outs, 1).unwrap();
    for (input, out) in inputs.iter().zip(&outs) {
        let single = plan.solve(input).unwrap();
        if fgdyn_dynamics::refines(input) {
            assert_eq!(out.qdd, single.qdd, "qd {:?}", input.qd);
        }
        for (a, b) in out.qdd.iter().zip(&single.qdd) {
            let qd = input.qd;
            assert!(
                (a - b).abs() <= 1e-12 * b.abs().max(1.0),
                "qd {qd:?}: batch {a}, single {b}"
            );
        }
    }
}

/// The fuzz cases no solver could agree on: a link of 1.7e308 kg m² (its products overflow in
/// one formulation and meet exact zeros in another) and q̇ = 1e150 (velocity products of 1e300
/// next to a light body: classic answered, some orderings missed the equations by their whole
/// size). Both are now refused before any solver runs, by the model's one rule
/// (`fgdyn_model::MAX_MAGNITUDE`, `fgdyn_model::in_range`): the same error from classic and
/// from the graph under every ordering, naming the element or the entry.
#[test]
fn a_model_or_state_beyond_1e100_is_refused_by_every_solver() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/rrr.urdf"
    ))
    .unwrap();
    let i = text.find("<link name=\"link2\"").unwrap();
    let j = i + text[i..].find("iyy=\"").unwrap();
    let huge = format!("{}iyy=\"1.7e308\" unused=\"{}", &text[..j], &text[j + 5..]);
    let err = Robot::from_urdf_str(&huge, "rrr_huge.urdf")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("rrr_huge.urdf") && err.contains("link \"link2\"") && err.contains("1e100"),
        "{err}"
    );
    let robot = Robot::from_urdf_str(&text, "rrr.urdf").unwrap();
    let n = robot.dof();
    let g = classic::Gravity::default();
    let (q, tau) = (vec![0.3; n], vec![1.0; n]);
    let mut qd = vec![0.5; n];
    qd[1] = 1e150;
    let classic_err = classic::aba(&robot, &q, &qd, &tau, &g, None)
        .unwrap_err()
        .to_string();
    assert!(
        classic_err.contains("qd[1]") && classic_err.contains("1e100"),
        "{classic_err}"
    );
    let graph = DynamicsGraph::new(&robot, &vec![Known::Tau; n]).unwrap();
    for ordering in Ordering::all() {
        let Ok(plan) = graph.plan(&ordering) else {
            continue;
        };
        let e = plan
            .solve(&Input::new(&q, &qd, &vec![0.0; n], &tau))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("qd[1]") && e.contains("1e100"),
            "{}: {e}",
            ordering.name()
        );
    }
    // Just inside the bound the state is solved, and agrees with classic.
    qd[1] = 1e6;
    let reference = classic::aba(&robot, &q, &qd, &tau, &g, None).unwrap();
    let out = graph
        .plan(&Ordering::Aba)
        .unwrap()
        .solve(&Input::new(&q, &qd, &vec![0.0; n], &tau))
        .unwrap();
    for (a, b) in reference.iter().zip(&out.qdd) {
        assert!(
            (a - b).abs() <= 1e-9 * (1.0 + a.abs()),
            "{reference:?} vs {:?}",
            out.qdd
        );
    }
}

/// The fuzz case of the planar 2R arm with link1 at 1e9 kg (the other at 1 kg), hybrid
/// dynamics (τ given at joint1, q̈ at joint2): well posed (the equilibrated graph system has a
/// condition of about 15), but the rank test of `amd`, `colamd` and others compared pivots
/// with block magnitudes of 1e9 and refused ("rank deficient when eliminating F[2]"). The
/// refusal is judged again by `second_opinion` (equilibrated, singular values: one rule
/// whatever the ordering), so every ordering now solves it and agrees with classic. Without
/// the second opinion this test fails under `amd`.
#[test]
fn a_heavy_link_next_to_a_light_one_gets_the_same_verdict_from_every_ordering() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/planar_rr.urdf"
    ))
    .unwrap();
    let i = text.find("<link name=\"link1\"").unwrap();
    let j = i + text[i..].find("<mass value=\"").unwrap();
    let k = j + text[j..].find("/>").unwrap();
    let text = format!("{}<mass value=\"1e9\"{}", &text[..j], &text[k..]);
    let robot = Robot::from_urdf_str(&text, "planar_rr_heavy.urdf").unwrap();
    let n = robot.dof();
    let known = [Known::Tau, Known::Qdd];
    let g = classic::Gravity::default();
    let graph = DynamicsGraph::new(&robot, &known).unwrap();
    let mut solved = 0;
    for [q, qd, x] in states(n) {
        let tau: Vec<f64> = x.iter().map(|v| 10.0 * v).collect();
        let (qdd_ref, tau_ref) = classic::hybrid(&robot, &q, &qd, &known, &x, &tau, &g, None)
            .expect("classic solves it");
        for ordering in Ordering::all() {
            let Ok(plan) = graph.plan(&ordering) else {
                continue;
            };
            let out = plan
                .solve(&Input::new(&q, &qd, &x, &tau))
                .unwrap_or_else(|e| panic!("{}: {e}", ordering.name()));
            for (a, b) in qdd_ref
                .iter()
                .chain(&tau_ref)
                .zip(out.qdd.iter().chain(&out.tau))
            {
                assert!(
                    (a - b).abs() <= 1e-6 * (1.0 + a.abs().max(b.abs())),
                    "{}: {:?} {:?} vs classic {qdd_ref:?} {tau_ref:?}",
                    ordering.name(),
                    out.qdd,
                    out.tau
                );
            }
            solved += 1;
        }
    }
    assert!(solved >= 4 * 5, "{solved} solves");
}

/// Ordinary robots pay nothing for the checks of wide-range models: no bundled or reference
/// robot is `wide_range` (so their solves are not checked, and batches stay on the lanes),
/// while the fuzz's lever arm of 1e10 next to 1e-5 is.
/// The fuzz case of GTDynamics' simple RR arm at q̇₂ = 1e12, forward dynamics: the velocity
/// products are 1e21 in the wrench balances, while the torques and accelerations of the joints
/// are of order 1 and 1e11 (the centripetal forces act along the links: RNEA's and ABA's
/// exact zeros keep them out of the joint rows). `amd` and `nd` eliminated them into those
/// rows: q̈₂ = 5.3e6 and 43.410 where classic says 43.412 (torques missed by 1e5), and
/// refinement cannot help, its residual being noise of the same size. Generic orderings now
/// check every solve and solve such a state again under `aba`.
#[test]
fn a_generic_ordering_does_not_miss_what_aba_keeps_exact() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let robot = Robot::from_file(format!(
        "{root}/tests/reference/models/gtdynamics/simple_rr.sdf"
    ))
    .unwrap();
    let forward = DynamicsGraph::new(&robot, &[Known::Tau; 2]).unwrap();
    let g = classic::Gravity::default();
    let (q, qd) = (
        [0.5402788900660722, -1.67609226169629],
        [1.759618480226095, 1e12],
    );
    let tau = [1e-300, 2.666305123939419];
    let reference = classic::aba(&robot, &q, &qd, &tau, &g, None).unwrap();
    assert!(relative_residual(&robot, &q, &qd, &reference, &tau) <= 1e-12);
    for ordering in Ordering::all() {
        let plan = forward.plan(&ordering).unwrap();
        let out = plan.solve(&Input::new(&q, &qd, &[0.0; 2], &tau)).unwrap();
        let r = relative_residual(&robot, &q, &qd, &out.qdd, &out.tau);
        assert!(r <= 1e-12, "{}: residual {r:e}", ordering.name());
        for (a, b) in out.qdd.iter().zip(&reference) {
            assert!(
                (a - b).abs() <= 1e-9 * (1.0 + b.abs()),
                "{}: qdd {:?}, classic {reference:?}",
                ordering.name(),
                out.qdd
            );
        }
    }
}

#[test]
fn only_wide_range_models_and_generic_orderings_have_every_solve_checked() {
    use fgdyn_dynamics::second_opinion::wide_range;
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    for dir in ["models", "tests/reference/models"] {
        for entry in std::fs::read_dir(format!("{root}/{dir}")).unwrap() {
            let path = entry.unwrap().path();
            let ext = path.extension().and_then(|e| e.to_str());
            if !matches!(ext, Some("urdf" | "sdf")) {
                continue;
            }
            let robot = Robot::from_file(&path).unwrap();
            assert!(!wide_range(&robot), "{}", path.display());
            if robot.loop_joints.is_empty() && robot.floating_base.is_none() {
                let forward = DynamicsGraph::new(&robot, &vec![Known::Tau; robot.dof()]).unwrap();
                for ordering in Ordering::all() {
                    let plan = forward.plan(&ordering).unwrap();
                    let named = matches!(ordering, Ordering::Rnea | Ordering::Crba | Ordering::Aba);
                    assert_eq!(plan.checks_every_solve(), !named, "{}", ordering.name());
                }
            }
        }
    }
    assert!(wide_range(&planar_rr_with_com("link1", "1e10 0 1e-5")));
    assert!(!wide_range(&planar_rr_with_com("link1", "0.5 0 1e-5")));
}
