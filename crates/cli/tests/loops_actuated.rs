//! Actuators on loop-closing joints through the command line: `fgdyn solve`, `inverse`,
//! `forward` and `hybrid` on GTDynamics' five-bar (borglab/GTDynamics
//! `cpp/tests/testLinearClosedLoop.cpp`, written out as `models/fivebar_gtdynamics.sdf`), with
//! j1 and the loop-closing j5 actuated; the expected torques are the GTDynamics test's.

mod common;
use common::*;
use serde_json::{json, Value};

const NAMES: [&str; 5] = ["j1", "j2", "j3", "j4", "j5"];

fn fivebar() -> String {
    model("fivebar_gtdynamics.sdf")
}

fn solve(lines: &[Value]) -> Run {
    let text: String = lines.iter().map(|l| format!("{l}\n")).collect();
    fgdyn(&["solve", &fivebar()], &text)
}

/// `ID_factor_graph.gravity_y`, then `FD_factor_graph.gravity_y` with the solved torques
/// (q = 0, q̇ = [0.15, −0.15, 0.15, 0, −0.15], q̈ = 0): τ = [−15.3492717, 0, 0, 0, −19.9866815]
/// (the test's tolerance 1e-5); also with the loop joint's q̇ given (checked against the tree).
#[test]
fn solve_fivebar_j1_j5_actuated() {
    let qd = [0.15, -0.15, 0.15, 0.0, -0.15];
    let inverse = json!({"q": [0, 0, 0, 0], "qd": qd, "gravity": [0, -9.8, 0],
                         "qdd": {"j1": 0, "j5": 0}, "tau": {"j2": 0, "j3": 0, "j4": 0}});
    let run = solve(&[inverse]);
    assert_eq!(run.code, 0, "{}\n{}", run.stdout, run.stderr);
    let out = &run.lines()[0];
    let names: Vec<&str> = out["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(names, NAMES);
    let tau = floats(&out["tau"]);
    assert_close("tau", &tau, &TAU_J1_J5, 1e-5);
    assert!(out["loop_wrenches"]["j5"].is_array(), "{out}");
    // Forward dynamics with every τ given, the loop joint's included: q̈ = 0.
    let forward = json!({"q": [0, 0, 0, 0], "qd": [0.15, -0.15, 0.15, 0], "gravity": [0, -9.8, 0],
                         "tau": tau});
    let run = solve(&[forward]);
    assert_eq!(run.code, 0, "{}\n{}", run.stdout, run.stderr);
    let qdd = floats(&run.lines()[0]["qdd"]);
    assert_close("qdd", &qdd, &[0.0; 5], 1e-9);
    // (Under-actuation cannot arise here: every joint with a given q̈ has its τ solved.)
}

/// `fgdyn inverse|forward|hybrid` on a model with loops, as tables and as the solve JSON.
/// τ of the five-bar actuated at j1 and j5 (GTDynamics' values).
const TAU_J1_J5: [f64; 5] = [-15.3492717, 0.0, 0.0, 0.0, -19.9866815];

/// `fgdyn forward MODEL --q 0,0,0,0 --qd QD --tau TAU [extra…]`, τ written to the last digit.
fn forward(model: &str, qd: &str, tau: &[f64], extra: &[&str]) -> Run {
    let t: Vec<String> = tau.iter().map(|x| format!("{x:.17e}")).collect();
    let t = t.join(",");
    let mut args = vec![
        "forward",
        model,
        "--q",
        "0,0,0,0",
        "--qd",
        qd,
        "--tau",
        t.as_str(),
    ];
    args.extend(extra);
    ok(&args)
}

#[test]
fn inverse_forward_hybrid_commands_on_loops() {
    let m = fivebar();
    // Hybrid: q̈ of j1 and j5 given, τ of j2–j4: the GTDynamics test's inverse dynamics.
    let run = ok(&[
        "hybrid",
        &m,
        "--q",
        "0,0,0,0",
        "--qd",
        "0.15,-0.15,0.15,0",
        "--qdd",
        "j1=0,j5=0",
        "--tau",
        "j2=0,j3=0,j4=0",
        "--gravity",
        "0,-9.8,0",
        "--json",
    ]);
    let out: Value = serde_json::from_str(run.stdout.trim()).unwrap();
    let tau = floats(&out["tau"]);
    assert_close("tau", &tau, &TAU_J1_J5, 1e-5);
    // Forward with those torques, as a table.
    let run = forward(&m, "0.15,-0.15,0.15,0", &tau, &["--gravity", "0,-9.8,0"]);
    assert!(
        run.stdout
            .contains("forward dynamics of \"fivebar_gtdynamics\" (closed loops")
            && run.stdout.contains("j5")
            && run.stdout.contains("loop wrenches"),
        "{}",
        run.stdout
    );
    // Inverse with the tree joints' q̈ only: loop joint passive, tree joints actuated
    // (redundant: minimum-norm torques), and forward of those gives the q̈ back.
    let run = ok(&[
        "inverse", &m, "--q", "0,0,0,0", "--qd", "0,0,0,0", "--qdd", "0,0,0,0", "--json",
    ]);
    let out: Value = serde_json::from_str(run.stdout.trim()).unwrap();
    let tau = floats(&out["tau"]);
    assert_eq!(tau[4], 0.0);
    let run = forward(&m, "0,0,0,0", &tau, &["--json"]);
    let out: Value = serde_json::from_str(run.stdout.trim()).unwrap();
    assert_close("qdd", &floats(&out["qdd"]), &[0.0; 5], 1e-9);
    // A bad vector names the joints.
    let run = fgdyn(
        &[
            "forward", &m, "--q", "0,0,0,0", "--qd", "0,0,0,0", "--tau", "1,2",
        ],
        "",
    );
    assert_eq!(run.code, 1);
    assert!(run.stderr.contains("j1, j2, j3, j4, j5"), "{}", run.stderr);
}
