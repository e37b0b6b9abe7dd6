//! Helpers shared by the integration tests: run the `fgdyn` binary, find models and references.
#![allow(dead_code)]

use serde_json::Value;
use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Stdio};

/// What a run of `fgdyn` produced.
pub struct Run {
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
}

impl Run {
    /// stdout parsed as JSON Lines.
    pub fn lines(&self) -> Vec<Value> {
        self.stdout
            .lines()
            .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("bad output line {l}: {e}")))
            .collect()
    }
}

/// Runs `fgdyn args..` with `stdin` as standard input.
pub fn fgdyn(args: &[&str], stdin: &str) -> Run {
    let mut child = Command::new(env!("CARGO_BIN_EXE_fgdyn"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("cannot start fgdyn");
    let mut input = child.stdin.take().unwrap();
    let text = stdin.to_string();
    let writer = std::thread::spawn(move || {
        let _ = input.write_all(text.as_bytes());
    });
    let out = child.wait_with_output().expect("fgdyn did not finish");
    writer.join().unwrap();
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert!(!stderr.contains("panicked"), "fgdyn panicked: {stderr}");
    Run {
        code: out.status.code().expect("killed by a signal"),
        stdout: String::from_utf8(out.stdout).unwrap(),
        stderr,
    }
}

/// A bundled model in the workspace's models/.
pub fn model(name: &str) -> String {
    format!("{}/../../models/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// `tests/reference`, relative to this crate.
pub fn reference_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/reference")
}

/// A reference file (Pinocchio's values) parsed, and a JSON array of numbers.
#[allow(unused_imports)]
pub use fgdyn_testdata::{floats, reference_json as reference};

/// Asserts `|a − b| ≤ tol · max(1, |b|)` entry by entry.
pub fn assert_close(what: &str, a: &[f64], b: &[f64], tol: f64) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= tol * y.abs().max(1.0),
            "{what}[{k}]: {x} vs {y} (diff {:e})",
            (x - y).abs()
        );
    }
}

/// A file under Cargo's per-target temp dir with the given contents.
pub fn temp_file(name: &str, contents: &str) -> String {
    let path = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::write(&path, contents).unwrap();
    path.display().to_string()
}

/// Runs `fgdyn ARGS… -o FILE` with `FILE` named `file` in a fresh folder `dir` (under Cargo's
/// per-target temp dir), asserts it succeeded and printed nothing, and returns what it wrote.
pub fn written_by(dir: &str, file: &str, args: &[&str]) -> String {
    let path = fresh_dir(dir).join(file);
    let mut all = args.to_vec();
    all.extend(["-o", path.to_str().unwrap()]);
    let run = ok(&all);
    assert!(run.stdout.is_empty(), "{all:?}: {}", run.stdout);
    std::fs::read_to_string(&path).unwrap()
}

/// `fgdyn bench MODEL --floating-base --problem PROBLEM [extra…] --orderings rnea,aba,nd
/// --reps 3 --json`, asserted to succeed: its JSON.
pub fn bench_floating_json(model: &str, problem: &str, extra: &[&str]) -> Value {
    let mut args = vec!["bench", model, "--floating-base", "--problem", problem];
    args.extend(extra);
    args.extend(["--orderings", "rnea,aba,nd", "--reps", "3", "--json"]);
    let run = fgdyn(&args, "");
    assert_eq!(run.code, 0, "{args:?}: {}", run.stderr);
    serde_json::from_str(run.stdout.trim()).unwrap()
}

/// Solo-12 (`tests/reference/models`) on its four point feet: the model's path and a contacts
/// file (`{tag}_solo_feet.json` in Cargo's per-target temp dir).
pub fn solo12_feet(tag: &str) -> (String, String) {
    let solo = reference_dir()
        .join("models/solo12.urdf")
        .display()
        .to_string();
    let list: Vec<String> = ["FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"]
        .iter()
        .map(|f| format!(r#"{{"link": "{f}", "type": "point"}}"#))
        .collect();
    let feet = temp_file(
        &format!("{tag}_solo_feet.json"),
        &format!("[{}]", list.join(",")),
    );
    (solo, feet)
}

/// `fgdyn bench` of Solo-12 on its four feet ([`solo12_feet`], `--floating-base --contacts`)
/// for `problem`, orderings `aba,md`, 2 repetitions, `--json`, with `extra` arguments.
pub fn bench_solo12_feet(tag: &str, problem: &str, extra: &[&str]) -> Value {
    let (urdf, file) = solo12_feet(tag);
    let mut args = vec![
        "bench",
        &urdf,
        "--floating-base",
        "--contacts",
        &file,
        "--problem",
        problem,
    ];
    args.extend(extra);
    args.extend(["--orderings", "aba,md", "--reps", "2", "--json"]);
    json_ok(&args)
}

/// Runs `fgdyn` with no input, asserts it succeeded, and parses its output as one JSON value.
pub fn json_ok(args: &[&str]) -> Value {
    serde_json::from_str(ok(args).stdout.trim()).unwrap()
}

/// Runs `fgdyn` with no input and asserts it succeeded.
pub fn ok(args: &[&str]) -> Run {
    let run = fgdyn(args, "");
    assert_eq!(run.code, 0, "{args:?}: {}", run.stderr);
    run
}

/// An empty folder under Cargo's per-target temp dir (emptied if it exists).
pub fn fresh_dir(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}
