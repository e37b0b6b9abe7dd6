//! Rigid contacts against Pinocchio's values (tests/reference/solo12_contacts.json: four point
//! feet; g1_contacts.json: two 6d ankles): `J`, `γ = J̇ v`, forward dynamics (KKT, agrees with
//! `pin.constraintDynamics`) and inverse dynamics (minimum-norm λ), every case, ≤ 1e-9. And
//! identities: forward(inverse) = id, contact accelerations vanish, a robot standing still
//! carries its weight, a fixed-base arm pushing on a wall; and the errors.

#![allow(non_snake_case)]

use fgdyn_classic::*;
use fgdyn_model::{Contact, ContactFrame, ContactKind, Robot};
use fgdyn_spatial::Vec3;
use fgdyn_testdata::{assert_close, reference_dir};
use nalgebra::{DMatrix, DVector};
use serde_json::Value;

use fgdyn_testdata::{floats as vec, reference_json as load};

fn mat(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().flat_map(vec).collect()
}

fn setup(r: &Value) -> (Robot, Vec<Contact>) {
    let robot = Robot::from_urdf_file(reference_dir().join(r["urdf"].as_str().unwrap()))
        .unwrap()
        .with_floating_base();
    let names: Vec<String> = robot.joint_layout().into_iter().map(|s| s.name).collect();
    let want: Vec<String> = r["joint_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap().to_string())
        .collect();
    assert_eq!(names, want);
    // The reference's entries less their row counts: the library's JSON form of contacts.
    let form: Value = (r["contacts"].as_array().unwrap().iter())
        .map(|c| serde_json::json!({"link": c["link"], "type": c["type"]}))
        .collect();
    let contacts = robot.contacts_from_json(&form).unwrap();
    (robot, contacts)
}

/// Row-major flattening of a matrix.
fn flat(m: &DMatrix<f64>) -> Vec<f64> {
    (0..m.nrows() * m.ncols())
        .map(|k| m[(k / m.ncols(), k % m.ncols())])
        .collect()
}

fn check(name: &str) {
    let r = load(name);
    let (robot, contacts) = setup(&r);
    let g = Gravity(Vec3::from_column_slice(&vec(&r["gravity"])));
    let mut data = Data::new(&robot);
    let mut worst = [0.0f64; 6];
    for case in r["cases"].as_array().unwrap() {
        let (q, v) = (vec(&case["q"]), vec(&case["v"]));
        let cj = contact_jacobian(&robot, &mut data, &q, &v, &contacts).unwrap();
        worst[0] = worst[0].max(assert_close("J", &flat(&cj.j), &mat(&case["J"])));
        worst[1] = worst[1].max(assert_close(
            "gamma",
            cj.gamma.as_slice(),
            &vec(&case["gamma"]),
        ));
        // Forward: tau on the joints, the root unactuated.
        let fw = &case["forward"];
        let mut tau = vec![0.0; 6];
        tau.extend(vec(&fw["tau"]));
        let s = forward_contacts(&robot, &mut data, &q, &v, &tau, &contacts, &g, None).unwrap();
        worst[2] = worst[2].max(assert_close("forward a", &s.qdd, &vec(&fw["a"])));
        worst[3] = worst[3].max(assert_close("forward lam", &s.lambda, &vec(&fw["lam"])));
        // Inverse: minimum-norm lam of the base rows, then tau.
        let inv = &case["inverse"];
        let s = inverse_contacts(
            &robot,
            &mut data,
            &q,
            &v,
            &vec(&inv["a"]),
            &contacts,
            &g,
            None,
        )
        .unwrap();
        worst[4] = worst[4].max(assert_close("inverse tau", &s.tau[6..], &vec(&inv["tau"])));
        assert!(s.tau[..6].iter().all(|&t| t == 0.0), "root unactuated");
        worst[5] = worst[5].max(assert_close("inverse lam", &s.lambda, &vec(&inv["lam"])));
        // Pinocchio's own forward(inverse): the reference inverse τ gives its a and λ.
        let mut tau = vec![0.0; 6];
        tau.extend(vec(&inv["tau"]));
        let back = forward_contacts(&robot, &mut data, &q, &v, &tau, &contacts, &g, None).unwrap();
        worst[2] = worst[2].max(assert_close(
            "forward(inverse tau) a",
            &back.qdd,
            &vec(&inv["a"]),
        ));
        worst[3] = worst[3].max(assert_close(
            "forward(inverse tau) lam",
            &back.lambda,
            &vec(&inv["lam"]),
        ));
        // The output convention: 6d = [moment; force] in link axes, point = the force.
        let lam = vec(&inv["lam"]);
        let mut at = 0;
        for (c, w) in contacts.iter().zip(&s.wrenches) {
            let l = &lam[at..at + c.rows()];
            let want: Vec<f64> = match c.kind {
                ContactKind::SixD => l[3..].iter().chain(&l[..3]).copied().collect(),
                ContactKind::Point => {
                    let rot = cj.world_T_link[contacts.iter().position(|x| x == c).unwrap()].rot;
                    (rot.transpose() * Vec3::from_column_slice(l))
                        .as_slice()
                        .to_vec()
                }
            };
            assert_close("wrench (output convention)", w, &want);
            at += c.rows();
        }
    }
    eprintln!(
        "{name}: max error J {:.1e} gamma {:.1e} forward a {:.1e} lam {:.1e} inverse tau {:.1e} lam {:.1e}",
        worst[0], worst[1], worst[2], worst[3], worst[4], worst[5]
    );
}

#[test]
fn solo12_contacts() {
    check("solo12_contacts");
}

#[test]
fn g1_contacts() {
    check("g1_contacts");
}

/// forward(inverse) returns q̈ and λ; the contact accelerations of forward vanish; the
/// dynamics (C2) hold with the reference M and h.
#[test]
fn identities() {
    for name in ["solo12_contacts", "g1_contacts"] {
        let r = load(name);
        let (robot, contacts) = setup(&r);
        let g = Gravity::default();
        let mut data = Data::new(&robot);
        let mut worst = [0.0f64; 4];
        for case in r["cases"].as_array().unwrap() {
            let (q, v) = (vec(&case["q"]), vec(&case["v"]));
            let a = vec(&case["inverse"]["a"]);
            let inv = inverse_contacts(&robot, &mut data, &q, &v, &a, &contacts, &g, None).unwrap();
            let fw =
                forward_contacts(&robot, &mut data, &q, &v, &inv.tau, &contacts, &g, None).unwrap();
            // q̈ back to rounding in the force metric, ‖M (q̈' − q̈)‖ ≤ 1e-10 max(1, |τ|): Solo's
            // light lower legs (about 1e-5 kg m²) turn τ's rounding (1e-13) into 1e-9 of q̈,
            // so q̈ itself is held to 1e-8.
            let nv = robot.nv();
            let m = DMatrix::from_row_slice(nv, nv, &mat(&case["M"]));
            let da = DVector::from_column_slice(&fw.qdd) - DVector::from_column_slice(&a);
            let tscale = inv.tau.iter().fold(1.0f64, |m, x| m.max(x.abs()));
            let mda = (&m * &da).amax();
            assert!(mda <= 1e-10 * tscale, "{name}: |M (a' - a)| = {mda:e}");
            assert!(da.amax() <= 1e-8, "{name}: |a' - a| = {:e}", da.amax());
            worst[0] = worst[0].max(mda);
            worst[1] = worst[1].max(assert_close(
                "forward(inverse) lam",
                &fw.lambda,
                &inv.lambda,
            ));
            let lscale = inv.lambda.iter().fold(1.0f64, |m, x| m.max(x.abs()));
            // J a + gamma = 0 with the reference J and gamma.
            let nv = robot.nv();
            let jref = DMatrix::from_row_slice(vec(&case["gamma"]).len(), nv, &mat(&case["J"]));
            let acc = &jref * DVector::from_column_slice(&fw.qdd)
                + DVector::from_vec(vec(&case["gamma"]));
            assert!(
                acc.amax() <= 1e-10,
                "{name}: contact acceleration {:e}",
                acc.amax()
            );
            worst[2] = worst[2].max(acc.amax());
            // M a + h = tau + Jᵀ lam with the reference M, h.
            let m = DMatrix::from_row_slice(nv, nv, &mat(&case["M"]));
            let res = &m * DVector::from_column_slice(&fw.qdd) + DVector::from_vec(vec(&case["h"]))
                - DVector::from_column_slice(&inv.tau)
                - jref.transpose() * DVector::from_column_slice(&fw.lambda);
            assert!(
                res.amax() <= 1e-9 * lscale,
                "{name}: dynamics residual {:e}",
                res.amax()
            );
            worst[3] = worst[3].max(res.amax());
        }
        eprintln!(
            "{name}: forward(inverse) |M (a' - a)| {:.1e} lam {:.1e}; |J a + gamma| {:.1e}; dynamics residual {:.1e}",
            worst[0], worst[1], worst[2], worst[3]
        );
    }
}

/// Standing still on four feet: the contact forces sum to the weight (inverse at q̈ = 0, and
/// forward of its τ gives q̈ = 0 and the same forces), in world axes and in link axes.
#[test]
fn standing_still_carries_the_weight() {
    let r = load("solo12_contacts");
    let (robot, mut contacts) = setup(&r);
    let g = Gravity::default();
    let weight = robot.moving_mass() * 9.81;
    let mut data = Data::new(&robot);
    let nv = robot.nv();
    for case in r["cases"].as_array().unwrap() {
        let q = vec(&case["q"]);
        let zeros = vec![0.0; nv];
        for frame in [ContactFrame::World, ContactFrame::Link] {
            for c in &mut contacts {
                c.frame = frame;
            }
            let inv = inverse_contacts(&robot, &mut data, &q, &zeros, &zeros, &contacts, &g, None)
                .unwrap();
            let fw = forward_contacts(&robot, &mut data, &q, &zeros, &inv.tau, &contacts, &g, None)
                .unwrap();
            // q̈ = 0 to rounding in the force metric (see `identities`).
            let m = mass_matrix_ff(&robot, &q).unwrap();
            let ma = (&m * DVector::from_column_slice(&fw.qdd)).amax();
            assert!(ma <= 1e-10 * weight, "|M a| = {ma:e}");
            assert!(fw.qdd.iter().all(|x| x.abs() < 1e-8), "{:?}", fw.qdd);
            let cj = contact_jacobian(&robot, &mut data, &q, &zeros, &contacts).unwrap();
            let mut sum = Vec3::zeros();
            for (k, w) in fw.wrenches.iter().enumerate() {
                let f = Vec3::from_column_slice(w);
                sum += match frame {
                    ContactFrame::World => f,
                    ContactFrame::Link => cj.world_T_link[k].rot * f,
                };
            }
            assert!(
                (sum - Vec3::new(0.0, 0.0, weight)).amax() <= 1e-9 * weight,
                "{frame:?}: {sum:?} vs weight {weight}"
            );
        }
    }
}

fn ur5() -> Robot {
    Robot::from_urdf_file(reference_dir().join("models/ur5.urdf")).unwrap()
}

/// A fixed-base UR5 pushing on a wall with its tool: at rest, τ = g(q) + Jᵀ f holds the arm
/// still while the wall pushes back with −f; in motion, the tool point's acceleration vanishes.
/// Inverse dynamics on a fixed base gives λ = 0 and τ = RNEA (documented).
#[test]
fn fixed_base_arm_pushing_on_a_wall() {
    let robot = ur5();
    let g = Gravity::default();
    let n = robot.dof();
    let mut data = Data::new(&robot);
    let q = [0.3, -1.2, 1.5, -0.8, 1.4, 0.2];
    let push = Vec3::new(12.0, -3.0, 5.0); // the force of the tool on the wall, world axes
    for frame in [ContactFrame::World, ContactFrame::Link] {
        let tool = robot.contact("tool0", ContactKind::Point, frame).unwrap();
        let contacts = vec![tool];
        let zeros = vec![0.0; n];
        let cj = contact_jacobian(&robot, &mut data, &q, &zeros, &contacts).unwrap();
        let gq = gravity_torques(&robot, &q, &g).unwrap();
        let tau: Vec<f64> = (0..n)
            .map(|k| gq[k] + (cj.j.column(k).transpose() * push)[0])
            .collect();
        let s = forward_contacts(&robot, &mut data, &q, &zeros, &tau, &contacts, &g, None).unwrap();
        assert!(s.qdd.iter().all(|x| x.abs() < 1e-9), "{:?}", s.qdd);
        let want = match frame {
            ContactFrame::World => -push,
            ContactFrame::Link => -(cj.world_T_link[0].rot.transpose() * push),
        };
        let got = Vec3::from_column_slice(&s.wrenches[0]);
        assert!((got - want).amax() < 1e-9, "{frame:?}: {got:?} vs {want:?}");
        // In motion: the contact point does not accelerate; inverse = RNEA with λ = 0.
        let qd = {
            // A velocity with J qd = 0: project a random one on the null space of J.
            let v = DVector::from_vec(vec![0.4, -0.3, 0.2, 0.5, -0.6, 0.1]);
            let j = &cj.j;
            let jjt = j * j.transpose();
            v.clone() - j.transpose() * jjt.cholesky().unwrap().solve(&(j * &v))
        };
        let qd = qd.as_slice().to_vec();
        let tau = vec![1.0, -2.0, 0.5, 0.3, -0.2, 0.1];
        let s = forward_contacts(&robot, &mut data, &q, &qd, &tau, &contacts, &g, None).unwrap();
        let cj = contact_jacobian(&robot, &mut data, &q, &qd, &contacts).unwrap();
        let acc = &cj.j * DVector::from_column_slice(&s.qdd) + &cj.gamma;
        assert!(acc.amax() < 1e-10, "contact acceleration {:e}", acc.amax());
        let inv =
            inverse_contacts(&robot, &mut data, &q, &qd, &s.qdd, &contacts, &g, None).unwrap();
        assert!(inv.lambda.iter().all(|&x| x == 0.0));
        let rnea_tau = rnea(&robot, &q, &qd, &s.qdd, &g, None).unwrap();
        assert_eq!(inv.tau, rnea_tau);
        let back =
            forward_contacts(&robot, &mut data, &q, &qd, &inv.tau, &contacts, &g, None).unwrap();
        for (x, y) in back.qdd.iter().zip(&s.qdd) {
            assert!((x - y).abs() < 1e-9, "forward(inverse) on a fixed base");
        }
        assert!(
            back.lambda.iter().all(|x| x.abs() < 1e-9),
            "{:?}",
            back.lambda
        );
    }
}

/// The classical point acceleration γ against a finite difference of the point's world
/// velocity along the motion (q̈ = 0), on a fixed-base arm in motion (J v ≠ 0, so classical
/// and spatial accelerations differ), and J against differences of the link position.
#[test]
fn point_rows_against_finite_differences() {
    let robot = ur5();
    let mut data = Data::new(&robot);
    let c = vec![robot
        .contact("tool0", ContactKind::Point, ContactFrame::World)
        .unwrap()];
    let q = [0.3, -1.2, 1.5, -0.8, 1.4, 0.2];
    let qd = [0.7, -0.4, 0.9, 0.3, -0.5, 0.8];
    let pos = |q: &[f64]| -> Vec3 {
        let poses = robot.link_poses(q).unwrap();
        poses.iter().find(|(n, _)| n == "tool0").unwrap().1.trans
    };
    let cj = contact_jacobian(&robot, &mut data, &q, &qd, &c).unwrap();
    let eps = 1e-6;
    for k in 0..robot.dof() {
        let (mut qp, mut qm) = (q.to_vec(), q.to_vec());
        qp[k] += eps;
        qm[k] -= eps;
        let d = (pos(&qp) - pos(&qm)) / (2.0 * eps);
        for r in 0..3 {
            assert!((cj.j[(r, k)] - d[r]).abs() < 1e-8, "J[{r},{k}]");
        }
    }
    // p̈ at q̈ = 0 = d/dt (J(q) q̇) along q(t) = q + t q̇.
    let vel = |t: f64| -> DVector<f64> {
        let qt: Vec<f64> = q.iter().zip(&qd).map(|(a, b)| a + t * b).collect();
        let cj = contact_jacobian(&robot, &mut Data::new(&robot), &qt, &qd, &c).unwrap();
        &cj.j * DVector::from_column_slice(&qd)
    };
    let h = 1e-5;
    let fd = (vel(h) - vel(-h)) / (2.0 * h);
    assert!((&fd - &cj.gamma).amax() < 1e-7, "{fd} vs {}", cj.gamma);
}

#[test]
fn errors() {
    let r = load("solo12_contacts");
    let (robot, contacts) = setup(&r);
    let g = Gravity::default();
    let mut data = Data::new(&robot);
    let case = &r["cases"][0];
    let (q, v) = (vec(&case["q"]), vec(&case["v"]));
    let nv = robot.nv();
    // Two contacts holding the same foot: rank deficient, named.
    let mut twice = contacts.clone();
    twice.push(
        robot
            .contact("FL_FOOT", ContactKind::SixD, ContactFrame::Link)
            .unwrap(),
    );
    let e = forward_contacts(&robot, &mut data, &q, &v, &vec![0.0; nv], &twice, &g, None)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with(
            "rank-deficient contacts: \"FL_FOOT\" (point), \"FL_FOOT\" (6d) constrain dependent motions (contact Jacobian of rank 15 for 18 rows, over the joints whose qdd is solved)"
        ),
        "{e}"
    );
    // An acceleration that moves the feet.
    let mut a = vec(&case["inverse"]["a"]);
    a[8] += 1.0;
    let e = inverse_contacts(&robot, &mut data, &q, &v, &a, &contacts, &g, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("not consistent with contact \"FL_FOOT\""), "{e}");
    // One point foot cannot hold the robot still: the base rows have no solution.
    let one = vec![contacts[0].clone()];
    let zeros = vec![0.0; nv];
    let e = inverse_contacts(&robot, &mut data, &q, &zeros, &zeros, &one, &g, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("unactuated base needs a wrench"), "{e}");
    // Bad vectors.
    let e = forward_contacts(
        &robot,
        &mut data,
        &q,
        &v,
        &vec![0.0; nv - 1],
        &contacts,
        &g,
        None,
    )
    .unwrap_err();
    assert!(e.to_string().contains("entries"), "{e}");
    let mut bad = vec![0.0; nv];
    bad[7] = f64::NAN;
    assert!(forward_contacts(&robot, &mut data, &q, &v, &bad, &contacts, &g, None).is_err());
    // A contact of another robot.
    let fixed = ur5();
    let e = contact_jacobian(
        &fixed,
        &mut Data::new(&fixed),
        &[0.0; 6],
        &[0.0; 6],
        &contacts,
    )
    .unwrap_err();
    assert!(e.to_string().contains("not resolved on robot"), "{e}");
}

/// 6d wrenches in world axes about the world origin: `[R m + p × R f; R f]` of the link-frame
/// wrench, with `R`, `p` the link's world pose from the model's forward kinematics.
#[test]
fn six_d_wrenches_in_the_world_frame() {
    let r = load("g1_contacts");
    let (robot, contacts) = setup(&r);
    let world: Vec<Contact> = contacts
        .iter()
        .map(|c| Contact {
            frame: ContactFrame::World,
            ..c.clone()
        })
        .collect();
    let g = Gravity::default();
    let mut data = Data::new(&robot);
    for case in r["cases"].as_array().unwrap().iter().take(3) {
        let (q, v, a) = (vec(&case["q"]), vec(&case["v"]), vec(&case["inverse"]["a"]));
        let local = inverse_contacts(&robot, &mut data, &q, &v, &a, &contacts, &g, None).unwrap();
        let global = inverse_contacts(&robot, &mut data, &q, &v, &a, &world, &g, None).unwrap();
        assert_eq!(local.lambda, global.lambda);
        let poses = robot.link_poses(&q).unwrap();
        for (k, c) in contacts.iter().enumerate() {
            let pose = &poses.iter().find(|(n, _)| *n == c.link).unwrap().1;
            let w = &local.wrenches[k];
            let (m, f) = (Vec3::new(w[0], w[1], w[2]), Vec3::new(w[3], w[4], w[5]));
            let fw = pose.rot * f;
            let mw = pose.rot * m + pose.trans.cross(&fw);
            let want: Vec<f64> = mw.iter().chain(fw.iter()).copied().collect();
            let scale = want.iter().fold(1.0f64, |s, x| s.max(x.abs()));
            for (x, y) in global.wrenches[k].iter().zip(&want) {
                assert!((x - y).abs() <= 1e-12 * scale, "{}: {x} vs {y}", c.link);
            }
        }
    }
}

/// A 6d contact on the floating base itself holds the base: `J = [I 0]`, `γ = 0`, and forward
/// dynamics leaves the base still (the legs move as on a fixed base: their q̈ equal ABA's of
/// the fixed-base robot at the same state).
#[test]
fn a_six_d_contact_on_the_base_bolts_it_down() {
    let r = load("solo12_contacts");
    let (robot, _) = setup(&r);
    let base = vec![robot
        .contact(&robot.root_link, ContactKind::SixD, ContactFrame::Link)
        .unwrap()];
    let fixed = Robot::from_urdf_file(reference_dir().join("models/solo12.urdf")).unwrap();
    let mut data = Data::new(&robot);
    let nv = robot.nv();
    for case in r["cases"].as_array().unwrap().iter().take(3) {
        let q = vec(&case["q"]);
        let mut v = vec(&case["v"]);
        v[..6].fill(0.0);
        let cj = contact_jacobian(&robot, &mut data, &q, &v, &base).unwrap();
        for i in 0..6 {
            for k in 0..nv {
                assert_eq!(cj.j[(i, k)], if i == k { 1.0 } else { 0.0 });
            }
            assert_eq!(cj.gamma[i], 0.0);
        }
        let mut tau = vec![0.0; 6];
        tau.extend(vec(&case["forward"]["tau"]));
        // Gravity in the base frame, for the fixed-base robot whose world is the base frame.
        let world_T_base = robot.split_q(&q).unwrap().0;
        let g_base = Gravity(world_T_base.rot.transpose() * Vec3::new(0.0, 0.0, -9.81));
        let g = Gravity::default();
        let s = forward_contacts(&robot, &mut data, &q, &v, &tau, &base, &g, None).unwrap();
        assert!(
            s.qdd[..6].iter().all(|x| x.abs() < 1e-12),
            "{:?}",
            &s.qdd[..6]
        );
        let a_fixed = aba(&fixed, &q[7..], &v[6..], &tau[6..], &g_base, None).unwrap();
        assert_close("legs as on a fixed base", &s.qdd[6..], &a_fixed);
    }
}

/// Hybrid dynamics with contacts against Pinocchio's forward solution: some joints q̈-known
/// (Pinocchio's `a`; Solo: the front-left leg; G1: waist and arms), the others and the root
/// τ-known (its `tau`, 0) give back Pinocchio's `a`, `λ` and `tau`.
#[test]
fn hybrid_matches_pinocchio_forward() {
    for (name, qdd_known) in [("solo12_contacts", 0..3), ("g1_contacts", 12..29)] {
        let r = load(name);
        let (robot, contacts) = setup(&r);
        let g = Gravity::default();
        let n = robot.dof();
        let mut known = vec![Known::Tau; n + 1];
        for j in qdd_known.clone() {
            known[1 + j] = Known::Qdd;
        }
        let mut data = Data::new(&robot);
        let mut worst = [0.0f64; 3];
        for case in r["cases"].as_array().unwrap() {
            let (q, v) = (vec(&case["q"]), vec(&case["v"]));
            let fw = &case["forward"];
            let (a, lam) = (vec(&fw["a"]), vec(&fw["lam"]));
            let mut tau = vec![0.0; 6];
            tau.extend(vec(&fw["tau"]));
            let mut qdd_in = a.clone();
            qdd_in[..6].fill(f64::NAN); // unknown entries are ignored
            let mut tau_in = tau.clone();
            for j in qdd_known.clone() {
                tau_in[6 + j] = f64::NAN;
            }
            let s = hybrid_contacts(
                &robot, &mut data, &q, &v, &known, &qdd_in, &tau_in, &contacts, &g, None,
            )
            .unwrap();
            worst[0] = worst[0].max(assert_close("hybrid a", &s.qdd, &a));
            worst[1] = worst[1].max(assert_close("hybrid lam", &s.lambda, &lam));
            worst[2] = worst[2].max(assert_close("hybrid tau", &s.tau, &tau));
        }
        eprintln!(
            "{name}: hybrid max error a {:.1e} lam {:.1e} tau {:.1e}",
            worst[0], worst[1], worst[2]
        );
        // The root q̈-known (unactuated), the same joints τ-known, against Pinocchio's inverse
        // solution: the minimum-norm λ of the larger system is the inverse one's.
        let mut k = known.clone();
        k[0] = Known::Qdd;
        for case in r["cases"].as_array().unwrap() {
            let (q, v) = (vec(&case["q"]), vec(&case["v"]));
            let inv = &case["inverse"];
            let (a, lam) = (vec(&inv["a"]), vec(&inv["lam"]));
            let mut tau = vec![0.0; 6];
            tau.extend(vec(&inv["tau"]));
            let s = hybrid_contacts(&robot, &mut data, &q, &v, &k, &a, &tau, &contacts, &g, None)
                .unwrap();
            worst[0] = worst[0].max(assert_close("hybrid (root qdd) a", &s.qdd, &a));
            worst[1] = worst[1].max(assert_close("hybrid (root qdd) lam", &s.lambda, &lam));
            worst[2] = worst[2].max(assert_close("hybrid (root qdd) tau", &s.tau, &tau));
        }
        eprintln!(
            "{name}: hybrid (both kinds) max error a {:.1e} lam {:.1e} tau {:.1e}",
            worst[0], worst[1], worst[2]
        );
        let case = &r["cases"][0];
        let (q, v) = (vec(&case["q"]), vec(&case["v"]));
        let nv = robot.nv();
        let a = vec(&case["inverse"]["a"]);
        let all = vec![Known::Qdd; n + 1];
        let s = hybrid_contacts(
            &robot,
            &mut data,
            &q,
            &v,
            &all,
            &a,
            &vec![0.0; nv],
            &contacts,
            &g,
            None,
        )
        .unwrap();
        assert_close(
            "hybrid as inverse",
            &s.tau[6..],
            &vec(&case["inverse"]["tau"]),
        );
    }
}

/// On a fixed base: a hybrid split of a forward solution returns it; with too few τ-known
/// joints to move the contact, the error names it.
#[test]
fn hybrid_on_a_fixed_base() {
    let robot = ur5();
    let g = Gravity::default();
    let mut data = Data::new(&robot);
    let c = vec![robot
        .contact("tool0", ContactKind::Point, ContactFrame::Link)
        .unwrap()];
    let q = [0.3, -1.2, 1.5, -0.8, 1.4, 0.2];
    let qd = [0.0; 6];
    let tau = [1.0, -2.0, 0.5, 0.3, -0.2, 0.1];
    let fw = forward_contacts(&robot, &mut data, &q, &qd, &tau, &c, &g, None).unwrap();
    let known = [
        Known::Qdd,
        Known::Tau,
        Known::Tau,
        Known::Qdd,
        Known::Tau,
        Known::Tau,
    ];
    let s = hybrid_contacts(
        &robot, &mut data, &q, &qd, &known, &fw.qdd, &tau, &c, &g, None,
    )
    .unwrap();
    for (x, y) in s
        .qdd
        .iter()
        .chain(&s.tau)
        .chain(&s.lambda)
        .zip(fw.qdd.iter().chain(&tau).chain(&fw.lambda))
    {
        assert!((x - y).abs() < 1e-9, "{x} vs {y}");
    }
    let two = [
        Known::Qdd,
        Known::Qdd,
        Known::Qdd,
        Known::Qdd,
        Known::Tau,
        Known::Tau,
    ];
    let e = hybrid_contacts(
        &robot, &mut data, &q, &qd, &two, &fw.qdd, &tau, &c, &g, None,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("rank-deficient contacts: \"tool0\" (point)"),
        "{e}"
    );
}
