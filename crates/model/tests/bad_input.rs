//! Bad URDF input: every kind gets a clear error naming the file, the element and the problem
//! (never a panic); and real-world oddities that must stay accepted.
//!
//! Longer than our ~800-line rule on purpose: a catalogue of one short test per bad input, read
//! as a list (each independent; splitting it would only scatter the catalogue).
#![allow(non_snake_case)]

use approx::assert_relative_eq;
use fgdyn_model::{JointKind, Robot};
use std::path::PathBuf;

const FILE: &str = "bad.urdf";
const LIMIT: &str = r#"<limit lower="-1" upper="1" effort="10" velocity="2"/>"#;

/// A `<robot name="t">` around `body`.
fn urdf(body: &str) -> String {
    format!("<robot name=\"t\">\n{body}\n</robot>\n")
}

/// A revolute joint `name` from `parent` to `child` about z.
fn revolute(name: &str, parent: &str, child: &str) -> String {
    format!(
        r#"<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>
             <axis xyz="0 0 1"/>{LIMIT}</joint>"#
    )
}

/// The Display text of the error `text` must give.
fn error_of(text: &str) -> String {
    match Robot::from_urdf_str(text, FILE) {
        Ok(_) => panic!("bad input was accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

/// `message` contains every one of `parts`.
fn assert_mentions(message: &str, parts: &[&str]) {
    for p in parts {
        assert!(
            message.contains(p),
            "error message\n  {message}\nshould mention\n  {p}"
        );
    }
}

fn load(text: &str) -> Robot {
    Robot::from_urdf_str(text, FILE).unwrap_or_else(|e| panic!("rejected good input: {e}"))
}

fn reference_models() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/reference/models")
}

// ---------------------------------------------------------------- files and XML

#[test]
fn malformed_xml() {
    let m = error_of("<robot name=\"t\">\n  <link name=\"a\">\n</robot>\n");
    assert_mentions(&m, &["bad.urdf", "malformed XML", "link", "3:"]);
}

#[test]
fn missing_file() {
    let e = Robot::from_urdf_file("/nonexistent/fgdyn/nope.urdf").unwrap_err();
    let m = e.to_string();
    assert_mentions(
        &m,
        &["/nonexistent/fgdyn/nope.urdf", "cannot read the file"],
    );
}

#[test]
fn root_element_is_not_robot() {
    let m = error_of(r#"<sdf version="1.6"><model name="m"/></sdf>"#);
    assert_mentions(
        &m,
        &["bad.urdf:1:", "<sdf>", "root element", "must be <robot>"],
    );
}

#[test]
fn empty_robot() {
    let m = error_of("\n<robot name=\"empty\"/>");
    assert_mentions(&m, &["bad.urdf:2:", "robot \"empty\"", "has no links"]);
}

#[test]
fn error_names_the_line() {
    let text = urdf(&format!(
        "<link name=\"a\"/>\n<link name=\"b\"/>\n{}",
        revolute("j1", "a", "nope")
    ));
    // <robot> on line 1, links on 2 and 3, the joint on 4.
    assert_mentions(&error_of(&text), &["bad.urdf:4: joint \"j1\""]);
}

// ---------------------------------------------------------------- links and inertials

#[test]
fn negative_mass() {
    let m = error_of(&urdf(
        r#"<link name="l1"><inertial><mass value="-2"/><inertia ixx="1" iyy="1" izz="1"/></inertial></link>"#,
    ));
    assert_mentions(
        &m,
        &["bad.urdf:", "link \"l1\" <inertial>", "negative mass -2"],
    );
}

/// `link` (a link named "l1") moved by a revolute joint from a root link "base".
fn moving(link: &str) -> String {
    urdf(&format!(
        "<link name=\"base\"/>\n{link}\n{}",
        revolute("j1", "base", "l1")
    ))
}

#[test]
fn inertia_not_positive_semi_definite() {
    // Off-diagonal too large: eigenvalues 1 ± 5.
    let m = error_of(&moving(
        r#"<link name="l1"><inertial><mass value="1"/>
             <inertia ixx="1" ixy="5" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>"#,
    ));
    assert_mentions(
        &m,
        &[
            "bad.urdf:",
            "link \"l1\" <inertial>",
            "not positive semi-definite",
            "eigenvalue -4.000000e0",
        ],
    );
    // A negative diagonal entry.
    let m = error_of(&moving(
        r#"<link name="l1"><inertial><mass value="1"/>
             <inertia ixx="-0.1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>"#,
    ));
    assert_mentions(
        &m,
        &["link \"l1\" <inertial>", "not positive semi-definite"],
    );
    // Massless, with a wrong inertia well above the noise: refused as well.
    let m = error_of(&moving(
        r#"<link name="l1"><inertial><mass value="0"/>
             <inertia ixx="0" ixy="0" ixz="1e-3" iyy="0" iyz="0" izz="0"/></inertial></link>"#,
    ));
    assert_mentions(
        &m,
        &["link \"l1\" <inertial>", "not positive semi-definite"],
    );
}

#[test]
fn inertia_tolerance_relative_to_scale_and_mass() {
    let link = |mass: &str, ixx: &str, ixz: &str| {
        format!(
            r#"<link name="l1"><inertial><mass value="{mass}"/>
             <inertia ixx="{ixx}" ixy="0" ixz="{ixz}" iyy="{ixx}" iyz="0" izz="0"/></inertial></link>"#
        )
    };
    // Rounding noise on a zero inertia (iCub, Romeo in example-robot-data: all zeros but
    // an ixz of 2.4e-35): eigenvalues ±2.4e-35, far inside 1e-6 · (mass · 1 m²).
    let robot = load(&moving(&link("0.5", "0", "2.4e-35")));
    assert_eq!(robot.bodies[0].inertia.inertia_com[(0, 2)], 2.4e-35);
    // A thin rod (izz = 0, ixx = iyy = 1e-2) with a rounding ixz of 1e-9: eigenvalue −1e-16,
    // within the tolerance: loads. With 1 g and ixz = 1e-3 (eigenvalue −1e-4, the scale 1e-2,
    // the tolerance 1e-8): refused.
    load(&moving(&link("1", "1e-2", "1e-9")));
    let m = error_of(&moving(&link("1e-3", "1e-2", "1e-3")));
    assert_mentions(&m, &["not positive semi-definite", "tolerance 1.0e-8"]);
}

#[test]
fn inertia_of_links_fixed_to_the_world_is_not_judged() {
    // The root link and links fixed to it enter no equation of the dynamics (TIAGo's
    // antennas, Romeo's root in example-robot-data; Pinocchio loads them).
    let robot = load(&urdf(&format!(
        r#"<link name="base"><inertial><mass value="1"/>
             <inertia ixx="1" ixy="5" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
           <link name="antenna"><inertial><mass value="1e-6"/>
             <inertia ixx="2.4e-8" ixy="6.1e-8" ixz="0" iyy="2.8e-8" iyz="0" izz="3.8e-8"/></inertial></link>
           <joint name="fix" type="fixed"><parent link="base"/><child link="antenna"/></joint>
           <link name="l1"><inertial><mass value="1"/>
             <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
           {}"#,
        revolute("j1", "base", "l1")
    )));
    assert_eq!(robot.dof(), 1);
    assert_relative_eq!(robot.total_mass(), 2.000001);
    // The same antenna on a moving body is refused.
    let m = error_of(&urdf(&format!(
        r#"<link name="base"/>
           <link name="l1"><inertial><mass value="1"/>
             <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
           <link name="antenna"><inertial><mass value="1e-6"/>
             <inertia ixx="2.4e-8" ixy="6.1e-8" ixz="0" iyy="2.8e-8" iyz="0" izz="3.8e-8"/></inertial></link>
           <joint name="fix" type="fixed"><parent link="l1"/><child link="antenna"/></joint>
           {}"#,
        revolute("j1", "base", "l1")
    )));
    assert_mentions(
        &m,
        &["link \"antenna\" <inertial>", "not positive semi-definite"],
    );
}

#[test]
fn huge_inertia_is_still_checked() {
    // Entries beyond 1e100 (`MAX_MAGNITUDE`) are refused before any sum of them can overflow.
    let m = error_of(&moving(
        r#"<link name="l1"><inertial><mass value="1"/>
             <inertia ixx="1e308" ixy="1.7e308" ixz="0" iyy="1e308" iyz="0" izz="1e308"/></inertial></link>"#,
    ));
    assert_mentions(
        &m,
        &[
            "link \"l1\" <inertial>",
            "inertia entry 1.7e308",
            "beyond 1e100",
        ],
    );
    // Large entries within the bound are still judged positive semi-definite or not.
    let m = error_of(&moving(
        r#"<link name="l1"><inertial><mass value="1"/>
             <inertia ixx="1e99" ixy="1.7e99" ixz="0" iyy="1e99" iyz="0" izz="1e99"/></inertial></link>"#,
    ));
    assert_mentions(
        &m,
        &["link \"l1\" <inertial>", "not positive semi-definite"],
    );
    // Huge but positive definite: accepted with its values.
    let robot = load(&moving(
        r#"<link name="l1"><inertial><mass value="1"/>
             <inertia ixx="1e99" ixy="0" ixz="0" iyy="1e99" iyz="0" izz="1e99"/></inertial></link>"#,
    ));
    assert_eq!(robot.bodies[0].inertia.inertia_com[(0, 0)], 1e99);
}

#[test]
fn merged_inertia_overflow() {
    // Each link is finite, their composite body would not be: now refused at the first link
    // (masses and offsets beyond 1e100), before any merge.
    let m = error_of(&urdf(&format!(
        r#"<link name="base"/>
           <link name="a"><inertial><origin xyz="1e300 0 0"/><mass value="1e300"/></inertial></link>
           <link name="b"><inertial><origin xyz="-1e300 0 0"/><mass value="1e300"/></inertial></link>
           {}
           <joint name="f" type="fixed"><parent link="a"/><child link="b"/></joint>"#,
        revolute("j1", "base", "a")
    )));
    assert_mentions(
        &m,
        &[
            "bad.urdf:",
            "link \"",
            "<inertial>",
            "the mass 1e300",
            "beyond 1e100",
        ],
    );
}

#[test]
fn inertial_without_mass() {
    let m = error_of(&urdf(
        r#"<link name="l1"><inertial><inertia ixx="1" iyy="1" izz="1"/></inertial></link>"#,
    ));
    assert_mentions(
        &m,
        &["bad.urdf:", "link \"l1\" <inertial>", "has no <mass>"],
    );
}

#[test]
fn mass_without_value() {
    let m = error_of(&urdf(
        r#"<link name="l1"><inertial><mass/></inertial></link>"#,
    ));
    assert_mentions(
        &m,
        &[
            "link \"l1\" <inertial>",
            "<mass> has no \"value\" attribute",
        ],
    );
}

#[test]
fn duplicate_link_name() {
    let m = error_of(&urdf(
        "<link name=\"base\"/>\n<link name=\"l1\"/>\n<link name=\"l1\"/>",
    ));
    assert_mentions(
        &m,
        &["bad.urdf:4:", "link \"l1\"", "a second link has this name"],
    );
}

#[test]
fn link_without_name() {
    let m = error_of(&urdf("<link/>"));
    assert_mentions(&m, &["bad.urdf:2:", "<link>", "has no \"name\" attribute"]);
}

// ---------------------------------------------------------------- joints

#[test]
fn unknown_joint_type() {
    let m = error_of(&urdf(
        r#"<link name="a"/><link name="b"/>
           <joint name="j1" type="revolut"><parent link="a"/><child link="b"/></joint>"#,
    ));
    assert_mentions(
        &m,
        &[
            "bad.urdf:",
            "joint \"j1\"",
            "unknown joint type \"revolut\"",
        ],
    );
}

#[test]
fn joint_without_type() {
    let m = error_of(&urdf(
        r#"<link name="a"/><link name="b"/>
           <joint name="j1"><parent link="a"/><child link="b"/></joint>"#,
    ));
    assert_mentions(&m, &["joint \"j1\"", "no \"type\" attribute"]);
}

#[test]
fn floating_joint_not_from_the_world_not_supported() {
    // From a "world" link it is the floating base (tests/floating.rs); elsewhere not supported.
    let m = error_of(&urdf(
        r#"<link name="ground"/><link name="base"/>
           <joint name="free" type="floating"><parent link="ground"/><child link="base"/></joint>"#,
    ));
    assert_mentions(
        &m,
        &[
            "bad.urdf:",
            "joint \"free\"",
            "not supported yet",
            "\"floating\"",
        ],
    );
}

#[test]
fn planar_joint_not_supported() {
    let m = error_of(&urdf(
        r#"<link name="world"/><link name="base"/>
           <joint name="slide" type="planar"><parent link="world"/><child link="base"/>
             <axis xyz="0 0 1"/></joint>"#,
    ));
    assert_mentions(
        &m,
        &[
            "bad.urdf:",
            "joint \"slide\"",
            "not supported yet",
            "\"planar\"",
        ],
    );
}

#[test]
fn joint_names_missing_parent_link() {
    let m = error_of(&urdf(&format!(
        "<link name=\"l1\"/>{}",
        revolute("j2", "nope", "l1")
    )));
    assert_mentions(
        &m,
        &[
            "bad.urdf:",
            "joint \"j2\"",
            "parent link \"nope\" does not exist",
        ],
    );
}

#[test]
fn joint_names_missing_child_link() {
    let m = error_of(&urdf(&format!(
        "<link name=\"l1\"/>{}",
        revolute("j2", "l1", "nope")
    )));
    assert_mentions(
        &m,
        &[
            "bad.urdf:",
            "joint \"j2\"",
            "child link \"nope\" does not exist",
        ],
    );
}

#[test]
fn joint_without_child_element() {
    let m = error_of(&urdf(
        r#"<link name="a"/><joint name="j1" type="fixed"><parent link="a"/></joint>"#,
    ));
    assert_mentions(&m, &["joint \"j1\"", "has no <child>"]);
}

#[test]
fn joint_with_same_parent_and_child() {
    let m = error_of(&urdf(&format!(
        "<link name=\"a\"/>{}",
        revolute("j1", "a", "a")
    )));
    assert_mentions(&m, &["joint \"j1\"", "parent and child are the same link"]);
}

#[test]
fn duplicate_joint_name() {
    let m = error_of(&urdf(&format!(
        "<link name=\"a\"/><link name=\"b\"/><link name=\"c\"/>{}\n{}",
        revolute("j1", "a", "b"),
        revolute("j1", "b", "c")
    )));
    assert_mentions(&m, &["joint \"j1\"", "a second joint has this name"]);
}

#[test]
fn revolute_without_limit() {
    let m = error_of(&urdf(
        r#"<link name="a"/><link name="b"/>
           <joint name="j1" type="revolute"><parent link="a"/><child link="b"/>
             <axis xyz="0 0 1"/></joint>"#,
    ));
    assert_mentions(
        &m,
        &[
            "bad.urdf:",
            "joint \"j1\"",
            "revolute joint needs a <limit>",
        ],
    );
}

#[test]
fn prismatic_without_limit() {
    let m = error_of(&urdf(
        r#"<link name="a"/><link name="b"/>
           <joint name="j1" type="prismatic"><parent link="a"/><child link="b"/>
             <axis xyz="0 0 1"/></joint>"#,
    ));
    assert_mentions(&m, &["joint \"j1\"", "prismatic joint needs a <limit>"]);
}

#[test]
fn zero_axis() {
    let m = error_of(&urdf(
        r#"<link name="a"/><link name="b"/>
           <joint name="j1" type="continuous"><parent link="a"/><child link="b"/>
             <axis xyz="0 0 0"/></joint>"#,
    ));
    assert_mentions(&m, &["bad.urdf:", "joint \"j1\"", "<axis", "is zero"]);
}

// ---------------------------------------------------------------- tree structure

#[test]
fn two_roots() {
    let m = error_of(&urdf(&format!(
        "<link name=\"a\"/><link name=\"b\"/><link name=\"c\"/>{}",
        revolute("j1", "a", "b")
    )));
    assert_mentions(
        &m,
        &[
            "bad.urdf:",
            "link \"c\"",
            "two root links",
            "\"a\"",
            "\"c\"",
        ],
    );
}

#[test]
fn link_with_two_parents() {
    let m = error_of(&urdf(&format!(
        "<link name=\"r\"/><link name=\"a\"/><link name=\"b\"/>{}{}{}",
        revolute("j1", "r", "a"),
        revolute("j2", "r", "b"),
        revolute("j3", "a", "b")
    )));
    assert_mentions(
        &m,
        &[
            "bad.urdf:",
            "joint \"j3\"",
            "link \"b\" already has parent joint \"j2\"",
            "two parents",
        ],
    );
}

#[test]
fn cycle_without_root() {
    let m = error_of(&urdf(&format!(
        "<link name=\"a\"/><link name=\"b\"/>{}{}",
        revolute("ja", "a", "b"),
        revolute("jb", "b", "a")
    )));
    assert_mentions(&m, &["bad.urdf:", "robot \"t\"", "no root link", "cycle"]);
}

#[test]
fn cycle_disconnected_from_root() {
    let m = error_of(&urdf(&format!(
        "<link name=\"r\"/><link name=\"a\"/><link name=\"b\"/>{}{}",
        revolute("ja", "a", "b"),
        revolute("jb", "b", "a")
    )));
    assert_mentions(
        &m,
        &[
            "bad.urdf:",
            "link \"a\"",
            "not connected to the root link \"r\"",
            "cycle",
        ],
    );
}

// ---------------------------------------------------------------- numbers

#[test]
fn vector_with_two_numbers() {
    let m = error_of(&urdf(
        r#"<link name="a"/><link name="b"/>
           <joint name="j1" type="fixed"><parent link="a"/><child link="b"/>
             <origin xyz="1 2"/></joint>"#,
    ));
    assert_mentions(
        &m,
        &[
            "bad.urdf:",
            "joint \"j1\"",
            "<origin xyz>",
            "\"1 2\" must hold 3 numbers, it holds 2",
        ],
    );
}

#[test]
fn not_a_number() {
    let m = error_of(&urdf(
        r#"<link name="l1"><inertial><mass value="abc"/></inertial></link>"#,
    ));
    assert_mentions(
        &m,
        &[
            "bad.urdf:",
            "link \"l1\" <inertial>",
            "<mass value>",
            "\"abc\" is not a number",
        ],
    );
    let m = error_of(&urdf(
        r#"<link name="a"/><link name="b"/>
           <joint name="j1" type="fixed"><parent link="a"/><child link="b"/>
             <origin rpy="0 abc 0"/></joint>"#,
    ));
    assert_mentions(
        &m,
        &["joint \"j1\"", "<origin rpy>", "\"abc\" is not a number"],
    );
}

#[test]
fn inf_and_nan_in_origin() {
    for (attr, value, bad) in [
        ("xyz", "0 inf 0", "inf"),
        ("xyz", "NaN 0 0", "NaN"),
        ("rpy", "0 0 -inf", "-inf"),
        ("rpy", "0 nan 0", "nan"),
        ("xyz", "0 0 1e999", "1e999"),
    ] {
        let m = error_of(&urdf(&format!(
            r#"<link name="a"/><link name="b"/>
               <joint name="j1" type="fixed"><parent link="a"/><child link="b"/>
                 <origin {attr}="{value}"/></joint>"#
        )));
        assert_mentions(
            &m,
            &[
                "bad.urdf:",
                "joint \"j1\"",
                &format!("<origin {attr}>"),
                &format!("{bad} is not finite"),
            ],
        );
    }
}

#[test]
fn non_finite_numbers_everywhere() {
    // (body, element named, what is named)
    let joint = |inner: &str| {
        format!(
            r#"<link name="a"/><link name="b"/>
               <joint name="j1" type="revolute"><parent link="a"/><child link="b"/>{inner}</joint>"#
        )
    };
    let cases = [
        (
            r#"<link name="l1"><inertial><mass value="NaN"/></inertial></link>"#.to_string(),
            "link \"l1\" <inertial>",
            "<mass value>",
        ),
        (
            r#"<link name="l1"><inertial><mass value="1"/><inertia ixx="inf"/></inertial></link>"#
                .to_string(),
            "link \"l1\" <inertial>",
            "<inertia ixx>",
        ),
        (
            r#"<link name="l1"><inertial><origin xyz="0 0 NaN"/><mass value="1"/></inertial></link>"#
                .to_string(),
            "link \"l1\" <inertial>",
            "<origin xyz>",
        ),
        (
            joint(&format!(r#"<axis xyz="0 NaN 1"/>{LIMIT}"#)),
            "joint \"j1\"",
            "<axis xyz>",
        ),
        (
            joint(r#"<axis xyz="0 0 1"/><limit lower="-inf" upper="1" effort="1" velocity="1"/>"#),
            "joint \"j1\"",
            "<limit lower>",
        ),
        (
            joint(r#"<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="NaN" velocity="1"/>"#),
            "joint \"j1\"",
            "<limit effort>",
        ),
    ];
    for (body, element, what) in cases {
        let m = error_of(&urdf(&body));
        assert_mentions(&m, &["bad.urdf:", element, what, "is not finite"]);
    }
}

// ---------------------------------------------------------------- accepted

#[test]
fn puma_link1_zero_mass_rotor_inertia_loads() {
    let robot = Robot::from_urdf_file(reference_models().join("puma560_std.urdf")).unwrap();
    let b = &robot.bodies[robot.body_index("link1").unwrap()];
    assert_eq!(b.inertia.mass, 0.0);
    // iyy = 0.35 in the inertial frame (rpy roll = 90°) lies along the link's z, the joint axis.
    let i = b.inertia.inertia_origin();
    assert_relative_eq!(i[(2, 2)], 0.35, epsilon = 1e-9);
    assert_relative_eq!(i.trace(), 0.35, epsilon = 1e-9);

    // The same link written with an identity inertial frame keeps iyy where it is.
    let robot = load(&urdf(&format!(
        r#"<link name="base"/>
           <link name="link1"><inertial><origin xyz="0 0 0.67183"/><mass value="0"/>
             <inertia ixx="0" ixy="0" ixz="0" iyy="0.35" iyz="0" izz="0"/></inertial></link>
           {}"#,
        revolute("joint1", "base", "link1")
    )));
    let b = &robot.bodies[0];
    assert_eq!(b.inertia.mass, 0.0);
    let i = b.inertia.inertia_origin();
    assert_relative_eq!(i[(1, 1)], 0.35, epsilon = 1e-12);
    assert_relative_eq!(i.trace(), 0.35, epsilon = 1e-12);
    assert!(b.inertia.matrix().iter().all(|x| x.is_finite()));
}

#[test]
fn puma_link3_triangle_inequality_violation_loads() {
    // ixx + izz = 0.0785 < iyy = 0.086: not a physical rigid body, but positive definite.
    let robot = Robot::from_urdf_file(reference_models().join("puma560_std.urdf")).unwrap();
    let b = &robot.bodies[robot.body_index("link3").unwrap()];
    assert_relative_eq!(b.inertia.mass, 4.8);
    let robot = load(&urdf(&format!(
        r#"<link name="base"/>
           <link name="link3"><inertial><mass value="4.8"/>
             <inertia ixx="0.066" ixy="0" ixz="0" iyy="0.086" iyz="0" izz="0.0125"/></inertial></link>
           {}"#,
        revolute("joint3", "base", "link3")
    )));
    assert_relative_eq!(robot.bodies[0].inertia.inertia_com[(1, 1)], 0.086);
}

#[test]
fn point_mass_loads() {
    for inertia in [
        r#"<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>"#,
        "", // no <inertia> at all
    ] {
        let robot = load(&urdf(&format!(
            r#"<link name="base"/>
               <link name="bob"><inertial><origin xyz="0.1 0 0"/><mass value="2"/>{inertia}</inertial></link>
               {}"#,
            revolute("j1", "base", "bob")
        )));
        let b = &robot.bodies[0].inertia;
        assert_eq!(b.mass, 2.0);
        assert_relative_eq!(b.com, fgdyn_spatial::Vec3::new(0.1, 0.0, 0.0));
        assert_eq!(b.inertia_com, fgdyn_spatial::Mat3::zeros());
        // About the origin: m·d² about y and z.
        let i = b.inertia_origin();
        assert_relative_eq!(i[(0, 0)], 0.0);
        assert_relative_eq!(i[(1, 1)], 0.02, epsilon = 1e-15);
        assert_relative_eq!(i[(2, 2)], 0.02, epsilon = 1e-15);
    }
}

#[test]
fn package_mesh_paths_are_ignored() {
    let robot = load(&urdf(&format!(
        r#"<link name="base">
             <visual><geometry><mesh filename="package://nowhere/meshes/base.dae" scale="1 1 1"/></geometry>
               <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material></visual>
             <collision><geometry><mesh filename="package://nowhere/meshes/base.stl"/></geometry></collision>
           </link>
           <link name="arm"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1"/></inertial>
             <visual><origin xyz="0 0 0.1"/><geometry><mesh filename="package://nowhere/meshes/arm.stl"/></geometry></visual>
             <collision><geometry><cylinder radius="0.05" length="0.2"/></geometry></collision>
           </link>
           {}
           <transmission name="t1"><type>transmission_interface/SimpleTransmission</type></transmission>
           <gazebo reference="arm"><material>Gazebo/Grey</material></gazebo>"#,
        revolute("j1", "base", "arm")
    )));
    assert_eq!(robot.dof(), 1);
    assert_eq!(robot.links.len(), 2);
}

#[test]
fn non_unit_axis_is_normalised() {
    let robot = load(&urdf(&format!(
        r#"<link name="base"/><link name="a"/><link name="b"/>
           <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
             <axis xyz="0 0 2"/>{LIMIT}</joint>
           <joint name="j2" type="prismatic"><parent link="a"/><child link="b"/>
             <axis xyz="3 0 4"/>{LIMIT}</joint>"#
    )));
    let j1 = &robot.joints[robot.joint_index("j1").unwrap()];
    assert_eq!(j1.kind, JointKind::Revolute);
    assert_relative_eq!(j1.axis, fgdyn_spatial::Vec3::new(0.0, 0.0, 1.0));
    assert_relative_eq!(
        j1.screw_axis,
        fgdyn_spatial::Vec6::new(0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
    );
    let j2 = &robot.joints[robot.joint_index("j2").unwrap()];
    assert_eq!(j2.kind, JointKind::Prismatic);
    assert_relative_eq!(j2.axis, fgdyn_spatial::Vec3::new(0.6, 0.0, 0.8));
    assert_relative_eq!(
        j2.screw_axis,
        fgdyn_spatial::Vec6::new(0.0, 0.0, 0.0, 0.6, 0.0, 0.8)
    );
}

#[test]
fn fixed_joint_merges_inertia_and_keeps_the_link_frame() {
    // arm: 1 kg, CoM (0, 0, 0.5), I_c = diag(0.1, 0.1, 0.01).
    // tool: 3 kg, fixed at (0, 0, 1) rotated 90° about z; its CoM (0.2, 0, 0) in the tool frame
    // is (0, 0.2, 1) in the arm frame, and I_c = diag(0.02, 0.03, 0.04) becomes diag(0.03, 0.02, 0.04).
    let robot = load(&urdf(&format!(
        r#"<link name="base"/>
           <link name="arm"><inertial><origin xyz="0 0 0.5"/><mass value="1"/>
             <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.01"/></inertial></link>
           <link name="tool"><inertial><origin xyz="0.2 0 0"/><mass value="3"/>
             <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.04"/></inertial></link>
           <joint name="shoulder" type="revolute"><parent link="base"/><child link="arm"/>
             <origin xyz="0 0 0.3"/><axis xyz="0 1 0"/>{LIMIT}</joint>
           <joint name="tool_fixed" type="fixed"><parent link="arm"/><child link="tool"/>
             <origin xyz="0 0 1" rpy="0 0 1.5707963267948966"/></joint>"#
    )));
    assert_eq!(robot.dof(), 1);
    assert_eq!(robot.bodies.len(), 1);
    assert_eq!(robot.fixed_joints.len(), 1);
    assert_eq!(robot.fixed_joints[0].name, "tool_fixed");
    let b = &robot.bodies[0];
    assert_eq!(b.name, "arm");
    // mass 1 + 3; CoM (1·(0,0,0.5) + 3·(0,0.2,1)) / 4 = (0, 0.15, 0.875).
    assert_relative_eq!(b.inertia.mass, 4.0);
    assert_relative_eq!(
        b.inertia.com,
        fgdyn_spatial::Vec3::new(0.0, 0.15, 0.875),
        epsilon = 1e-12
    );
    // About the arm origin, parallel axis: Ixx = 0.1 + 1·0.5² + 0.03 + 3·(0.2² + 1²) = 3.5,
    // Iyy = 0.1 + 1·0.5² + 0.02 + 3·1² = 3.37, Izz = 0.01 + 0 + 0.04 + 3·0.2² = 0.17,
    // Iyz = −Σ m y z = −3·0.2·1 = −0.6.
    let i = b.inertia.inertia_origin();
    assert_relative_eq!(i[(0, 0)], 3.5, epsilon = 1e-12);
    assert_relative_eq!(i[(1, 1)], 3.37, epsilon = 1e-12);
    assert_relative_eq!(i[(2, 2)], 0.17, epsilon = 1e-12);
    assert_relative_eq!(i[(1, 2)], -0.6, epsilon = 1e-12);
    assert_relative_eq!(i[(0, 1)], 0.0, epsilon = 1e-12);

    // The tool link stays queryable: on body 0, at (0,0,1) rotated 90° about z.
    let tool = robot.link("tool").unwrap();
    assert_eq!(tool.body, Some(0));
    assert_relative_eq!(tool.mass, 3.0);
    assert_relative_eq!(
        tool.body_T_link.trans,
        fgdyn_spatial::Vec3::new(0.0, 0.0, 1.0),
        epsilon = 1e-12
    );
    // World pose at q = 90° about y: the shoulder at (0,0,0.3), Ry(90°)·(0,0,1) = (1,0,0);
    // rotation Ry(90°)·Rz(90°) maps x→y, y→z, z→x.
    let poses = robot.link_poses(&[std::f64::consts::FRAC_PI_2]).unwrap();
    let (_, world_T_tool) = poses.iter().find(|(n, _)| n == "tool").unwrap();
    assert_relative_eq!(
        world_T_tool.trans,
        fgdyn_spatial::Vec3::new(1.0, 0.0, 0.3),
        epsilon = 1e-12
    );
    let expected = fgdyn_spatial::Mat3::new(0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0);
    assert_relative_eq!(world_T_tool.rot, expected, epsilon = 1e-12);
}

#[test]
fn link_fixed_to_the_world_is_queryable() {
    let robot = load(&urdf(&format!(
        r#"<link name="world"/><link name="pedestal"><inertial><mass value="50"/></inertial></link>
           <link name="arm"/>
           <joint name="bolted" type="fixed"><parent link="world"/><child link="pedestal"/>
             <origin xyz="0 0 0.7"/></joint>
           {}"#,
        revolute("j1", "pedestal", "arm")
    )));
    let pedestal = robot.link("pedestal").unwrap();
    assert_eq!(pedestal.body, None);
    assert_relative_eq!(
        pedestal.body_T_link.trans,
        fgdyn_spatial::Vec3::new(0.0, 0.0, 0.7)
    );
    assert_relative_eq!(robot.total_mass(), 50.0);
    assert_relative_eq!(robot.moving_mass(), 0.0);
    assert_relative_eq!(
        robot.joints[0].parent_T_joint.trans,
        fgdyn_spatial::Vec3::new(0.0, 0.0, 0.7)
    );
}

#[test]
fn joint_order_is_depth_first_by_joint_name() {
    // The tree (joint names in brackets):
    //   base ─[z_shoulder]─ s ─[elbow]─ e
    //        └[a_hip]─ h ─[m_knee]─ k
    //                    ├[b_ankle]─ an
    //                    └[c_fix (fixed)]─ hf ─[d_toe]─ t
    // written in reverse of the expected order.
    let robot = load(&urdf(&format!(
        r#"<link name="t"/><link name="hf"/><link name="an"/><link name="k"/><link name="e"/>
           <link name="s"/><link name="h"/><link name="base"/>
           {}{}{}{}
           <joint name="c_fix" type="fixed"><parent link="h"/><child link="hf"/></joint>
           {}{}"#,
        revolute("z_shoulder", "base", "s"),
        revolute("elbow", "s", "e"),
        revolute("m_knee", "h", "k"),
        revolute("d_toe", "hf", "t"),
        revolute("b_ankle", "h", "an"),
        revolute("a_hip", "base", "h"),
    )));
    assert_eq!(robot.root_link, "base");
    assert_eq!(
        robot.joint_names(),
        ["a_hip", "b_ankle", "d_toe", "m_knee", "z_shoulder", "elbow"]
    );
    let parents: Vec<Option<usize>> = robot.joints.iter().map(|j| j.parent).collect();
    assert_eq!(parents, [None, Some(0), Some(0), Some(0), None, Some(4)]);
    for (j, p) in parents.iter().enumerate() {
        assert!(p.is_none_or(|p| p < j), "parent of {j} comes first");
    }
    assert_eq!(robot.base_children, [0, 4]);
    assert_eq!(robot.bodies[0].children, [1, 2, 3]);
    assert_eq!(robot.bodies[4].children, [5]);
    assert_eq!(robot.link("hf").unwrap().body, Some(0));
    // links and fixed joints stay in file order
    assert_eq!(robot.links[0].name, "t");
    assert_eq!(robot.fixed_joints[0].name, "c_fix");
}

// ---------------------------------------------------------------- fuzz findings (issue 13)

#[test]
fn deeply_nested_xml_is_an_error_not_a_stack_overflow() {
    // 12.4k levels aborted the process (recursive XML parser); any depth is now an error.
    for depth in [fgdyn_model::MAX_XML_DEPTH + 1, 12_400, 200_000] {
        let text = format!(
            "<robot name=\"t\"><link name=\"a\"/>{}{}</robot>",
            "<x>".repeat(depth),
            "</x>".repeat(depth)
        );
        let m = error_of(&text);
        assert_mentions(
            &m,
            &["bad.urdf", "malformed XML", "nested more than 1000 levels"],
        );
        let e = Robot::from_str_any(&text, FILE).unwrap_err().to_string();
        assert_mentions(&e, &["nested more than 1000 levels"]);
        let e = Robot::from_sdf_str(&text, FILE).unwrap_err().to_string();
        assert_mentions(&e, &["nested more than 1000 levels"]);
    }
}

#[test]
fn huge_axis_is_normalised_without_overflow() {
    // |(0, 1e200, 0)| overflows: the axis became 0 0 0 (and tau 0). Now it is the y axis.
    let robot = load(&urdf(
        r#"<link name="base"/><link name="l1"><inertial><mass value="1"/><origin xyz="0.5 0 0"/>
             <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
           <joint name="j1" type="continuous"><parent link="base"/><child link="l1"/>
             <axis xyz="0 1e200 0"/></joint>"#,
    ));
    assert_eq!(robot.joints[0].axis, nalgebra_y());
    // Entries near the overflow limit: scaled first, so no inf/NaN.
    let robot = load(&urdf(
        r#"<link name="base"/><link name="l1"/>
           <joint name="j1" type="continuous"><parent link="base"/><child link="l1"/>
             <axis xyz="1.5e308 0 -1.5e308"/></joint>"#,
    ));
    assert_relative_eq!(robot.joints[0].axis.x, std::f64::consts::FRAC_1_SQRT_2);
    assert_relative_eq!(robot.joints[0].axis.z, -std::f64::consts::FRAC_1_SQRT_2);
    // Below 1e-12 in norm the axis counts as zero, as before.
    for axis in ["0 0 0", "3e-300 0 4e-300"] {
        let m = error_of(&urdf(&format!(
            r#"<link name="base"/><link name="l1"/>
               <joint name="j1" type="continuous"><parent link="base"/><child link="l1"/>
                 <axis xyz="{axis}"/></joint>"#
        )));
        assert_mentions(&m, &["joint \"j1\"", "<axis> is zero"]);
    }
}

fn nalgebra_y() -> fgdyn_spatial::Vec3 {
    fgdyn_spatial::Vec3::y()
}

#[test]
fn total_mass_overflow_is_an_error() {
    // Each mass finite, their sum not: `info --json` printed "total_mass": null. Masses beyond
    // 1e100 kg are now refused one by one, so no sum of them overflows.
    let m = error_of(&urdf(&format!(
        r#"<link name="base"><inertial><mass value="1.5e308"/></inertial></link>
           <link name="l1"><inertial><mass value="1.5e308"/></inertial></link>
           {}"#,
        revolute("j1", "base", "l1")
    )));
    assert_mentions(
        &m,
        &[
            "link \"base\" <inertial>",
            "the mass 1.5e308",
            "beyond 1e100",
        ],
    );
}

#[test]
fn messages_quote_a_bounded_prefix_of_the_input() {
    let huge = "7".repeat(1 << 20);
    let name = "n".repeat(1 << 20);
    for text in [
        urdf(&format!(
            r#"<link name="a"><inertial><mass value="x{huge}"/></inertial></link>"#
        )),
        urdf(&format!(
            r#"<link name="a"/><link name="b"/><joint name="j" type="fixed"><parent link="a"/><child link="b"/><origin xyz="{huge}"/></joint>"#
        )),
        urdf(&format!(
            r#"<link name="a"/><joint name="{name}" type="{name}"/>"#
        )),
        urdf(&format!(r#"<link name="{name}"/><link name="{name}"/>"#)),
    ] {
        let m = error_of(&text);
        assert!(m.len() < 1000, "{} bytes: {:.300}", m.len(), m);
        assert_mentions(&m, &["bad.urdf:", "bytes)"]);
    }
}
