//! Generated C and Rust, compiled with the system C compiler (`-O3 -march=native`) and rustc
//! (`-C opt-level=3 -C target-cpu=native`), against `DynamicsPlan::solve_into` on every bundled
//! robot (`models/`) and every reference robot (`tests/reference/models`), every problem and
//! several orderings. All modules go into one program per language (one compiler call each):
//! the test writes the states, runs the programs and compares their output.
//!
//! Tolerance: `|generated − solve_into| ≤ 1e-12 · (1 + max|solve_into|)` per state; a floating
//! base (Solo-12 with a free-flyer) also against Pinocchio's values of tests/reference
//! (`solo12_ff.json`: RNEA's τ, ABA's q̈), to 1e-9 of the same scale.

use fgdyn_codegen::{generate, CodegenError, Lang, Options};
use fgdyn_dynamics::{DynamicsGraph, Input, Known, Ordering, OrderingMethod, TreeJoint};
use fgdyn_model::Robot;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::{compile_mains, run, state};

const STATES: usize = 4;

struct Module {
    generic: bool,
    label: String,
    nq: usize,
    nv: usize,
    floating: bool,
    c: String,
    rust: String,
    /// (q, qd, known, expected solved)
    states: Vec<[Vec<f64>; 4]>,
    /// Per state: the tolerance (1e-12 against `solve_into`, 1e-9 against Pinocchio's values).
    tols: Vec<f64>,
}

fn model_files() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut out = Vec::new();
    let mut dirs = vec![
        root.join("models"),
        fgdyn_testdata::reference_dir().join("models"),
    ];
    while let Some(d) = dirs.pop() {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(&d)
            .unwrap_or_else(|e| panic!("{}: {e}", d.display()))
            .map(|e| e.unwrap().path())
            .collect();
        entries.sort();
        for p in entries {
            if p.is_dir() {
                dirs.push(p);
            } else if matches!(
                p.extension().and_then(|e| e.to_str()),
                Some("urdf") | Some("sdf")
            ) {
                out.push(p);
            }
        }
    }
    out
}

/// Every problem; robots of up to 6 joints under two orderings per problem, larger ones
/// under the default ordering of each problem (straight-line code of 30 joints is long to
/// compile at -O3).
fn problems(n: usize) -> Vec<(&'static str, Vec<Known>, Vec<Ordering>)> {
    let hybrid: Vec<Known> = (0..n)
        .map(|j| if j % 2 == 0 { Known::Qdd } else { Known::Tau })
        .collect();
    let md = Ordering::Generic(OrderingMethod::MinDegree);
    if n > 6 {
        return vec![
            ("inverse", vec![Known::Qdd; n], vec![Ordering::Rnea]),
            ("forward", vec![Known::Tau; n], vec![Ordering::Aba]),
            ("hybrid", hybrid, vec![Ordering::Aba]),
        ];
    }
    vec![
        (
            "inverse",
            vec![Known::Qdd; n],
            vec![Ordering::Rnea, md.clone()],
        ),
        (
            "forward",
            vec![Known::Tau; n],
            vec![Ordering::Aba, Ordering::Crba],
        ),
        ("hybrid", hybrid, vec![Ordering::Aba, md]),
    ]
}

fn modules() -> Vec<Module> {
    let mut mods = Vec::new();
    let mut seed = 7u64;
    let mut loops_seen = 0;
    let mut qr_skipped = 0;
    for path in model_files() {
        let robot = match Robot::from_file(&path) {
            Ok(r) => r,
            Err(e) => panic!("{}: {e}", path.display()),
        };
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let n = robot.dof();
        // Models with loop-closing joints: tests/compiled_loops.rs.
        if !robot.loop_joints.is_empty() {
            loops_seen += 1;
            continue;
        }
        // FGDYN_CODEGEN_TEST_MAX_DOF limits a local run to smaller robots (CI runs all).
        if let Some(max) = std::env::var("FGDYN_CODEGEN_TEST_MAX_DOF")
            .ok()
            .and_then(|v| v.parse::<usize>().ok())
        {
            if n > max {
                continue;
            }
        }
        for (problem, known, orderings) in problems(n) {
            let graph = DynamicsGraph::new(&robot, &known).unwrap();
            for ordering in orderings {
                let plan = graph.plan(&ordering).unwrap();
                let label = format!("{name} {problem} {}", ordering.name());
                let gen = |lang| generate(&plan, &Options::new(lang));
                let (c, rust) = match (gen(Lang::C), gen(Lang::Rust)) {
                    (Ok(c), Ok(r)) => (c, r),
                    // Generic orderings may need QR steps, which are not generated (a clear
                    // error); the paper's orderings never do.
                    (Err(CodegenError::Unsupported(msg)), _)
                        if matches!(ordering, Ordering::Generic(_)) && msg.contains("qr step") =>
                    {
                        qr_skipped += 1;
                        continue;
                    }
                    (Err(e), _) | (_, Err(e)) => panic!("{label}: {e}"),
                };
                let mut ws = plan.new_workspace();
                let mut out = fgdyn_dynamics::Output::new(n);
                let mut states = Vec::new();
                for _ in 0..STATES {
                    let (q, qd, kn) = (
                        state(n, &mut seed),
                        state(n, &mut seed),
                        state(n, &mut seed),
                    );
                    let kn: Vec<f64> = kn.iter().map(|x| 5.0 * x).collect();
                    let (mut qdd, mut tau) = (vec![0.0; n], vec![0.0; n]);
                    for j in 0..n {
                        match known[j] {
                            Known::Qdd => qdd[j] = kn[j],
                            Known::Tau => tau[j] = kn[j],
                        }
                    }
                    plan.solve_into(&mut ws, &Input::new(&q, &qd, &qdd, &tau), &mut out)
                        .unwrap_or_else(|e| panic!("{label}: {e}"));
                    let want: Vec<f64> = (0..n)
                        .map(|j| match known[j] {
                            Known::Qdd => out.tau[j],
                            Known::Tau => out.qdd[j],
                        })
                        .collect();
                    states.push([q, qd, kn, want]);
                }
                mods.push(Module {
                    generic: matches!(ordering, Ordering::Generic(_)),
                    label,
                    nq: n,
                    nv: n,
                    floating: false,
                    c: c.source,
                    rust: rust.source,
                    tols: vec![1e-12; states.len()],
                    states,
                });
            }
        }
    }
    mods.extend(floating_modules(&mut seed));
    assert!(
        loops_seen > 0,
        "the models with loops are in the scan (compiled_loops.rs)"
    );
    let generic = mods.iter().filter(|m| m.generic).count();
    eprintln!("{} modules ({generic} of generic orderings); {qr_skipped} generic plans with QR steps skipped", mods.len());
    assert!(generic > 5, "generic orderings are generated too");
    mods
}

/// Solo-12 with a free-flyer root (tests/reference's `solo12_ff`): inverse dynamics (the
/// base acceleration given, the base wrench solved), forward dynamics (q̈ of the base too) and
/// hybrid dynamics (the root's wrench given), several orderings each.
fn floating_modules(seed: &mut u64) -> Vec<Module> {
    let path = fgdyn_testdata::reference_dir().join("models/solo12.urdf");
    let robot = Robot::from_file(&path).unwrap().with_floating_base();
    let reference = fgdyn_testdata::Reference::load("solo12_ff");
    let names: Vec<&str> = std::iter::once("root_joint")
        .chain(robot.joints.iter().map(|j| j.name.as_str()))
        .collect();
    assert_eq!(
        reference.joint_names, names,
        "the reference's joint order is ours"
    );
    assert_eq!(reference.gravity, [0.0, 0.0, -9.81]);
    let (n, nq, nv) = (robot.dof(), robot.nq(), robot.nv());
    assert_eq!((nq, nv), (n + 7, n + 6));
    let hybrid: Vec<Known> = std::iter::once(Known::Tau)
        .chain((0..n).map(|j| if j < n / 2 { Known::Qdd } else { Known::Tau }))
        .collect();
    let problems = [
        (
            "inverse",
            vec![Known::Qdd; n + 1],
            vec![Ordering::Rnea, Ordering::Crba, Ordering::Aba],
        ),
        (
            "forward",
            vec![Known::Tau; n + 1],
            vec![Ordering::Aba, Ordering::Crba],
        ),
        ("hybrid", hybrid, vec![Ordering::Aba, Ordering::Rnea]),
    ];
    let mut mods = Vec::new();
    for (problem, known, orderings) in problems {
        let graph = DynamicsGraph::new(&robot, &known).unwrap();
        // Per entry of qd/qdd/tau: is q̈ given (the root's 6 share its choice).
        let given_qdd: Vec<bool> = std::iter::repeat_n(known[0], 6)
            .chain(known[1..].iter().copied())
            .map(|k| k == Known::Qdd)
            .collect();
        for ordering in orderings {
            let plan = graph.plan(&ordering).unwrap();
            let label = format!("solo12.urdf (free-flyer) {problem} {}", ordering.name());
            let gen = |lang| generate(&plan, &Options::new(lang));
            let (c, rust) = match (gen(Lang::C), gen(Lang::Rust)) {
                (Ok(c), Ok(r)) => (c, r),
                (Err(e), _) | (_, Err(e)) => panic!("{label}: {e}"),
            };
            assert_eq!((c.nq, c.nv), (nq, nv), "{label}");
            assert!(c.source.contains(&format!("#define FGDYN_NQ {nq}")));
            assert!(rust
                .source
                .contains(&format!("pub const NQ: usize = {nq};")));
            let mut ws = plan.new_workspace();
            let mut out = plan.new_output();
            let mut states = Vec::new();
            for _ in 0..STATES {
                let mut q = state(nq, seed);
                let norm = q[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
                q[3..7].iter_mut().for_each(|x| *x /= norm);
                let qd = state(nv, seed);
                let kn: Vec<f64> = state(nv, seed).iter().map(|x| 5.0 * x).collect();
                let (mut qdd, mut tau) = (vec![0.0; nv], vec![0.0; nv]);
                for j in 0..nv {
                    match given_qdd[j] {
                        true => qdd[j] = kn[j],
                        false => tau[j] = kn[j],
                    }
                }
                plan.solve_into(&mut ws, &Input::new(&q, &qd, &qdd, &tau), &mut out)
                    .unwrap_or_else(|e| panic!("{label}: {e}"));
                let want: Vec<f64> = (0..nv)
                    .map(|j| if given_qdd[j] { out.tau[j] } else { out.qdd[j] })
                    .collect();
                states.push([q, qd, kn, want]);
            }
            let mut tols = vec![1e-12; states.len()];
            // Pinocchio's own values (tests/reference/solo12_ff.json, joints in the same
            // order): RNEA's τ of (q, v, a) and ABA's q̈ of (q, v, τ), the base's 6 included.
            for case in &reference.cases {
                let (kn, want) = match problem {
                    "inverse" => (&case.a, &case.tau_rnea),
                    "forward" => (&case.tau, &case.a_aba),
                    _ => continue,
                };
                states.push([case.q.clone(), case.v.clone(), kn.clone(), want.clone()]);
                tols.push(1e-9);
            }
            mods.push(Module {
                generic: false,
                label,
                nq,
                nv,
                floating: true,
                c: c.source,
                rust: rust.source,
                states,
                tols,
            });
        }
    }
    mods
}

#[test]
fn generated_c_and_rust_agree_with_solve_into() {
    let mods = modules();
    let dir = std::env::temp_dir().join(format!("fgdyn-codegen-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // C: every module in one translation unit, renamed by the preprocessor.
    let mut main_c = String::from("#include <stdio.h>\n#include <stdlib.h>\n#include <math.h>\n");
    let mut main_rs = String::new();
    for (k, m) in mods.iter().enumerate() {
        std::fs::write(dir.join(format!("m{k}.c")), &m.c).unwrap();
        std::fs::write(dir.join(format!("m{k}.rs")), &m.rust).unwrap();
        let _ = writeln!(
            main_c,
            "#define fgdyn_solve solve_m{k}\n#include \"m{k}.c\"\n#undef fgdyn_solve\n#undef FGDYN_NV\n#undef FGDYN_NQ"
        );
        let _ = writeln!(main_rs, "mod m{k} {{ include!(\"m{k}.rs\"); }}");
    }
    main_c.push_str(
        "typedef int (*solve_fn)(const double *, const double *, const double *, double *);\n",
    );
    let fns: Vec<String> = (0..mods.len()).map(|k| format!("solve_m{k}")).collect();
    let _ = writeln!(
        main_c,
        "static const solve_fn fns[] = {{{}}};",
        fns.join(", ")
    );
    main_c.push_str(
        "int main(void) {\n  int k, m, n;\n  while (scanf(\"%d %d %d\", &k, &m, &n) == 3) {\n    \
         double *v = malloc(sizeof(double) * (m + 3 * n));\n    \
         for (int i = 0; i < m + 2 * n; ++i) if (scanf(\"%lf\", &v[i]) != 1) return 3;\n    \
         int rc = fns[k](v, v + m, v + m + n, v + m + 2 * n);\n    printf(\"%d\", rc);\n    \
         for (int i = 0; i < n; ++i) printf(\" %.17g\", rc == 0 ? v[m + 2 * n + i] : 0.0);\n    \
         printf(\"\\n\");\n    free(v);\n  }\n  return 0;\n}\n",
    );
    main_rs.push_str(
        "fn call<const M: usize, const N: usize, E>(f: fn(&[f64; M], &[f64; N], &[f64; N], &mut [f64; N]) -> Result<(), E>, v: &[f64], code: impl Fn(&E) -> i32) -> String {\n    \
         let q: [f64; M] = v[..M].try_into().unwrap();\n    \
         let a = |k: usize| -> [f64; N] { v[M + k * N..M + (k + 1) * N].try_into().unwrap() };\n    \
         let mut s = [0.0; N];\n    \
         let rc = match f(&q, &a(0), &a(1), &mut s) { Ok(()) => 0, Err(e) => code(&e) };\n    \
         let mut out = rc.to_string();\n    \
         for x in s { out.push_str(&format!(\" {:?}\", if rc == 0 { x } else { 0.0 })); }\n    out\n}\n\
         fn main() {\n    use std::io::BufRead;\n    for line in std::io::stdin().lock().lines() {\n        \
         let line = line.unwrap();\n        let mut it = line.split_whitespace();\n        \
         let k: usize = it.next().unwrap().parse().unwrap();\n        let _m: usize = it.next().unwrap().parse().unwrap();\n        let _n: usize = it.next().unwrap().parse().unwrap();\n        \
         let v: Vec<f64> = it.map(|x| x.parse().unwrap()).collect();\n        let out = match k {\n",
    );
    for (k, m) in mods.iter().enumerate() {
        let quat = if m.floating {
            format!("m{k}::SolveError::NotUnitQuaternion => 3, ")
        } else {
            String::new()
        };
        let _ = writeln!(
            main_rs,
            "            {k} => call(m{k}::solve, &v, |e| match e {{ m{k}::SolveError::NonFinite => 1, {quat}_ => 2 }}),"
        );
    }
    main_rs.push_str("            _ => panic!(\"module\"),\n        };\n        println!(\"{out}\");\n    }\n}\n");
    std::fs::write(dir.join("main.c"), &main_c).unwrap();
    std::fs::write(dir.join("main.rs"), &main_rs).unwrap();
    let (c_bin, rs_bin) = compile_mains(&dir);
    // States: every module's, plus one non-finite input per module (and a root quaternion off
    // unit norm per floating-base module).
    let mut input = String::new();
    let fmt = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:?}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    for (k, m) in mods.iter().enumerate() {
        for [q, qd, kn, _] in &m.states {
            let (q, qd, kn) = (fmt(q), fmt(qd), fmt(kn));
            let _ = writeln!(input, "{k} {} {} {q} {qd} {kn}", m.nq, m.nv);
        }
        let [q, qd, kn, _] = &m.states[0];
        let mut bad = qd.clone();
        bad[m.nv - 1] = f64::NAN;
        let (fq, bad, kn) = (fmt(q), fmt(&bad), fmt(kn));
        let _ = writeln!(input, "{k} {} {} {fq} {bad} {kn}", m.nq, m.nv);
        if m.floating {
            let mut off = q.clone();
            off[3..7].iter_mut().for_each(|x| *x *= 1.0 + 1e-6);
            let (off, qd) = (fmt(&off), fmt(qd));
            let _ = writeln!(input, "{k} {} {} {off} {qd} {kn}", m.nq, m.nv);
        }
    }
    for (lang, bin) in [("C", &c_bin), ("Rust", &rs_bin)] {
        let text = run(bin, &input.replace("NaN", "nan"));
        let mut lines = text.lines();
        let mut worst = (0.0f64, String::new());
        let mut floating_checked = 0;
        let mut worst_floating = (0.0f64, String::new());
        let (mut worst_pinocchio, mut pinocchio_checked) = (0.0f64, 0);
        for m in &mods {
            for (s, [.., want]) in m.states.iter().enumerate() {
                let line = lines.next().expect("an output line");
                let mut it = line.split_whitespace();
                assert_eq!(it.next(), Some("0"), "{lang} {}: state {s} failed", m.label);
                let got: Vec<f64> = it.map(|x| x.parse().unwrap()).collect();
                let scale = 1.0 + want.iter().fold(0.0f64, |a, x| a.max(x.abs()));
                let err = got
                    .iter()
                    .zip(want)
                    .fold(0.0f64, |a, (g, w)| a.max((g - w).abs()))
                    / scale;
                assert!(
                    err <= m.tols[s],
                    "{lang} {}: state {s}: error {err:e}\n got {got:?}\nwant {want:?}",
                    m.label
                );
                if m.tols[s] > 1e-12 {
                    worst_pinocchio = worst_pinocchio.max(err);
                    pinocchio_checked += 1;
                    continue;
                }
                if err > worst.0 {
                    worst = (err, m.label.clone());
                }
                if m.floating && err > worst_floating.0 {
                    worst_floating = (err, m.label.clone());
                }
            }
            let line = lines.next().expect("an output line");
            assert!(
                line.starts_with("1 "),
                "{lang} {}: NaN input gives {line}",
                m.label
            );
            if m.floating {
                let line = lines.next().expect("an output line");
                assert!(
                    line.starts_with("3 "),
                    "{lang} {}: a quaternion off unit norm gives {line}",
                    m.label
                );
                floating_checked += 1;
            }
        }
        assert!(
            floating_checked >= 7,
            "{lang}: the floating-base modules ran"
        );
        assert!(
            pinocchio_checked >= 50,
            "{lang}: Pinocchio's solo12_ff values were checked"
        );
        eprintln!(
            "{lang}: floating base against Pinocchio (solo12_ff.json, {pinocchio_checked} solves), \
             largest relative error {worst_pinocchio:e}"
        );
        eprintln!(
            "{lang}: {} modules agree; largest relative error {:e} ({})",
            mods.len(),
            worst.0,
            worst.1
        );
        eprintln!(
            "{lang}: floating base, largest relative error {:e} ({})",
            worst_floating.0, worst_floating.1
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A generated contact solver: label, (nq, nv, nc), C and Rust sources, states (q, qd, τ,
/// expected q̈ and contact wrenches).
type ContactModule = (String, [usize; 3], String, String, Vec<[Vec<f64>; 4]>);

/// Rigid contacts (tests/reference's `solo12_contacts`: four point feet, `g1_contacts`: two 6d
/// ankles, both on a free-flyer): forward dynamics with contacts
/// and inverse dynamics with the minimum-norm contact wrenches, under the named orderings,
/// generated in C and Rust, against `solve_into` (q̈ or τ and the contact wrenches `Floop`,
/// ≤ 1e-12 of the scale) at the reference's states (contacts at rest; the reference's
/// consistent `a` for inverse dynamics) and at random ones (q̈ from forward dynamics).
#[test]
fn generated_contacts_agree_with_solve_into() {
    use fgdyn_dynamics::LoopProblem;
    let dir = std::env::temp_dir().join(format!("fgdyn-codegen-contacts-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut seed = 11u64;
    let mut mods: Vec<ContactModule> = Vec::new();
    for name in ["solo12_contacts", "g1_contacts"] {
        let r = fgdyn_testdata::reference_json(name);
        let urdf = fgdyn_testdata::reference_dir().join(r["urdf"].as_str().unwrap());
        let robot = Robot::from_urdf_file(urdf).unwrap().with_floating_base();
        let form: serde_json::Value = (r["contacts"].as_array().unwrap().iter())
            .map(|c| serde_json::json!({"link": c["link"], "type": c["type"]}))
            .collect();
        let contacts = robot.contacts_from_json(&form).unwrap();
        let nc: usize = contacts.iter().map(|c| c.rows()).sum();
        let (n, nq, nv) = (robot.dof(), robot.nq(), robot.nv());
        let inverse = LoopProblem::inverse(&vec![true; n]).with_root(TreeJoint::Passive);
        let inverse = DynamicsGraph::with_contacts(&robot, &contacts, inverse).unwrap();
        let forward =
            DynamicsGraph::with_contacts(&robot, &contacts, LoopProblem::forward(&robot)).unwrap();
        let fwd_plan = forward.plan(&Ordering::Aba).unwrap();
        let mut fwd_out = fwd_plan.new_output();
        let cases = r["cases"].as_array().unwrap();
        let floats = |v: &serde_json::Value| fgdyn_testdata::floats(v);
        // States (q, qd, tau, q̈ consistent with the contacts): the reference's, then random
        // ones (q̈ from forward dynamics with contacts).
        let mut base_states = Vec::new();
        for s in 0..cases.len() + STATES {
            let (q, qd, tau) = match cases.get(s) {
                Some(case) => {
                    let mut tau = vec![0.0; 6];
                    tau.extend(floats(&case["forward"]["tau"]));
                    (floats(&case["q"]), floats(&case["v"]), tau)
                }
                None => {
                    let mut q = state(nq, &mut seed);
                    let norm = q[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
                    q[3..7].iter_mut().for_each(|x| *x /= norm);
                    let tau: Vec<f64> = state(nv, &mut seed).iter().map(|x| 5.0 * x).collect();
                    (q, state(nv, &mut seed), tau)
                }
            };
            let mut ws = fwd_plan.new_workspace();
            let zeros = vec![0.0; nv];
            let input = Input::new(&q, &qd, &zeros, &tau);
            fwd_plan.solve_into(&mut ws, &input, &mut fwd_out).unwrap();
            let qdd = match cases.get(s) {
                Some(case) => floats(&case["inverse"]["a"]),
                None => fwd_out.qdd.clone(),
            };
            base_states.push([q, qd, tau, qdd]);
        }
        for (problem, graph) in [("forward", &forward), ("inverse", &inverse)] {
            for ordering in [Ordering::Rnea, Ordering::Crba, Ordering::Aba] {
                let plan = graph.plan(&ordering).unwrap();
                let label = format!("{name} {problem} {}", ordering.name());
                let gen = |lang| generate(&plan, &Options::new(lang)).unwrap();
                let (c, rust) = (gen(Lang::C), gen(Lang::Rust));
                assert_eq!((c.nq, c.nv, c.nc), (nq, nv, nc), "{label}");
                assert!(
                    c.source.contains(&format!("#define FGDYN_NC {nc}")),
                    "{label}"
                );
                assert!(rust.source.contains("contacts: &mut [f64; NC]"), "{label}");
                let mut ws = plan.new_workspace();
                let mut out = plan.new_output();
                let mut states = Vec::new();
                for [q, qd, tau, qdd] in &base_states {
                    let zeros = vec![0.0; nv];
                    // Forward: τ known (q̈ unread); inverse: q̈ known, τ_root = 0.
                    let (kn, input) = match problem {
                        "forward" => (tau.clone(), Input::new(q, qd, &zeros, tau)),
                        _ => (qdd.clone(), Input::new(q, qd, qdd, &zeros)),
                    };
                    plan.solve_into(&mut ws, &input, &mut out)
                        .unwrap_or_else(|e| panic!("{label}: {e}"));
                    let mut want = match problem {
                        "forward" => out.qdd.clone(),
                        _ => out.tau.clone(),
                    };
                    for (k, ct) in contacts.iter().enumerate() {
                        want.extend_from_slice(&out.loop_wrench[k].as_slice()[6 - ct.rows()..]);
                    }
                    states.push([q.clone(), qd.clone(), kn, want]);
                }
                mods.push((label, [nq, nv, nc], c.source, rust.source, states));
            }
        }
    }
    // One program per language; each reads "k q… qd… tau…" and prints "rc solved… contacts…".
    let solvers: Vec<common::Solver> = (mods.iter())
        .map(|(_, lens, c, rust, _)| common::Solver {
            lens: *lens,
            extra_known: 0,
            c: c.as_str(),
            rust: rust.as_str(),
        })
        .collect();
    let (c_bin, rs_bin) = common::build_mains(&dir, &solvers);
    let fmt = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:?}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let mut input = String::new();
    for (k, (.., states)) in mods.iter().enumerate() {
        for [q, qd, tau, _] in states {
            let _ = writeln!(input, "{k} {} {} {}", fmt(q), fmt(qd), fmt(tau));
        }
    }
    for (lang, bin) in [("C", &c_bin), ("Rust", &rs_bin)] {
        // Input from a file: the output exceeds a pipe's buffer (no write/read deadlock).
        let file = dir.join("input.txt");
        std::fs::write(&file, &input).unwrap();
        let out = Command::new(bin)
            .stdin(std::fs::File::open(&file).unwrap())
            .output()
            .unwrap();
        assert!(out.status.success(), "{} failed", bin.display());
        let text = String::from_utf8(out.stdout).unwrap();
        let mut lines = text.lines();
        let mut worst = (0.0f64, String::new());
        let mut checked = 0;
        for (label, .., states) in &mods {
            for (s, [.., want]) in states.iter().enumerate() {
                let line = lines.next().expect("an output line");
                let mut it = line.split_whitespace();
                assert_eq!(it.next(), Some("0"), "{lang} {label}: state {s} failed");
                let got: Vec<f64> = it.map(|x| x.parse().unwrap()).collect();
                assert_eq!(got.len(), want.len(), "{lang} {label}");
                let scale = 1.0 + want.iter().fold(0.0f64, |a, x| a.max(x.abs()));
                let err =
                    (got.iter().zip(want)).fold(0.0f64, |a, (g, w)| a.max((g - w).abs())) / scale;
                assert!(
                    err <= 1e-12,
                    "{lang} {label}: state {s}: error {err:e}\n got {got:?}\nwant {want:?}"
                );
                if err > worst.0 {
                    worst = (err, label.clone());
                }
                checked += 1;
            }
        }
        assert!(
            checked >= 6 * (10 + STATES),
            "{lang}: every contact module ran"
        );
        eprintln!(
            "{lang}: contacts, {checked} solves, largest relative error {:e} ({})",
            worst.0, worst.1
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
