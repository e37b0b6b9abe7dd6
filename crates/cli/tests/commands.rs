//! `info`, the human commands, `demo`, and external wrenches through `solve`.

mod common;
use common::*;
use serde_json::Value;

#[test]
fn info_json_structure() {
    let run = ok(&["info", &model("planar_rr.urdf"), "--json"]);
    let info: Value = serde_json::from_str(&run.stdout).unwrap();
    assert_eq!(info["robot"], "planar_rr");
    assert_eq!(info["dof"], 2);
    assert_eq!(info["root_link"], "base_link");
    assert!((info["total_mass"].as_f64().unwrap() - 2.0).abs() < 1e-12);
    let j = &info["joints"][1];
    assert_eq!(j["index"], 1);
    assert_eq!(j["name"], "joint2");
    assert_eq!(j["type"], "revolute");
    assert_eq!(floats(&j["axis"]), vec![0.0, 1.0, 0.0]);
    assert_eq!(j["parent_link"], "link1");
    assert_eq!(j["child_link"], "link2");
    assert_eq!(j["parent_joint"], "joint1");
    let lower = j["limits"]["lower"].as_f64().unwrap();
    assert!((lower + std::f64::consts::PI).abs() < 1e-11, "{lower}");
    assert_eq!(j["limits"]["effort"], 100.0);
    let b = &info["bodies"][1];
    assert_eq!(b["name"], "link2");
    assert_eq!(b["joint"], "joint2");
    assert_eq!(b["mass"], 1.0);
    assert_eq!(b["links"], serde_json::json!(["link2", "tool0"]));
    assert_eq!(b["merged_links"], serde_json::json!(["tool0"]));
    let link = |name: &str| {
        (info["links"].as_array().unwrap().iter())
            .find(|l| l["name"] == name)
            .unwrap()
    };
    let tool = link("tool0");
    assert_eq!(tool["body"], "link2");
    assert_eq!(tool["body_index"], 1);
    let base = link("base_link");
    assert!(base["body"].is_null());
    assert_eq!(info["fixed_joints"][0]["name"], "tool_joint");
    assert_eq!(info["fixed_joints"][0]["merged_into"], "link2");
}

#[test]
fn info_table() {
    let run = ok(&["info", &model("puma560.urdf")]);
    for needle in [
        "6 DoF",
        "total mass",
        "joint6",
        "revolute",
        "tool0",
        "merged into",
        "lower",
    ] {
        assert!(
            run.stdout.contains(needle),
            "{needle} missing:\n{}",
            run.stdout
        );
    }
}

fn json_of(run: &Run) -> Value {
    assert_eq!(run.code, 0, "{}", run.stderr);
    serde_json::from_str(run.stdout.trim()).unwrap()
}

#[test]
fn human_commands_on_rrr() {
    let urdf = model("rrr.urdf");
    let (q, qd, qdd) = ("-0.1,0.2,-0.3", "0.5,-0.4,0.3", "1,-2,0.5");
    // inverse, comma lists (leading minus accepted).
    let inv = json_of(&fgdyn(
        &[
            "inverse", &urdf, "--q", q, "--qd", qd, "--qdd", qdd, "--json",
        ],
        "",
    ));
    assert_eq!(inv["joints"], serde_json::json!(["j1", "j2", "j3"]));
    let tau = floats(&inv["tau"]);
    // forward with name=value pairs gives qdd back.
    let named: Vec<String> = ["j1", "j2", "j3"]
        .iter()
        .zip(&tau)
        .map(|(n, t)| format!("{n}={t}"))
        .collect();
    let fwd = json_of(&fgdyn(
        &[
            "forward",
            &urdf,
            "--q",
            q,
            "--qd",
            "j3=0.3,j1=0.5,j2=-0.4",
            "--tau",
            &named.join(","),
            "--json",
            "--method",
            "classic",
        ],
        "",
    ));
    assert_close(
        "forward(inverse)",
        &floats(&fwd["qdd"]),
        &[1.0, -2.0, 0.5],
        1e-10,
    );
    // hybrid: qdd of j1, j3 and tau of j2 known.
    let hybrid = |tau_j2: &str, extra: &[&str]| {
        let mut args = vec!["hybrid", urdf.as_str(), "--q", q, "--qd", qd];
        args.extend(["--qdd", "j1=1,j3=0.5", "--tau", tau_j2]);
        args.extend(extra);
        fgdyn(&args, "")
    };
    let hyb = json_of(&hybrid(&format!("j2={}", tau[1]), &["--json"]));
    assert_close("hybrid qdd", &floats(&hyb["qdd"]), &[1.0, -2.0, 0.5], 1e-10);
    assert_close("hybrid tau", &floats(&hyb["tau"]), &tau, 1e-10);
    // the tables.
    for (cmd, extra) in [("inverse", ["--qdd", qdd]), ("forward", ["--tau", "0,0,0"])] {
        let run = fgdyn(&[cmd, &urdf, "--q", q, "--qd", qd, extra[0], extra[1]], "");
        assert_eq!(run.code, 0, "{}", run.stderr);
        assert!(
            run.stdout
                .starts_with(&format!("{cmd} dynamics of \"rrr\"")),
            "{}",
            run.stdout
        );
        for needle in ["joint", "qdd", "tau", "j1", "j3", "* = solved"] {
            assert!(run.stdout.contains(needle), "{needle}:\n{}", run.stdout);
        }
    }
    let run = hybrid("j2=0", &["--gravity", "0,0,0"]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert!(
        run.stdout.contains("hybrid dynamics") && run.stdout.contains("gravity (0, 0, 0)"),
        "{}",
        run.stdout
    );
}

#[test]
fn human_command_errors() {
    let urdf = model("rrr.urdf");
    let cases: [(&[&str], &str); 7] = [
        (
            &["hybrid", "--qdd", "j1=1,j2=1,j3=1", "--tau", "j1=0"],
            "joint 0 (\"j1\"): both qdd and tau",
        ),
        (
            &["hybrid", "--qdd", "j1=1", "--tau", "j2=0"],
            "joint 2 (\"j3\"): neither qdd nor tau",
        ),
        (&["inverse"], "inverse needs --qdd"),
        (
            &["inverse", "--qdd", "j1=1,j2=2"],
            "--qdd: no value for joint 2 (\"j3\")",
        ),
        (
            &["forward", "--tau", "1,2"],
            "--tau has 2 values but the robot has 3 joints",
        ),
        (
            &["inverse", "--qdd", "1,2,x"],
            "--qdd[2] (\"j3\") is not a number: \"x\"",
        ),
        (
            &["inverse", "--qdd", "elbow=1,j2=1,j3=1"],
            "no joint named \"elbow\"",
        ),
    ];
    for (extra, needle) in cases {
        let mut args = vec![extra[0], urdf.as_str(), "--q", "0,0,0", "--qd", "0,0,0"];
        args.extend(&extra[1..]);
        let run = fgdyn(&args, "");
        assert_eq!(run.code, 1, "{args:?}");
        assert!(
            run.stderr.contains(needle),
            "{args:?}: {:?} lacks {needle:?}",
            run.stderr
        );
    }
    let run = fgdyn(
        &[
            "inverse", &urdf, "--q", "0,0,0", "--qd", "0,0,0", "--qdd", "0,0,0", "--method",
            "magic",
        ],
        "",
    );
    assert_eq!(run.code, 2, "usage error");
    assert!(run.stderr.contains("magic"));
}

#[test]
fn demo_runs() {
    let run = ok(&["demo"]);
    for needle in [
        "inverse dynamics",
        "forward dynamics",
        "hybrid dynamics",
        "max |forward(inverse(qdd)) - qdd|",
        "ok",
        // The bundled model, relative to the repository (no path of the build machine).
        "PUMA 560 (models/puma560.urdf)",
    ] {
        assert!(run.stdout.contains(needle), "{needle}:\n{}", run.stdout);
    }
    let run = fgdyn(&["demo", "--models", "/nonexistent"], "");
    assert_eq!(run.code, 1);
    assert!(
        run.stderr.contains("/nonexistent/puma560.urdf"),
        "{}",
        run.stderr
    );
}

// ---------------------------------------------------------------------------------------------
// External wrenches on planar_rr (joints about +y, links along +x; R_y(a) = [[c,0,s],[0,1,0],[-s,0,c]]).

const Q: [f64; 2] = [0.3, -0.7];

fn rot_y(a: f64, v: [f64; 3]) -> [f64; 3] {
    let (s, c) = a.sin_cos();
    [c * v[0] + s * v[2], v[1], -s * v[0] + c * v[2]]
}

fn rot_y_t(a: f64, v: [f64; 3]) -> [f64; 3] {
    rot_y(-a, v)
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn wrench_case(wrenches: &str, known: &str) -> String {
    format!(
        r#"{{"q": [{}, {}], "qd": [0.2, 0.1], {known}, "external_wrenches": [{wrenches}]}}"#,
        Q[0], Q[1]
    )
}

fn w6(m: [f64; 3], f: [f64; 3]) -> String {
    format!(
        "[{}, {}, {}, {}, {}, {}]",
        m[0], m[1], m[2], f[0], f[1], f[2]
    )
}

fn solve_taus(cases: &[String]) -> Vec<Vec<f64>> {
    let run = fgdyn(
        &["solve", &model("planar_rr.urdf")],
        &(cases.join("\n") + "\n"),
    );
    assert_eq!(run.code, 0, "{}\n{}", run.stderr, run.stdout);
    run.lines().iter().map(|l| floats(&l["tau"])).collect()
}

#[test]
fn world_wrench_equals_link_wrench_transformed_by_hand() {
    let acc = r#""qdd": [0.5, -0.4]"#;
    let (m_l, f_l) = ([0.1, 0.2, 0.3], [1.0, -2.0, 0.5]);
    // link2: origin R_y(q1)·(1,0,0), axes R_y(q1+q2).
    let a = Q[0] + Q[1];
    let p = rot_y(Q[0], [1.0, 0.0, 0.0]);
    let f_w = rot_y(a, f_l);
    let m_w = add(rot_y(a, m_l), cross(p, f_w));
    let link = format!(
        r#"{{"link": "link2", "wrench": {}, "frame": "link"}}"#,
        w6(m_l, f_l)
    );
    let link_default = format!(r#"{{"link": "link2", "wrench": {}}}"#, w6(m_l, f_l));
    let world = format!(
        r#"{{"link": "link2", "wrench": {}, "frame": "world"}}"#,
        w6(m_w, f_w)
    );
    let taus = solve_taus(&[
        wrench_case(&link, acc),
        wrench_case(&link_default, acc),
        wrench_case(&world, acc),
        wrench_case("", acc),
    ]);
    assert_close("world vs link", &taus[2], &taus[0], 1e-12);
    assert_eq!(taus[1], taus[0], "frame defaults to link");
    assert!((taus[0][0] - taus[3][0]).abs() > 0.1, "the wrench matters");
    // Forward dynamics with the same wrench gives qdd back.
    let known = format!(r#""tau": [{}, {}]"#, taus[2][0], taus[2][1]);
    let run = fgdyn(
        &["solve", &model("planar_rr.urdf")],
        &(wrench_case(&world, &known) + "\n"),
    );
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert_close(
        "forward with wrench",
        &floats(&run.lines()[0]["qdd"]),
        &[0.5, -0.4],
        1e-10,
    );
}

#[test]
fn force_on_merged_tool_frame() {
    let acc = r#""qdd": [0.5, -0.4]"#;
    // tool0 sits 1 m along link2's x axis, merged into body link2.
    let f_w = [1.0, 0.0, 2.0];
    let p2 = rot_y(Q[0], [1.0, 0.0, 0.0]);
    let tip = add(p2, rot_y(Q[0] + Q[1], [1.0, 0.0, 0.0]));
    let f_tool = rot_y_t(Q[0] + Q[1], f_w);
    let on_tool = format!(r#"{{"link": "tool0", "wrench": {}}}"#, w6([0.0; 3], f_tool));
    let on_tool_world = format!(
        r#"{{"link": "tool0", "wrench": {}, "frame": "world"}}"#,
        w6(cross(tip, f_w), f_w)
    );
    // The same force moved to link2's origin, in link2's axes.
    let on_link2 = format!(
        r#"{{"link": "link2", "wrench": {}}}"#,
        w6(cross([1.0, 0.0, 0.0], f_tool), f_tool)
    );
    // Split in two halves: wrenches on one body add up.
    let half = w6(
        [0.0; 3],
        [f_tool[0] / 2.0, f_tool[1] / 2.0, f_tool[2] / 2.0],
    );
    let halves =
        format!(r#"{{"link": "tool0", "wrench": {half}}}, {{"link": "tool0", "wrench": {half}}}"#);
    // On the base link (fixed to the world): no effect.
    let on_base = r#"{"link": "base_link", "wrench": [1, 2, 3, 4, 5, 6]}"#;
    let taus = solve_taus(&[
        wrench_case(&on_tool, acc),
        wrench_case(&on_tool_world, acc),
        wrench_case(&on_link2, acc),
        wrench_case(&halves, acc),
        wrench_case("", acc),
        wrench_case(on_base, acc),
    ]);
    // τ = M q̈ + h − Jᵀ f: joint i loses ((tip − p_i) × f)·y.
    let expected = [
        taus[4][0] - cross(tip, f_w)[1],
        taus[4][1] - cross(sub(tip, p2), f_w)[1],
    ];
    for (k, what) in [
        "tool0 link frame",
        "tool0 world frame",
        "link2 moved",
        "two halves",
    ]
    .iter()
    .enumerate()
    {
        assert_close(what, &taus[k], &expected, 1e-12);
    }
    assert_eq!(taus[5], taus[4], "a wrench on the fixed base does nothing");
}
