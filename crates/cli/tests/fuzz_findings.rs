//! Regressions of the fuzz campaign of issue 13, through the `fgdyn` binary.

mod common;
use common::*;

const GOOD: &str = r#"{"q": [0.1, 0.2], "qd": [0.3, -0.1], "qdd": [1.0, 2.0]}"#;

#[test]
fn deeply_nested_xml_is_a_model_error_for_every_command() {
    // 12.4k levels aborted the process (exit 134, stack overflow in the XML parser).
    let depth = 50_000;
    let text = format!(
        "<robot name=\"t\"><link name=\"a\"/>{}{}</robot>",
        "<x>".repeat(depth),
        "</x>".repeat(depth)
    );
    let file = temp_file("deep.urdf", &text);
    for args in [
        vec!["info", file.as_str()],
        vec!["solve", file.as_str()],
        [
            &["inverse", file.as_str()][..],
            &["--q", "0", "--qd", "0", "--qdd", "0"],
        ]
        .concat(),
        vec!["explain", file.as_str(), "--output", "/dev/null"],
    ] {
        let run = fgdyn(&args, "");
        assert_eq!(run.code, 1, "{args:?}: {}", run.stderr);
        assert!(
            run.stderr
                .contains("malformed XML: elements are nested more than 1000 levels"),
            "{args:?}: {}",
            run.stderr
        );
    }
}

#[test]
fn byte_order_mark_before_the_first_case() {
    let run = fgdyn(
        &["solve", &model("planar_rr.urdf")],
        &format!("\u{feff}{GOOD}\n{GOOD}\n"),
    );
    assert_eq!(run.code, 0, "{}", run.stderr);
    let lines = run.lines();
    assert_eq!(lines.len(), 2);
    assert_eq!(lines[0], lines[1]);
    // Only the first line may start with one.
    let run = fgdyn(
        &["solve", &model("planar_rr.urdf")],
        &format!("{GOOD}\n\u{feff}{GOOD}\n"),
    );
    assert_eq!(run.code, 2, "{}", run.stderr);
    assert!(run.lines()[1]["error"]
        .as_str()
        .unwrap()
        .starts_with("line 2: not valid JSON"));
}

#[test]
fn fields_given_twice_in_a_case_are_refused() {
    let twice = r#"{"q": [0.1, 0.2], "qd": [0.3, -0.1], "qdd": [1.0, 2.0], "qdd": [1.0, null], "tau": [null, 0.5]}"#;
    for method in ["graph", "classic"] {
        let run = fgdyn(
            &["solve", &model("planar_rr.urdf"), "--method", method],
            &format!("{GOOD}\n{twice}\n"),
        );
        assert_eq!(run.code, 2, "{}", run.stderr);
        let msg = run.lines()[1]["error"].as_str().unwrap().to_string();
        assert!(
            msg.starts_with("line 2: field \"qdd\" is given twice at line 1 column"),
            "{msg}"
        );
    }
}

#[test]
fn huge_inputs_give_short_messages() {
    let key = "k".repeat(10 << 20);
    let run = fgdyn(
        &["solve", &model("planar_rr.urdf")],
        &format!("{{\"q\": [0, 0], \"qd\": [0, 0], \"qdd\": [0, 0], \"{key}\": 1}}\n"),
    );
    assert_eq!(run.code, 2);
    assert!(run.stdout.len() < 500, "{} bytes", run.stdout.len());
    let value = "1".repeat(1 << 20);
    let file = temp_file(
        "huge_attr.urdf",
        &format!("<robot name=\"t\"><link name=\"a\"><inertial><mass value=\"x{value}\"/></inertial></link></robot>"),
    );
    let run = fgdyn(&["info", &file], "");
    assert_eq!(run.code, 1);
    assert!(run.stderr.len() < 1000, "{} bytes", run.stderr.len());
}

#[test]
fn info_refuses_an_overflowing_total_mass() {
    // `info --json` printed "total_mass": null. Masses beyond 1e100 kg are now refused at load
    // (`fgdyn_model::MAX_MAGNITUDE`), so no sum of them overflows.
    let file = temp_file(
        "heavy.urdf",
        r#"<robot name="heavy"><link name="a"><inertial><mass value="1e308"/></inertial></link>
           <link name="b"><inertial><mass value="1e308"/></inertial></link>
           <joint name="j" type="continuous"><parent link="a"/><child link="b"/></joint></robot>"#,
    );
    let run = fgdyn(&["info", &file, "--json"], "");
    assert_eq!(run.code, 1, "{}", run.stdout);
    for needle in ["link \"a\" <inertial>", "the mass 1e308", "beyond 1e100"] {
        assert!(run.stderr.contains(needle), "{needle}: {}", run.stderr);
    }
}

#[test]
fn many_cases_stream() {
    // 10^5 lines stream in constant memory (checked by hand with /usr/bin/time: the resident
    // set does not grow with the count); here a modest count, every line answered in order.
    let n = 20_000;
    let cases: String = (0..n)
        .map(|k| {
            format!(
                "{{\"q\": [{}, 0.2], \"qd\": [0, 0], \"qdd\": [1, 2]}}\n",
                k as f64 * 1e-4
            )
        })
        .collect();
    let run = fgdyn(&["solve", &model("planar_rr.urdf")], &cases);
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert_eq!(run.stdout.lines().count(), n);
}
