//! Rigid contacts in the graph, as closures to the world, against Pinocchio's values
//! (tests/reference/solo12_contacts.json: four point feet; g1_contacts.json: two 6d ankles)
//! under every ordering: forward dynamics with contacts (Pinocchio's `constraintDynamics`) and
//! inverse dynamics with the minimum-norm contact wrenches. Identities: forward(inverse) = id,
//! the contact accelerations vanish, a quadruped standing still carries its weight.

#![allow(non_snake_case)]

use fgdyn_dynamics::{DynamicsGraph, Input, LoopProblem, Ordering, Output, TreeJoint};
use fgdyn_model::{Contact, ContactKind, Robot};
use fgdyn_spatial::Vec3;
use serde_json::Value;

use fgdyn_testdata::{floats as vec, reference_dir, reference_json as load};

fn setup(r: &Value) -> (Robot, Vec<Contact>) {
    let robot = Robot::from_urdf_file(reference_dir().join(r["urdf"].as_str().unwrap()))
        .unwrap()
        .with_floating_base();
    // The reference's entries less their row counts: the library's JSON form of contacts.
    let form: Value = (r["contacts"].as_array().unwrap().iter())
        .map(|c| serde_json::json!({"link": c["link"], "type": c["type"]}))
        .collect();
    let contacts = robot.contacts_from_json(&form).unwrap();
    (robot, contacts)
}

/// The contact wrenches in the reference's convention: a point's force in world axes, a 6d
/// contact's [force; moment] in link axes.
fn lambda(out: &Output, contacts: &[Contact]) -> Vec<f64> {
    let mut lam = Vec::new();
    for (k, c) in contacts.iter().enumerate() {
        let w = &out.loop_wrench[k];
        let (m, f) = (Vec3::new(w[0], w[1], w[2]), Vec3::new(w[3], w[4], w[5]));
        match c.kind {
            ContactKind::Point => lam.extend((out.world_T_loop[k].rot * f).iter()),
            ContactKind::SixD => lam.extend(f.iter().chain(m.iter())),
        }
    }
    lam
}

/// The largest error, relative to max(1, |expected|) entry by entry.
fn err(got: &[f64], want: &[f64]) -> f64 {
    assert_eq!(got.len(), want.len());
    (got.iter().zip(want))
        .map(|(g, e)| (g - e).abs() / e.abs().max(1.0))
        .fold(0.0, f64::max)
}

fn problems(robot: &Robot, contacts: &[Contact]) -> [DynamicsGraph; 2] {
    let n = robot.dof();
    let forward = LoopProblem::forward(robot);
    let inverse = LoopProblem::inverse(&vec![true; n]).with_root(TreeJoint::Passive);
    [forward, inverse].map(|p| DynamicsGraph::with_contacts(robot, contacts, p).unwrap())
}

fn check(name: &str) {
    let r = load(name);
    let (robot, contacts) = setup(&r);
    let gravity = Vec3::from_column_slice(&vec(&r["gravity"]));
    let [forward, inverse] = problems(&robot, &contacts);
    assert!(
        inverse.is_min_norm(),
        "more contact unknowns than base rows"
    );
    let mut errors = Vec::new();
    for ordering in Ordering::all() {
        let o = ordering.name();
        let (fwd, inv) = (
            forward.plan(&ordering).unwrap(),
            inverse.plan(&ordering).unwrap(),
        );
        // The named orderings run forward dynamics with contacts on the compiled executor
        // (substitution and LU pivots only; closures pivot their own contact force).
        let named = matches!(ordering, Ordering::Rnea | Ordering::Crba | Ordering::Aba);
        assert_eq!(fwd.plan().is_compiled(), named, "{name} {o}: compiled");
        let mut worst = [0.0f64; 4];
        for case in r["cases"].as_array().unwrap() {
            let (q, v) = (vec(&case["q"]), vec(&case["v"]));
            let zeros = vec![0.0; robot.nv()];
            let fw = &case["forward"];
            let mut tau = vec![0.0; 6];
            tau.extend(vec(&fw["tau"]));
            let mut input = Input::new(&q, &v, &zeros, &tau);
            input.gravity = gravity;
            let out = fwd.solve(&input).unwrap();
            worst[0] = worst[0].max(err(&out.qdd, &vec(&fw["a"])));
            let lam = lambda(&out, &contacts);
            worst[1] = worst[1].max(err(&lam, &vec(&fw["lam"])));
            let iv = &case["inverse"];
            let a = vec(&iv["a"]);
            let mut input = Input::new(&q, &v, &a, &zeros);
            input.gravity = gravity;
            let out = match inv.solve(&input) {
                Ok(out) => out,
                Err(e) => {
                    eprintln!("{name} {o} inverse: {e}");
                    worst[2] = f64::INFINITY;
                    continue;
                }
            };
            worst[2] = worst[2].max(err(&out.tau[6..], &vec(&iv["tau"])));
            assert!(out.tau[..6].iter().all(|&t| t == 0.0), "root unactuated");
            let lam = lambda(&out, &contacts);
            worst[3] = worst[3].max(err(&lam, &vec(&iv["lam"])));
        }
        eprintln!(
            "{name} {o}: max error forward a {:.1e} lam {:.1e} inverse tau {:.1e} lam {:.1e}",
            worst[0], worst[1], worst[2], worst[3]
        );
        errors.push((o, worst.iter().fold(0.0f64, |m, x| m.max(*x))));
    }
    for (o, e) in errors {
        assert!(
            e <= 1e-9,
            "{name} {o}: error {e:e} (relative to max(1, |value|))"
        );
    }
}

#[test]
fn solo12_four_point_feet_every_ordering() {
    check("solo12_contacts");
}

#[test]
fn g1_two_6d_ankles_every_ordering() {
    check("g1_contacts");
}

#[global_allocator]
static GLOBAL: fgdyn_testdata::CountingAllocator = fgdyn_testdata::CountingAllocator;

/// The acceleration of each contact (classical for a point) from a solve's output, in `C`.
fn contact_accels(out: &Output, contacts: &[Contact]) -> f64 {
    let mut worst = 0.0f64;
    for c in contacts {
        let C_T_b = c.body_T_link.inverse();
        let a = C_T_b.act_twist(&out.twist_accel[c.body]);
        let v = C_T_b.act_twist(&out.twist[c.body]);
        let (w, lin) = (Vec3::new(v[0], v[1], v[2]), Vec3::new(v[3], v[4], v[5]));
        let classical = Vec3::new(a[3], a[4], a[5]) + w.cross(&lin);
        worst = worst.max(classical.amax());
        if c.kind == ContactKind::SixD {
            worst = worst.max(Vec3::new(a[0], a[1], a[2]).amax());
        }
    }
    worst
}

/// forward(inverse) returns q̈ and the contact wrenches; the contact accelerations of forward
/// dynamics vanish; under every ordering; and solves allocate nothing.
#[test]
#[allow(non_snake_case)]
fn identities_and_no_allocation() {
    for name in ["solo12_contacts", "g1_contacts"] {
        let r = load(name);
        let (robot, contacts) = setup(&r);
        let [forward, inverse] = problems(&robot, &contacts);
        let mut worst = [0.0f64; 3];
        for ordering in Ordering::all() {
            let (fwd, inv) = (
                forward.plan(&ordering).unwrap(),
                inverse.plan(&ordering).unwrap(),
            );
            let (mut wf, mut wi) = (fwd.new_workspace(), inv.new_workspace());
            let (mut of, mut oi) = (fwd.new_output(), inv.new_output());
            for case in r["cases"].as_array().unwrap() {
                let (q, v, a) = (vec(&case["q"]), vec(&case["v"]), vec(&case["inverse"]["a"]));
                let zeros = vec![0.0; robot.nv()];
                let before = fgdyn_testdata::thread_allocations();
                inv.solve_into(&mut wi, &Input::new(&q, &v, &a, &zeros), &mut oi)
                    .unwrap();
                fwd.solve_into(&mut wf, &Input::new(&q, &v, &zeros, &oi.tau), &mut of)
                    .unwrap();
                assert_eq!(
                    fgdyn_testdata::thread_allocations(),
                    before,
                    "{name}: allocations"
                );
                worst[0] = worst[0].max(err(&of.qdd, &a));
                worst[1] = worst[1].max(err(&lambda(&of, &contacts), &lambda(&oi, &contacts)));
                worst[2] = worst[2].max(contact_accels(&of, &contacts));
            }
        }
        eprintln!(
            "{name}: forward(inverse) q̈ {:.1e} λ {:.1e}; contact accelerations {:.1e}",
            worst[0], worst[1], worst[2]
        );
        assert!(
            worst[0] < 1e-9 && worst[1] < 1e-9,
            "{name}: forward(inverse) {worst:?}"
        );
        assert!(
            worst[2] < 1e-10,
            "{name}: contact accelerations {:e}",
            worst[2]
        );
    }
}

/// Standing still (q̇ = q̈ = 0) on four feet: the contact forces carry the robot's weight, and a
/// motion that moves a foot is refused, naming it.
#[test]
fn standing_still_carries_the_weight() {
    let r = load("solo12_contacts");
    let (robot, contacts) = setup(&r);
    let [_, inverse] = problems(&robot, &contacts);
    let plan = inverse.plan(&Ordering::Rnea).unwrap();
    let q = vec(&r["cases"][0]["q"]);
    let zeros = vec![0.0; robot.nv()];
    let out = plan.solve(&Input::new(&q, &zeros, &zeros, &zeros)).unwrap();
    let lam = lambda(&out, &contacts);
    let mut sum = Vec3::zeros();
    for k in 0..contacts.len() {
        sum += Vec3::new(lam[3 * k], lam[3 * k + 1], lam[3 * k + 2]);
    }
    let weight = robot.moving_mass() * 9.81;
    eprintln!("forces sum {sum:?}, weight {weight}");
    assert!(
        (sum - Vec3::new(0.0, 0.0, weight)).amax() < 1e-9 * weight,
        "{sum:?}"
    );
    let mut a = zeros.clone();
    a[8] = 1.0;
    let e = plan
        .solve(&Input::new(&q, &zeros, &a, &zeros))
        .unwrap_err()
        .to_string();
    assert!(e.contains("contact") && e.contains("not consistent"), "{e}");
}
