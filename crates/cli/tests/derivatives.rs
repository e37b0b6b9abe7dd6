//! `fgdyn solve --derivatives` against Pinocchio's analytical derivatives
//! (tests/reference/ur5_derivatives.json, panda_derivatives.json, solo12_ff_derivatives.json with
//! `--floating-base`: nv × nv, the root's q columns in the tangent space), its contract (the
//! added key, the errors), and `fgdyn bench --derivatives` (also `--floating-base`, and
//! `--threads`: derivative batches).

mod common;
use common::*;
use serde_json::{json, Value};

fn matrix(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(floats).collect()
}

/// Largest entry error relative to the largest entry of `expected`.
fn rel_err(got: &[Vec<f64>], expected: &[Vec<f64>]) -> f64 {
    let scale = expected
        .iter()
        .flatten()
        .fold(0.0f64, |m, x| m.max(x.abs()));
    got.iter()
        .flatten()
        .zip(expected.iter().flatten())
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
        / scale
}

fn check(name: &str, extra: &[&str]) {
    let r = reference(name);
    let urdf = reference_dir()
        .join(r["urdf"].as_str().unwrap())
        .display()
        .to_string();
    let cases = r["cases"].as_array().unwrap();
    // Inverse then forward case per reference case, one batch.
    let mut input = String::new();
    for c in cases {
        input.push_str(&format!(
            "{}\n{}\n",
            json!({"q": c["q"], "qd": c["v"], "qdd": c["a"]}),
            json!({"q": c["q"], "qd": c["v"], "tau": c["tau"]})
        ));
    }
    let mut args = vec!["solve", urdf.as_str(), "--derivatives"];
    args.extend(extra);
    let run = fgdyn(&args, &input);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let lines = run.lines();
    assert_eq!(lines.len(), 2 * cases.len());
    let names: Vec<&str> = r["joint_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap())
        .collect();
    for (k, c) in cases.iter().enumerate() {
        for (line, keys) in [
            (&lines[2 * k], ["dtau_dq", "dtau_dv", "dtau_da"]),
            (&lines[2 * k + 1], ["ddq_dq", "ddq_dv", "ddq_dtau"]),
        ] {
            let joints: Vec<&str> = line["joints"]
                .as_array()
                .unwrap()
                .iter()
                .map(|s| s.as_str().unwrap())
                .collect();
            assert_eq!(joints, names, "joint order");
            let d = &line["derivatives"];
            assert_eq!(d.as_object().unwrap().len(), 3, "{d}");
            for (ours, theirs) in ["d_solved_d_q", "d_solved_d_qd", "d_solved_d_known"]
                .iter()
                .zip(keys)
            {
                let (got, expected) = (matrix(&d[*ours]), matrix(&c[theirs]));
                // nv × nv: one row and column per entry of q̇ (the root joint's 6 first).
                let nv = r
                    .get("nv")
                    .map_or(names.len(), |v| v.as_u64().unwrap() as usize);
                assert_eq!((got.len(), expected.len()), (nv, nv));
                assert!(got.iter().all(|row| row.len() == nv));
                let e = rel_err(&got, &expected);
                assert!(
                    e <= 1e-9,
                    "{name} {extra:?} case {k} {ours} vs {theirs}: {e:.2e}"
                );
            }
        }
    }
}

#[test]
fn ur5_against_pinocchio_every_default_ordering() {
    check("ur5_derivatives", &[]);
}

#[test]
fn panda_against_pinocchio_crba_and_colamd() {
    check("panda_derivatives", &["--ordering", "crba"]);
    check("panda_derivatives", &["--ordering", "colamd"]);
}

#[test]
fn solo12_free_flyer_against_pinocchio_default_and_nd() {
    check("solo12_ff_derivatives", &["--floating-base"]);
    check(
        "solo12_ff_derivatives",
        &["--floating-base", "--ordering", "nd"],
    );
}

/// Central differences of the CLI's own lines: `(f(x + h) − f(x − h)) / 2h` of `key`.
fn cd(up: &Value, dn: &Value, key: &str, h: f64) -> Vec<f64> {
    (floats(&up[key]).iter().zip(floats(&dn[key])))
        .map(|(u, d)| (u - d) / (2.0 * h))
        .collect()
}

/// Largest error of a column of `m` against `fd`, relative to max(1, |fd|∞).
fn col_err(m: &Value, c: usize, fd: &[f64]) -> f64 {
    let m = matrix(m);
    let scale = fd.iter().fold(1.0f64, |a, x| a.max(x.abs()));
    (m.iter().zip(fd))
        .map(|(row, f)| (row[c] - f).abs() / scale)
        .fold(0.0, f64::max)
}

/// Rigid contacts on a floating base (Solo-12 on four point feet): forward dynamics with
/// contacts gives the derivative rows and the contact wrenches' rows (6 per contact); the τ
/// columns agree with central differences of the CLI's own lines (h = 1e-4, ≤ 1e-6 relative);
/// inverse dynamics with contacts has them too, the root's rows zero.
#[test]
fn floating_base_with_contacts() {
    let r = reference("solo12_contacts");
    let urdf = reference_dir()
        .join(r["urdf"].as_str().unwrap())
        .display()
        .to_string();
    let feet = json!([
        {"link": "FL_FOOT", "type": "point"}, {"link": "FR_FOOT", "type": "point"},
        {"link": "HL_FOOT", "type": "point"}, {"link": "HR_FOOT", "type": "point"}
    ]);
    let c = &r["cases"][0];
    let mut tau = vec![0.0; 6];
    tau.extend(floats(&c["forward"]["tau"]));
    let h = 1e-4;
    let mut input = String::new();
    let line = |tau: &[f64]| json!({"q": c["q"], "qd": c["v"], "tau": tau, "contacts": feet});
    input.push_str(&format!("{}\n", line(&tau)));
    for col in [6, 11, 17] {
        for s in [h, -h] {
            let mut t = tau.clone();
            t[col] += s;
            input.push_str(&format!("{}\n", line(&t)));
        }
    }
    input.push_str(&format!(
        "{}\n",
        json!({"q": c["q"], "qd": c["v"], "qdd": c["inverse"]["a"], "contacts": feet})
    ));
    let run = fgdyn(
        &["solve", &urdf, "--floating-base", "--derivatives"],
        &input,
    );
    assert_eq!(run.code, 0, "{}", run.stderr);
    let lines = run.lines();
    let d = &lines[0]["derivatives"];
    assert_eq!(matrix(&d["d_solved_d_q"]).len(), 18);
    assert_eq!(matrix(&d["d_loop_wrench_d_q"]).len(), 24);
    assert!(
        d.get("independent").is_none(),
        "contacts leave every q independent"
    );
    for (k, col) in [6, 11, 17].into_iter().enumerate() {
        let (up, dn) = (&lines[1 + 2 * k], &lines[2 + 2 * k]);
        let e = col_err(&d["d_solved_d_known"], col, &cd(up, dn, "qdd", h));
        assert!(e < 1e-6, "d qdd / d tau[{col}]: {e:e}");
    }
    let inv = &lines[7]["derivatives"];
    let dq = matrix(&inv["d_solved_d_q"]);
    assert!(dq[..6].iter().flatten().all(|x| *x == 0.0), "root rows");
    assert!(dq[6..].iter().flatten().any(|x| *x != 0.0));
    assert_eq!(matrix(&inv["d_loop_wrench_d_known"]).len(), 24);
}

/// The four-bar: derivatives along the independent coordinate (the crank, `"independent":
/// [0]`), the dependent columns zero; against central differences of the CLI's own lines with
/// the dependent q, qd left to the CLI's assembly (h = 1e-5, ≤ 1e-6 relative).
#[test]
fn fourbar_along_the_crank() {
    let sdf = reference_dir()
        .join("models/fourbar.sdf")
        .display()
        .to_string();
    let (q0, qd0, h) = (0.3, 0.7, 1e-5);
    let tau = [0.4, 0.1, -0.2, 0.0];
    let line = |q: f64, qd: f64| json!({"q": [q, null, null], "qd": [qd, null, null], "tau": tau});
    let input = format!(
        "{}\n{}\n{}\n{}\n{}\n",
        line(q0, qd0),
        line(q0 + h, qd0),
        line(q0 - h, qd0),
        line(q0, qd0 + h),
        line(q0, qd0 - h)
    );
    let run = fgdyn(&["solve", &sdf, "--derivatives"], &input);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let lines = run.lines();
    let d = &lines[0]["derivatives"];
    assert_eq!(d["independent"], json!([0]));
    let dq = matrix(&d["d_solved_d_q"]);
    assert_eq!(dq.len(), 3);
    assert!(dq.iter().all(|r| r[1] == 0.0 && r[2] == 0.0));
    // The tree joints' q̈ (the first 3 entries of "qdd": tree joints, then the loop joint).
    let tree = |v: Vec<f64>| v[..3].to_vec();
    let e = col_err(
        &d["d_solved_d_q"],
        0,
        &tree(cd(&lines[1], &lines[2], "qdd", h)),
    );
    assert!(e < 1e-6, "d qdd / d q_crank: {e:e}");
    let e = col_err(
        &d["d_solved_d_qd"],
        0,
        &tree(cd(&lines[3], &lines[4], "qdd", h)),
    );
    assert!(e < 1e-6, "d qdd / d qd_crank: {e:e}");
    assert_eq!(matrix(&d["d_loop_wrench_d_q"]).len(), 6);
}

/// `fgdyn bench --derivatives` on a model with loops (forward dynamics of the four-bar) and
/// with rigid contacts (Solo-12 on its feet, forward and inverse).
#[test]
fn bench_with_derivatives_of_loops_and_contacts() {
    let sdf = reference_dir()
        .join("models/fourbar.sdf")
        .display()
        .to_string();
    let v = json_ok(&[
        "bench",
        &sdf,
        "--problem",
        "forward",
        "--derivatives",
        "--orderings",
        "colamd",
        "--reps",
        "3",
        "--json",
    ]);
    assert_eq!(v["derivatives"], json!(true));
    assert!(v["rows"][0]["median_ns"].as_f64().unwrap() > 0.0);
    for problem in ["forward", "inverse"] {
        let v = bench_solo12_feet("derivs", problem, &["--derivatives"]);
        assert_eq!(v["derivatives"], json!(true), "{problem}");
        assert_eq!(v["contacts"], json!(true), "{problem}");
        for r in v["rows"].as_array().unwrap() {
            assert!(r["median_ns"].as_f64().unwrap() > 0.0, "{problem}: {r}");
        }
    }
}

#[test]
fn hybrid_line_and_no_key_without_the_flag() {
    let urdf = model("rrr.urdf");
    let case = r#"{"q": [0.1, 0.2, 0.3], "qd": [0.3, -0.1, 0.2], "qdd": [0.5, null, null], "tau": [null, 1.0, -0.5]}"#;
    let plain = fgdyn(&["solve", &urdf], case);
    assert_eq!(plain.code, 0, "{}", plain.stderr);
    assert!(plain.lines()[0].get("derivatives").is_none());
    let with = fgdyn(&["solve", &urdf, "--derivatives"], case);
    assert_eq!(with.code, 0, "{}", with.stderr);
    let line = &with.lines()[0];
    // Same values (to rounding: the derivative solve runs the general executor), one more key.
    assert_eq!(line["joints"], plain.lines()[0]["joints"]);
    for key in ["q", "qd", "qdd", "tau"] {
        assert_close(
            key,
            &floats(&line[key]),
            &floats(&plain.lines()[0][key]),
            1e-12,
        );
    }
    let d = &line["derivatives"];
    // Row 0 is τ_0 (q̈ known), its derivative w.r.t. the known q̈_0 is positive (inertia);
    // rows 1, 2 are q̈ w.r.t. the known τ: the block M_UU⁻¹ is symmetric positive definite.
    let known = matrix(&d["d_solved_d_known"]);
    assert!(known[0][0] > 0.0);
    assert!((known[1][2] - known[2][1]).abs() < 1e-9 * known[1][1].abs());
    assert!(known[1][1] > 0.0 && known[2][2] > 0.0);
}

#[test]
fn errors_before_any_case() {
    let urdf = model("rrr.urdf");
    let run = fgdyn(
        &["solve", &urdf, "--derivatives", "--method", "classic"],
        "",
    );
    assert_eq!(run.code, 1);
    assert!(run.stderr.contains("--derivatives"), "{}", run.stderr);
}

#[test]
fn bench_with_derivatives() {
    let urdf = model("rrr.urdf");
    let v = json_ok(&[
        "bench",
        &urdf,
        "--problem",
        "forward",
        "--derivatives",
        "--orderings",
        "aba,crba",
        "--reps",
        "50",
        "--json",
    ]);
    assert_eq!(v["derivatives"], json!(true));
    assert_eq!(v["problem"], json!("forward"));
    let rows = v["rows"].as_array().unwrap();
    let orderings: Vec<&str> = rows
        .iter()
        .map(|r| r["ordering"].as_str().unwrap())
        .collect();
    assert_eq!(orderings, ["aba", "crba"]);
    for r in rows {
        assert_eq!(r["method"], json!("graph"));
        let (min, med, max) = (
            r["min_ns"].as_f64().unwrap(),
            r["median_ns"].as_f64().unwrap(),
            r["max_ns"].as_f64().unwrap(),
        );
        assert!(min <= med && med <= max && min > 0.0);
        assert!(r["flops"].as_u64().unwrap() > 0);
    }
}

/// `--derivatives --threads 2`: the graph row, then one `graph-batch-derivatives` row per
/// thread count (`derivatives_batch_into`), per state, with the derivative plan's flops.
#[test]
fn bench_with_derivative_batches() {
    let urdf = model("rrr.urdf");
    let v = json_ok(&[
        "bench",
        &urdf,
        "--problem",
        "inverse",
        "--derivatives",
        "--orderings",
        "rnea",
        "--threads",
        "2",
        "--reps",
        "20",
        "--json",
    ]);
    let rows = v["rows"].as_array().unwrap();
    let methods: Vec<(&str, Option<u64>)> = rows
        .iter()
        .map(|r| (r["method"].as_str().unwrap(), r["threads"].as_u64()))
        .collect();
    assert_eq!(
        methods,
        [
            ("graph", None),
            ("graph-batch-derivatives", Some(1)),
            ("graph-batch-derivatives", Some(2))
        ]
    );
    for r in rows {
        assert_eq!(r["ordering"], json!("rnea"));
        assert_eq!(r["flops"], rows[0]["flops"]);
        assert!(r["median_ns"].as_f64().unwrap() > 0.0);
    }
}

#[test]
fn bench_floating_base_with_derivatives() {
    let urdf = reference_dir()
        .join("models/solo12.urdf")
        .display()
        .to_string();
    for problem in ["inverse", "forward"] {
        let v = bench_floating_json(&urdf, problem, &["--derivatives"]);
        assert_eq!(v["derivatives"], json!(true));
        assert_eq!(v["floating_base"], json!(true));
        let rows = v["rows"].as_array().unwrap();
        let orderings: Vec<&str> = rows
            .iter()
            .map(|r| r["ordering"].as_str().unwrap())
            .collect();
        assert_eq!(orderings, ["rnea", "aba", "nd"], "{problem}");
        for r in rows {
            assert_eq!(r["method"], json!("graph"));
            assert!(r["median_ns"].as_f64().unwrap() > 0.0);
            assert!(r["flops"].as_u64().unwrap() > 0);
        }
    }
}

/// Redundant actuation with surplus given accelerations through `fgdyn solve --derivatives`:
/// the fourbar's inverse dynamics with `qdd` given for `jA`, `jB`, `jD` (`tau` 0 for the loop
/// joint `jC`), the minimum-norm torques. The consistent `qdd` of every state come from a
/// hybrid run (`qdd` for `jA` only, the rest re-closed by the CLI); the crank's q, qd and known
/// columns against central differences of the CLI's own lines (h = 1e-5, ≤ 1e-6 relative), the
/// surplus joints' known columns zero.
#[test]
fn fourbar_redundant_inverse() {
    let sdf = reference_dir()
        .join("models/fourbar.sdf")
        .display()
        .to_string();
    let (q0, qd0, a0, h) = (0.3, 0.7, 0.4, 1e-5);
    let states = [
        (q0, qd0, a0),
        (q0 + h, qd0, a0),
        (q0 - h, qd0, a0),
        (q0, qd0 + h, a0),
        (q0, qd0 - h, a0),
        (q0, qd0, a0 + h),
        (q0, qd0, a0 - h),
    ];
    let hybrid: String = (states.iter())
        .map(|(q, qd, a)| {
            let line = json!({"q": [q, null, null], "qd": [qd, null, null],
                              "qdd": [a, null, null, null], "tau": [null, 0, 0, 0]});
            format!("{line}\n")
        })
        .collect();
    let run = fgdyn(&["solve", &sdf], &hybrid);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let redundant: String = (run.lines().iter())
        .map(|l| {
            let a = floats(&l["qdd"]);
            let line = json!({"q": l["q"], "qd": l["qd"], "qdd": [a[0], a[1], a[2], null],
                              "tau": [null, null, null, 0]});
            format!("{line}\n")
        })
        .collect();
    let run = fgdyn(&["solve", &sdf, "--derivatives"], &redundant);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let lines = run.lines();
    let d = &lines[0]["derivatives"];
    assert_eq!(d["independent"], json!([0]));
    let known = matrix(&d["d_solved_d_known"]);
    assert!(
        known.iter().all(|r| r[1] == 0.0 && r[2] == 0.0),
        "{known:?}"
    );
    let tree = |v: Vec<f64>| v[..3].to_vec();
    for (key, up, what) in [
        ("d_solved_d_q", 1, "d tau / d q_crank"),
        ("d_solved_d_qd", 3, "d tau / d qd_crank"),
        ("d_solved_d_known", 5, "d tau / d qdd_crank"),
    ] {
        let fd = tree(cd(&lines[up], &lines[up + 1], "tau", h));
        let e = col_err(&d[key], 0, &fd);
        eprintln!("fourbar redundant {what}: {e:.1e}");
        assert!(e < 1e-6, "{what}: {e:e}");
    }
}
