//! `fgdyn-fuzz`: grammar-aware, seeded fuzzing of fgdyn on stable Rust.
//!
//! ```text
//! cargo run --release -p fgdyn-fuzz -- --iterations N [--seed S] [--fgdyn PATH] [--out DIR]
//! ```
//!
//! Seeds are the repository's models (`models/`, `tests/reference/models/`: URDF, SDFormat,
//! loop descriptions) and `fgdyn solve` cases made for the bundled robots. Each iteration
//! mutates one seed where the readers look (`xml.rs`, `json.rs`) and checks:
//! - **no panic**: the library runs in-process under `catch_unwind`;
//! - **no crash**: the classes that abort a process (deeply nested XML) and a sample of the
//!   others run through the `fgdyn` binary (`--fgdyn`, by default next to this program), whose
//!   exit status must be 0, 1 or 2;
//! - **no hang**: a watchdog ends the run when one input takes longer than `--timeout` seconds;
//! - **no non-finite result, no wrong answer**: random cases on every model that loads are
//!   solved by the classical algorithms and by the factor graph under random orderings
//!   (`check.rs`); values must be finite, agree, or else satisfy the equations of motion;
//! - **graph == classic verdicts**: solved by both or refused by both (in-process and per
//!   `fgdyn solve` line, `cli.rs`).
//!
//! Findings are counted by class, the inputs written to `--out` (default `target/fuzz`). The
//! exit status is 1 when a panic, crash, hang, non-finite or wrong answer, or lost case was
//! found. Verdict and value disagreements are reported but fatal only with `--strict`. A
//! verdict disagreement on a problem double precision cannot decide is classified apart and
//! never fatal (`check::verdict_class`): `illcond` when the Jacobi-scaled mass-matrix block of
//! the unknown q̈ or the equilibrated factor-graph system has `κ₂ ≥ 1e-6/ε ≈ 4.5e9` (then `κ ε`
//! reaches the harness's value tolerance 1e-6), `overflow` when some `|q̇| ≥ √f64::MAX`.

mod check;
mod cli;
mod json;
mod rng;
mod xml;

use check::Finding;
use fgdyn_model::Robot;
use rng::Rng;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering as AtomicOrdering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const FATAL: [&str; 6] = ["panic", "crash", "hang", "nonfinite", "wrong", "lost"];
/// Disagreements on problems double precision cannot decide (`check::verdict_class`): counted,
/// never failures.
const ACCEPTED: [&str; 2] = ["illcond", "overflow"];

struct Args {
    iterations: u64,
    seed: u64,
    fgdyn: PathBuf,
    out: PathBuf,
    timeout: Duration,
    strict: bool,
    /// Inputs written per class (`--keep`).
    keep: u64,
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn parse_args() -> Result<Args, String> {
    let exe_dir = std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
        .unwrap_or_default();
    let mut a = Args {
        iterations: 1000,
        seed: 1,
        fgdyn: exe_dir.join("fgdyn"),
        out: repo().join("target/fuzz"),
        timeout: Duration::from_secs(20),
        strict: false,
        keep: 20,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or(format!("{flag} needs a value"));
        match flag.as_str() {
            "--iterations" => {
                a.iterations = value()?.parse().map_err(|e| format!("--iterations: {e}"))?
            }
            "--seed" => a.seed = value()?.parse().map_err(|e| format!("--seed: {e}"))?,
            "--fgdyn" => a.fgdyn = PathBuf::from(value()?),
            "--out" => a.out = PathBuf::from(value()?),
            "--timeout" => {
                a.timeout = Duration::from_secs_f64(
                    value()?.parse().map_err(|e| format!("--timeout: {e}"))?,
                )
            }
            "--strict" => a.strict = true,
            "--keep" => a.keep = value()?.parse().map_err(|e| format!("--keep: {e}"))?,
            "-h" | "--help" => {
                println!("fgdyn-fuzz --iterations N [--seed S] [--fgdyn PATH] [--out DIR] [--timeout SECONDS] [--strict] [--keep INPUTS_PER_CLASS (20)]");
                std::process::exit(0);
            }
            other => return Err(format!("unknown argument {other}")),
        }
    }
    if !a.fgdyn.is_file() {
        return Err(format!(
            "{}: no fgdyn binary (build it: cargo build --release -p fgdyn-cli, or give --fgdyn PATH)",
            a.fgdyn.display()
        ));
    }
    Ok(a)
}

/// A model seed: its tree and the file extension its reader wants.
struct ModelSeed {
    name: String,
    tree: xml::Elem,
    ext: &'static str,
}

fn model_seeds() -> Vec<ModelSeed> {
    let mut out = Vec::new();
    for dir in [
        "models",
        "tests/reference/models",
        "tests/reference/models/gtdynamics",
    ] {
        let Ok(entries) = std::fs::read_dir(repo().join(dir)) else {
            continue;
        };
        let mut paths: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
        paths.sort();
        for p in paths {
            let ext = match p.extension().and_then(|e| e.to_str()) {
                Some("urdf") => "urdf",
                Some("sdf") => "sdf",
                _ => continue,
            };
            let text = std::fs::read_to_string(&p).expect("seed readable");
            out.push(ModelSeed {
                name: p.display().to_string(),
                tree: xml::parse(&text),
                ext,
            });
        }
    }
    out
}

/// Loop descriptions with the URDF tree they belong to (`X_loop.json` + `X_tree.urdf`).
fn loop_seeds() -> Vec<(Robot, Value)> {
    let dir = repo().join("tests/reference/models");
    let mut out = Vec::new();
    for e in std::fs::read_dir(&dir)
        .expect("tests/reference/models")
        .flatten()
    {
        let name = e.file_name().to_string_lossy().into_owned();
        if let Some(stem) = name.strip_suffix("_loop.json") {
            let tree = dir.join(format!("{stem}_tree.urdf"));
            if let (Ok(robot), Ok(text)) = (
                Robot::from_urdf_file(&tree),
                std::fs::read_to_string(e.path()),
            ) {
                out.push((robot, serde_json::from_str(&text).expect("seed JSON")));
            }
        }
    }
    out
}

/// A valid `fgdyn solve` case for `robot` (random values and known/unknown pattern).
fn case_seed(rng: &mut Rng, robot: &Robot) -> Value {
    let n = robot.dof();
    let v = |rng: &mut Rng| -> Vec<f64> { (0..n).map(|_| rng.range(-2.0, 2.0)).collect() };
    let (q, qd) = (v(rng), v(rng));
    let mut qdd: Vec<Value> = v(rng).into_iter().map(Value::from).collect();
    let mut tau: Vec<Value> = v(rng).into_iter().map(Value::from).collect();
    let pattern = rng.below(3);
    for j in 0..n {
        let known_qdd = match pattern {
            0 => true,
            1 => false,
            _ => rng.chance(0.5),
        };
        if known_qdd {
            tau[j] = Value::Null
        } else {
            qdd[j] = Value::Null
        }
    }
    json!({"q": q, "qd": qd, "qdd": qdd, "tau": tau})
}

fn panic_text(e: Box<dyn std::any::Any + Send>) -> String {
    e.downcast_ref::<String>()
        .cloned()
        .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_else(|| "(no message)".into())
}

struct Report {
    counts: BTreeMap<&'static str, u64>,
    out: PathBuf,
    keep: u64,
}

impl Report {
    fn add(&mut self, findings: Vec<Finding>, input: &str) {
        for f in findings {
            let n = self.counts.entry(f.class).or_default();
            *n += 1;
            if *n <= self.keep {
                let file = self.out.join(format!("{}-{n}.txt", f.class));
                let _ = std::fs::write(&file, format!("{}\n---- input ----\n{input}", f.detail));
                if *n <= 3 {
                    let d: String = f.detail.chars().take(400).collect();
                    eprintln!("[{}] {d}\n  (input: {})", f.class, file.display());
                }
            }
        }
    }
}

fn main() {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("fgdyn-fuzz: {e}");
            std::process::exit(2);
        }
    };
    std::fs::create_dir_all(&args.out).expect("--out is writable");
    std::panic::set_hook(Box::new(|_| {})); // panics are findings, reported below
    let models = model_seeds();
    let loops = loop_seeds();
    let case_models: Vec<(PathBuf, Robot)> = ["planar_rr.urdf", "rrr.urdf", "puma560.urdf"]
        .iter()
        .map(|m| {
            let p = repo().join("models").join(m);
            let r = Robot::from_urdf_file(&p).expect("bundled model");
            (p, r)
        })
        .collect();

    // Watchdog: an input that takes longer than the timeout ends the run.
    let started = Arc::new(AtomicU64::new(0));
    let current = Arc::new(Mutex::new(String::new()));
    let clock = Instant::now();
    {
        let (started, current, out, timeout) = (
            started.clone(),
            current.clone(),
            args.out.clone(),
            args.timeout,
        );
        std::thread::spawn(move || loop {
            std::thread::sleep(Duration::from_millis(500));
            let s = started.load(AtomicOrdering::Relaxed);
            // Saturating: `started` may be stored after the load above within the same
            // millisecond (s = now + 1), which wrapped around to a false "hang".
            let now = clock.elapsed().as_millis() as u64;
            if s != 0 && now.saturating_sub(s) > timeout.as_millis() as u64 {
                let file = out.join("hang.txt");
                let input = current.lock().map(|c| c.clone()).unwrap_or_default();
                let _ = std::fs::write(&file, input);
                eprintln!(
                    "[hang] an input took more than {:?}: {}",
                    timeout,
                    file.display()
                );
                std::process::exit(3);
            }
        });
    }

    let mut rng = Rng::new(args.seed);
    let mut report = Report {
        counts: BTreeMap::new(),
        out: args.out.clone(),
        keep: args.keep,
    };
    let (mut n_models, mut n_loaded, mut n_loops, mut n_cases, mut n_cli) =
        (0u64, 0u64, 0u64, 0u64, 0u64);
    let mut batch: Vec<String> = Vec::new();
    let mut batch_model = 0usize;
    let scratch = args.out.join("scratch");
    std::fs::create_dir_all(&scratch).expect("scratch folder");
    let t0 = Instant::now();
    for i in 0..args.iterations {
        let kind = rng.below(20);
        let (input, findings) = if kind < 14 {
            // A mutated model.
            n_models += 1;
            let seed = &models[rng.below(models.len())];
            let (text, deep) = xml::mutate(&mut rng, &seed.tree);
            let mut findings = Vec::new();
            if deep || rng.chance(0.002) {
                n_cli += 1;
                findings.extend(cli::check_model(
                    &args.fgdyn,
                    &scratch,
                    &text,
                    seed.ext,
                    args.timeout,
                ));
            }
            if !deep {
                *current.lock().expect("watchdog") = text.clone();
                started.store(
                    clock.elapsed().as_millis() as u64 + 1,
                    AtomicOrdering::Relaxed,
                );
                let mut case_rng = rng.clone();
                let result = catch_unwind(AssertUnwindSafe(|| {
                    let loaded = match seed.ext {
                        "sdf" => Robot::from_sdf_str(&text, "fuzz.sdf"),
                        _ => Robot::from_str_any(&text, "fuzz.urdf"),
                    };
                    match loaded {
                        Ok(robot) => {
                            if robot.total_mass().is_nan() || robot.total_mass().is_infinite() {
                                return (
                                    true,
                                    vec![Finding {
                                        class: "nonfinite",
                                        detail: "total mass".into(),
                                    }],
                                );
                            }
                            (true, check::check(&robot, &mut case_rng))
                        }
                        Err(e) => {
                            let m = e.to_string();
                            let long = m.len() > 5000;
                            (
                                false,
                                if long {
                                    vec![Finding {
                                        class: "wrong",
                                        detail: format!("a message of {} bytes", m.len()),
                                    }]
                                } else {
                                    vec![]
                                },
                            )
                        }
                    }
                }));
                started.store(0, AtomicOrdering::Relaxed);
                rng.next_u64();
                match result {
                    Ok((loaded, f)) => {
                        n_loaded += loaded as u64;
                        findings.extend(f);
                    }
                    Err(p) => findings.push(Finding {
                        class: "panic",
                        detail: format!("{}: {}", seed.name, panic_text(p)),
                    }),
                }
            }
            (text, findings)
        } else if kind < 17 && !loops.is_empty() {
            // A mutated loop description.
            n_loops += 1;
            let (robot, seed) = &loops[rng.below(loops.len())];
            let mut text = json::mutate(&mut rng, seed);
            if rng.chance(0.02) {
                text.insert(0, '\u{feff}');
            }
            let result = catch_unwind(AssertUnwindSafe(|| {
                robot
                    .clone()
                    .with_loops_str(&text, "fuzz_loop.json")
                    .map(|_| ())
            }));
            let findings = match result {
                Ok(_) => vec![],
                Err(p) => vec![Finding {
                    class: "panic",
                    detail: format!("with_loops_str: {}", panic_text(p)),
                }],
            };
            (text, findings)
        } else {
            // A case line, solved in batches through `fgdyn solve`.
            n_cases += 1;
            let robot = &case_models[batch_model].1;
            let seed = case_seed(&mut rng, robot);
            let mut text = if rng.chance(0.7) {
                serde_json::to_string(&seed).expect("json")
            } else {
                json::mutate(&mut rng, &seed)
            };
            if batch.is_empty() && rng.chance(0.1) {
                text.insert(0, '\u{feff}');
            }
            batch.push(text);
            let mut findings = Vec::new();
            if batch.len() >= 200 || i + 1 == args.iterations {
                findings = cli::check_cases(
                    &args.fgdyn,
                    &case_models[batch_model].0,
                    &case_models[batch_model].1,
                    &batch,
                    args.timeout * 10,
                );
                let input = batch.join("\n");
                batch.clear();
                batch_model = rng.below(case_models.len());
                report.add(findings, &input);
                findings = Vec::new();
            }
            (String::new(), findings)
        };
        report.add(findings, &input);
        if (i + 1) % 25_000 == 0 {
            eprintln!(
                "{} inputs in {:.0} s, findings {:?}",
                i + 1,
                t0.elapsed().as_secs_f64(),
                report.counts
            );
        }
    }
    if !batch.is_empty() {
        let f = cli::check_cases(
            &args.fgdyn,
            &case_models[batch_model].0,
            &case_models[batch_model].1,
            &batch,
            args.timeout * 10,
        );
        report.add(f, &batch.join("\n"));
    }
    let secs = t0.elapsed().as_secs_f64();
    println!(
        "fgdyn-fuzz: {} inputs (seed {}) in {secs:.1} s: {n_models} models ({n_loaded} loaded and solved), {n_loops} loop descriptions, {n_cases} solve cases; {n_cli} models through the binary",
        args.iterations, args.seed
    );
    println!("findings: {:?}", report.counts);
    let fatal: u64 = report
        .counts
        .iter()
        .filter(|(c, _)| FATAL.contains(c) || (args.strict && !ACCEPTED.contains(c)))
        .map(|(_, n)| n)
        .sum();
    if fatal > 0 {
        println!(
            "FAILED: {fatal} findings (inputs in {})",
            args.out.display()
        );
        std::process::exit(1);
    }
    println!("clean");
}
