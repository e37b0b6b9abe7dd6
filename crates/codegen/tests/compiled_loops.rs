//! Generated C and Rust for closed loops (loop-closing joints between bodies or to the world),
//! compiled with the system C compiler (`-O3 -march=native`) and rustc, against
//! `DynamicsPlan::solve_into` on every model with loops in the repository (`models/`,
//! `tests/reference/models`, and `fourbar_tree.urdf` with `fourbar_loop.json`): forward
//! dynamics, hybrid dynamics with q̈ given at as many joints as the mechanism has degrees of
//! freedom, and inverse dynamics where the effort limits make it determined, under every
//! ordering that plans (plans with other than substitution and dense-LU steps give a clear
//! error and are counted), at assembled states (`DynamicsGraph::assemble`; inverse dynamics
//! with q̈ from forward dynamics, consistent with the closures). Per state
//! `|generated − solve_into| ≤ 1e-12 · (1 + max|solve_into|)` over `solved` and `loops` (the
//! loop wrench and θ̈ of every loop joint).
//!
//! The fourbar also against Pinocchio (tests/reference/fourbar.json, convention
//! `M a + h = τ + Jᵀλ`): forward dynamics (q̈ and λ, the force on the coupler at the loop
//! joint in world x and z) and the inverse dynamics of its actuated crank jA (the hybrid
//! problem: q̈_jA given, τ = 0 at jB and jD: τ_jA and the other q̈), to 1e-9.

mod common;

use common::{build_mains, fmt, run, state, Solver};
use fgdyn_codegen::{generate, CodegenError, Lang, Options};
use fgdyn_dynamics::{DynamicsGraph, Input, Known, LoopProblem, LoopSpec, Ordering, TreeJoint};
use fgdyn_model::Robot;
use std::path::{Path, PathBuf};

const STATES: usize = 4;

struct Module {
    label: String,
    lens: [usize; 3],
    /// Entries of `known` after the joints' (given loop θ̈).
    extra_known: usize,
    c: String,
    rust: String,
    /// (q, qd, known, expected solved and loops), and the tolerance of each state.
    states: Vec<([Vec<f64>; 4], f64)>,
}

/// Every model with loop-closing joints: the URDF and SDFormat files of `models/` and
/// `tests/reference/models` (recursively), and the fourbar's spanning tree with its loop file.
fn loop_models() -> Vec<(String, Robot)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let reference = fgdyn_testdata::reference_dir().join("models");
    let mut dirs = vec![root.join("models"), reference.clone()];
    let mut files: Vec<PathBuf> = Vec::new();
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                dirs.push(p);
            } else if matches!(
                p.extension().and_then(|e| e.to_str()),
                Some("urdf") | Some("sdf")
            ) {
                files.push(p);
            }
        }
    }
    files.sort();
    let mut out: Vec<(String, Robot)> = (files.iter())
        .map(|p| (p, Robot::from_file(p).unwrap()))
        .filter(|(_, r)| !r.loop_joints.is_empty())
        .map(|(p, r)| (p.file_name().unwrap().to_string_lossy().into_owned(), r))
        .collect();
    let tree = Robot::from_file(reference.join("fourbar_tree.urdf")).unwrap();
    let robot = tree
        .with_loops_file(reference.join("fourbar_loop.json"))
        .unwrap();
    out.push(("fourbar_tree.urdf --loops fourbar_loop.json".into(), robot));
    out
}

/// Assembled states: the first `m` joints' q and qd random, the others from the closures
/// (skipping draws that do not assemble).
fn assembled(g: &DynamicsGraph, m: usize, seed: &mut u64) -> Vec<(Vec<f64>, Vec<f64>)> {
    let n = g.robot().dof();
    let mut out = Vec::new();
    for _ in 0..20 * STATES {
        if out.len() == STATES {
            break;
        }
        let (q, qd) = (state(n, seed), state(n, seed));
        let given = |v: &[f64], s: f64| -> Vec<Option<f64>> {
            (0..n).map(|j| (j < m).then_some(s * v[j])).collect()
        };
        if let Ok(s) = g.assemble(&given(&q, 0.4), &given(&qd, 1.0)) {
            out.push(s);
        }
    }
    assert_eq!(out.len(), STATES, "{}: states assemble", g.robot().name);
    out
}

/// The expected `solved` and `loops` of `out` for `known` (a passive joint's τ is 0).
fn expected(g: &DynamicsGraph, out: &fgdyn_dynamics::Output, qdd_given: &[bool]) -> Vec<f64> {
    let mut want: Vec<f64> = (0..qdd_given.len())
        .map(|j| if qdd_given[j] { out.tau[j] } else { out.qdd[j] })
        .collect();
    for (k, s) in g.loop_specs().enumerate() {
        let (w, qdd, tau) = g.loop_vars(k);
        let dim = g.graph().var_dim(w);
        want.extend_from_slice(&out.loop_wrench[k].as_slice()[6 - dim..]);
        if qdd.is_some() {
            assert!(s.movable());
            want.push(out.loop_qdd[k]);
        }
        if tau.is_some() {
            want.push(out.loop_tau[k]);
        }
    }
    want
}

/// Which problems of the loop models a test takes.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Which {
    /// Forward, hybrid and determined inverse dynamics.
    Determined,
    /// Redundantly actuated inverse dynamics (the minimum-norm torques).
    MinNorm,
    /// The first movable loop joint's θ̈ given: with τ given at every tree joint ("loop-qdd",
    /// its τ solved), and inverse dynamics with it and the first tree joint actuated, the
    /// other tree joints passive ("loop-inverse", `LoopProblem::inverse_named`).
    LoopQdd,
}

/// The graphs of `robot`'s problems that `which` says: forward, hybrid (q̈ given at the first
/// `mobility` joints) and inverse dynamics as `fgdyn` plans it (the joints of positive effort
/// limit actuated), determined or redundantly actuated; or those with a given loop θ̈.
fn problems(
    robot: &Robot,
    which: Which,
    skipped: &mut Vec<String>,
) -> Vec<(&'static str, DynamicsGraph)> {
    let (name, n) = (&robot.name, robot.dof());
    let mut graphs = Vec::new();
    if which == Which::LoopQdd {
        let movable = |l: &fgdyn_model::LoopJoint| LoopSpec::from_loop_joint(l).movable();
        let Some(k) = robot.loop_joints.iter().position(movable) else {
            return graphs;
        };
        let mut modes = vec![TreeJoint::Free; robot.loop_joints.len()];
        modes[k] = TreeJoint::Actuated;
        let hybrid = LoopProblem::forward(robot).with_loops(modes);
        match DynamicsGraph::from_robot(robot, hybrid) {
            Ok(g) => graphs.push(("loop-qdd", g)),
            Err(e) => skipped.push(format!("{name} loop-qdd: {e}")),
        }
        let names = [robot.joints[0].name.as_str(), &robot.loop_joints[k].name];
        let inverse = LoopProblem::inverse_named(robot, &names).unwrap();
        match DynamicsGraph::from_robot(robot, inverse) {
            Ok(g) => graphs.push(("loop-inverse", g)),
            Err(e) => skipped.push(format!("{name} loop-inverse: {e}")),
        }
        return graphs;
    }
    let min_norm = which == Which::MinNorm;
    let inverse = DynamicsGraph::from_robot(robot, LoopProblem::inverse_from_limits(robot));
    if !min_norm {
        let m = DynamicsGraph::from_robot(robot, LoopProblem::forward(robot))
            .unwrap()
            .mobility() as usize;
        let hybrid: Vec<Known> = (0..n)
            .map(|j| if j < m { Known::Qdd } else { Known::Tau })
            .collect();
        graphs.push((
            "forward",
            DynamicsGraph::new(robot, &vec![Known::Tau; n]).unwrap(),
        ));
        graphs.push(("hybrid", DynamicsGraph::new(robot, &hybrid).unwrap()));
    }
    match inverse {
        Ok(g) if g.is_min_norm() == min_norm => graphs.push(("inverse", g)),
        Ok(_) => {}
        Err(e) => skipped.push(format!("{name} inverse: {e}")),
    }
    graphs
}

/// The modules of every loop model's problems (see [`problems`]) under every ordering that
/// plans, with their states against `solve_into` and, for the fourbar, Pinocchio's.
fn loop_modules(which: Which) -> Vec<Module> {
    let mut seed = 23u64;
    let mut mods: Vec<Module> = Vec::new();
    let mut skipped = Vec::new();
    let models = loop_models();
    assert!(models.len() >= 6, "the loop models: {}", models.len());
    for (name, robot) in &models {
        let n = robot.dof();
        let forward = DynamicsGraph::from_robot(robot, LoopProblem::forward(robot)).unwrap();
        let m = forward.mobility() as usize;
        let states = assembled(&forward, m, &mut seed);
        let fwd_plan = forward.plan(&Ordering::Aba).unwrap();
        for (problem, g) in &problems(robot, which, &mut skipped) {
            let qdd_given: Vec<bool> = g.problem().joints.iter().map(|j| j.qdd_known()).collect();
            // The loop joints whose θ̈ is given (read from `known` after the joints').
            let loop_given: Vec<usize> = (g.loop_specs().enumerate())
                .filter(|(k, s)| s.movable() && g.loop_mode(*k).qdd_known())
                .map(|(k, _)| k)
                .collect();
            for ordering in Ordering::all() {
                let label = format!("{name} {problem} {}", ordering.name());
                let Ok(plan) = g.plan(&ordering) else {
                    skipped.push(format!("{label}: does not plan"));
                    continue;
                };
                let gen = |lang| generate(&plan, &Options::new(lang));
                let (c, rust) = match (gen(Lang::C), gen(Lang::Rust)) {
                    (Ok(c), Ok(r)) => (c, r),
                    // A generic ordering may pivot on a constant singular block (a link's
                    // inertia that is singular): the solver would take the plan's QR fallback;
                    // the generator gives a clear error instead.
                    (Err(e @ CodegenError::Singular(_)), _)
                        if matches!(ordering, Ordering::Generic(_)) =>
                    {
                        skipped.push(format!("{label}: {e}"));
                        continue;
                    }
                    (Err(e), _) | (_, Err(e)) => panic!("{label}: {e}"),
                };
                assert!(c.nl > 0 && c.source.contains(&format!("#define FGDYN_NL {}", c.nl)));
                assert!(rust.source.contains("loops: &mut [f64; NL]"), "{label}");
                let mut ws = plan.new_workspace();
                let mut out = plan.new_output();
                let mut mod_states = Vec::new();
                for (q, qd) in &states {
                    let nk = n + g.num_loops();
                    let kn: Vec<f64> = state(nk, &mut seed).iter().map(|x| 5.0 * x).collect();
                    let zeros = vec![0.0; n];
                    // q̈ then the loop joints' θ̈ (Input::qdd's layout).
                    let (mut qdd, mut tau) = (kn[n..].to_vec(), zeros.clone());
                    qdd.splice(0..0, zeros.iter().copied());
                    if problem.ends_with("inverse") {
                        // q̈ consistent with the closures: forward dynamics of random τ.
                        let f = fwd_plan
                            .solve(&Input::new(q, qd, &zeros, &kn[..n]))
                            .unwrap();
                        qdd = f.qdd.iter().chain(&f.loop_qdd).copied().collect();
                    } else {
                        for j in 0..n {
                            match qdd_given[j] {
                                true => qdd[j] = kn[j],
                                false => tau[j] = kn[j],
                            }
                        }
                    }
                    plan.solve_into(&mut ws, &Input::new(q, qd, &qdd, &tau), &mut out)
                        .unwrap_or_else(|e| panic!("{label}: {e}"));
                    let known: Vec<f64> = (0..n)
                        .map(|j| if qdd_given[j] { qdd[j] } else { tau[j] })
                        .chain(loop_given.iter().map(|&k| qdd[n + k]))
                        .collect();
                    let want = expected(g, &out, &qdd_given);
                    mod_states.push(([q.clone(), qd.clone(), known, want], 1e-12));
                }
                // Pinocchio's inverse dynamics: the minimum-norm torques of three actuators.
                let pinocchio = matches!(*problem, "forward" | "hybrid")
                    || (*problem == "inverse" && g.is_min_norm());
                if name.starts_with("fourbar") && pinocchio {
                    mod_states.extend(pinocchio_states(g, &plan, problem));
                }
                assert_eq!(c.nk, n + loop_given.len(), "{label}");
                if !loop_given.is_empty() {
                    let line = format!("#define FGDYN_NK {}", c.nk);
                    assert!(c.source.contains(&line), "{label}");
                    assert!(rust.source.contains("known: &[f64; NK]"), "{label}");
                }
                mods.push(Module {
                    label,
                    lens: [n, n, c.nl],
                    extra_known: loop_given.len(),
                    c: c.source,
                    rust: rust.source,
                    states: mod_states,
                });
            }
        }
    }
    eprintln!(
        "{} loop modules ({which:?}); skipped: {}",
        mods.len(),
        skipped.join("; ")
    );
    mods
}

#[test]
fn generated_loops_agree_with_solve_into_and_pinocchio() {
    let mods = loop_modules(Which::Determined);
    assert!(mods.iter().any(|m| m.label.contains(" inverse ")));
    check(&mods, 40);
}

/// Redundant actuation: inverse dynamics with more q̈ given than the mobility (the fourbar's
/// three actuated joints, four_bar_linkage_pure, jumping_robot), the minimum-norm torques of
/// the plans' null-space steps; the fourbar's against Pinocchio's too: with `b = M a + h`
/// (tests/reference/fourbar.json), `τ = b − Jᵀ (J Jᵀ)⁻¹ J b`.
#[test]
fn generated_min_norm_inverse_agrees_with_solve_into_and_pinocchio() {
    let mods = loop_modules(Which::MinNorm);
    for model in ["fourbar.sdf", "four_bar_linkage_pure", "jumping_robot"] {
        let count = mods.iter().filter(|m| m.label.contains(model)).count();
        assert!(count >= 4, "{model}: {count} minimum-norm modules");
    }
    check(&mods, 40);
}

/// The fourbar's states of tests/reference/fourbar.json, with Pinocchio's values in our
/// outputs' places: forward (q̈, and the loop wrench's force from λ) or hybrid with jA's q̈
/// given (τ_jA and the q̈ of jB, jD; the loop outputs from `solve_into`, checked to 1e-12
/// above). λ is the force on the coupler (the loop joint's parent side) in world x and z:
/// `−R_wC f_C` of our wrench `Floop = [m; f]` on the rocker in C's axes.
fn pinocchio_states(
    g: &DynamicsGraph,
    plan: &fgdyn_dynamics::DynamicsPlan,
    problem: &str,
) -> Vec<([Vec<f64>; 4], f64)> {
    let r = fgdyn_testdata::reference_json("fourbar");
    let floats = |v: &serde_json::Value| fgdyn_testdata::floats(v);
    let mut out = Vec::new();
    for case in r["cases"].as_array().unwrap() {
        let (q, qd) = (floats(&case["q"]), floats(&case["v"]));
        let (known, want_tree, tol_only_tree) = match problem {
            "forward" => {
                let f = &case["forward"];
                (floats(&f["tau"]), floats(&f["a"]), false)
            }
            "inverse" => {
                let a = floats(&case["inverse"]["a"]);
                (a.clone(), min_norm_tau(case, &a), true)
            }
            _ => {
                let inv = &case["inverse"];
                let a = floats(&inv["a"]);
                let tau = floats(&inv["tau_actuated"]);
                (vec![a[0], 0.0, 0.0], vec![tau[0], a[1], a[2]], true)
            }
        };
        let (qdd, tau) = match problem {
            "forward" => (vec![0.0; 3], known.clone()),
            _ => (known.clone(), vec![0.0; 3]),
        };
        let s = plan.solve(&Input::new(&q, &qd, &qdd, &tau)).unwrap();
        let qdd_given: Vec<bool> = g.problem().joints.iter().map(|j| j.qdd_known()).collect();
        let mut want = expected(g, &s, &qdd_given);
        want[..3].copy_from_slice(&want_tree);
        if !tol_only_tree {
            // The force of Floop (C's axes) from Pinocchio's λ: f_C = −R_wCᵀ [λx, f_y, λz],
            // f_y (out of plane) our own (0: the planar wrench row).
            let rot = s.world_T_loop[0].rot;
            let lam = floats(&case["forward"]["lam"]);
            let f_ours = rot * fgdyn_spatial::Vec3::new(want[6], want[7], want[8]);
            let f_w = fgdyn_spatial::Vec3::new(-lam[0], f_ours.y, -lam[1]);
            let f_c = rot.transpose() * f_w;
            want[6..9].copy_from_slice(f_c.as_slice());
        }
        out.push(([q, qd, known, want], 1e-9));
    }
    out
}

/// A given loop-joint θ̈ (an actuated loop joint: its τ solved): read from `known` after the
/// joints' entries (`FGDYN_NK` / `NK`), with τ given at every tree joint and in inverse
/// dynamics (the first tree joint and the loop joint actuated; redundant on the fourbars, the
/// minimum-norm torques; under-actuated on jumping_robot, whose graph refuses it).
#[test]
fn generated_given_loop_qdd_agrees_with_solve_into() {
    let mods = loop_modules(Which::LoopQdd);
    for problem in [" loop-qdd ", " loop-inverse "] {
        let count = mods.iter().filter(|m| m.label.contains(problem)).count();
        assert!(count >= 16, "{problem}: {count} modules");
    }
    check(&mods, 0);
}

/// Pinocchio's minimum-norm torques of the fully actuated fourbar at `a` (consistent with the
/// closure): `τ = b − Jᵀ λ`, `λ = (J Jᵀ)⁻¹ J b`, `b = M a + h` (`M a + h = τ + Jᵀ λ`).
fn min_norm_tau(case: &serde_json::Value, a: &[f64]) -> Vec<f64> {
    let rows = |v: &serde_json::Value| -> Vec<Vec<f64>> {
        v.as_array()
            .unwrap()
            .iter()
            .map(fgdyn_testdata::floats)
            .collect()
    };
    let (m, h, j) = (
        rows(&case["M"]),
        fgdyn_testdata::floats(&case["h"]),
        rows(&case["J"]),
    );
    let dot = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(a, b)| a * b).sum::<f64>();
    let b: Vec<f64> = (0..3).map(|i| dot(&m[i], a) + h[i]).collect();
    let (a11, a12, a22) = (dot(&j[0], &j[0]), dot(&j[0], &j[1]), dot(&j[1], &j[1]));
    let (jb0, jb1) = (dot(&j[0], &b), dot(&j[1], &b));
    let det = a11 * a22 - a12 * a12;
    let lam = [(a22 * jb0 - a12 * jb1) / det, (a11 * jb1 - a12 * jb0) / det];
    (0..3)
        .map(|i| b[i] - j[0][i] * lam[0] - j[1][i] * lam[1])
        .collect()
}

/// Compiles every module into one program per language and checks its outputs.
fn check(mods: &[Module], min_pinocchio: usize) {
    // One folder per test (the tests run in parallel threads, each named after its test): a
    // shared one had a test's programs overwritten and its folder removed by another.
    let test = std::thread::current()
        .name()
        .unwrap_or("check")
        .replace("::", "-");
    let name = format!("fgdyn-codegen-loops-{}-{test}", std::process::id());
    let dir = std::env::temp_dir().join(name);
    std::fs::create_dir_all(&dir).unwrap();
    let solvers: Vec<Solver> = (mods.iter())
        .map(|m| Solver {
            lens: m.lens,
            extra_known: m.extra_known,
            c: &m.c,
            rust: &m.rust,
        })
        .collect();
    let (c_bin, rs_bin) = build_mains(&dir, &solvers);
    let mut input = String::new();
    for (k, m) in mods.iter().enumerate() {
        for ([q, qd, kn, _], _) in &m.states {
            input.push_str(&format!("{k} {} {} {}\n", fmt(q), fmt(qd), fmt(kn)));
        }
    }
    for (lang, bin) in [("C", &c_bin), ("Rust", &rs_bin)] {
        let text = run(bin, &input);
        let mut lines = text.lines();
        let (mut worst, mut worst_pin) = ((0.0f64, String::new()), 0.0f64);
        let (mut checked, mut pinocchio) = (0, 0);
        for m in mods {
            for (s, ([.., want], tol)) in m.states.iter().enumerate() {
                let line = lines.next().expect("an output line");
                let mut it = line.split_whitespace();
                assert_eq!(it.next(), Some("0"), "{lang} {}: state {s} failed", m.label);
                let got: Vec<f64> = it.map(|x| x.parse().unwrap()).collect();
                assert_eq!(got.len(), want.len(), "{lang} {}", m.label);
                let scale = 1.0 + want.iter().fold(0.0f64, |a, x| a.max(x.abs()));
                let err =
                    (got.iter().zip(want)).fold(0.0f64, |a, (g, w)| a.max((g - w).abs())) / scale;
                assert!(
                    err <= *tol,
                    "{lang} {}: state {s}: error {err:e}\n got {got:?}\nwant {want:?}",
                    m.label
                );
                if *tol > 1e-12 {
                    worst_pin = worst_pin.max(err);
                    pinocchio += 1;
                } else {
                    checked += 1;
                    if err > worst.0 {
                        worst = (err, m.label.clone());
                    }
                }
            }
        }
        assert!(
            checked >= mods.len() * STATES,
            "{lang}: every loop module ran"
        );
        assert!(
            pinocchio >= min_pinocchio,
            "{lang}: Pinocchio's fourbar values were checked"
        );
        eprintln!(
            "{lang}: loops, {checked} solves against solve_into, largest relative error {:e} \
             ({}); {pinocchio} against Pinocchio (fourbar.json), largest {worst_pin:e}",
            worst.0, worst.1
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
