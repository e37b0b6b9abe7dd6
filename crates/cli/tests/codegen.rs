//! `fgdyn codegen` and `fgdyn search` through the binary.

mod common;
use common::*;

#[test]
fn search_finds_table_iii_and_writes_an_ordering_file_codegen_reads() {
    let urdf = model("rrr.urdf");
    let dir = std::env::temp_dir().join(format!("fgdyn-cli-codegen-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let order = dir.join("order.txt");
    let order_s = order.to_str().unwrap();
    let v = json_ok(&[
        "search",
        &urdf,
        "--problem",
        "hybrid",
        "--known-qdd",
        "j1",
        "--json",
        "-o",
        order_s,
    ]);
    // The paper's Table III: minimum degree 1629 flops, a custom order 561.
    assert_eq!(v["named"]["md"], 1629, "{v}");
    assert!(v["flops"].as_u64().unwrap() <= 561, "{v}");
    assert_eq!(v["ordering"].as_array().unwrap().len(), 9);
    for key in ["width", "fill_in"] {
        assert!(v[key].is_u64(), "{key}: {v}");
    }
    let src = dir.join("rrr_hybrid.rs");
    ok(&[
        "codegen",
        &urdf,
        "--problem",
        "hybrid",
        "--known-qdd",
        "j1",
        "--ordering-file",
        order_s,
        "--lang",
        "rust",
        "-o",
        src.to_str().unwrap(),
    ]);
    let text = std::fs::read_to_string(&src).unwrap();
    assert!(text.contains("pub const NV: usize = 3;"), "{text}");
    assert!(text.contains("ordering: custom"), "{text}");
    assert!(
        text.contains(&format!("flops: {} multiply-adds", v["flops"])),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn codegen_writes_c_to_stdout() {
    let args = ["--problem", "forward", "--lang", "c", "-o", "-"];
    let run = fgdyn(
        &[&["codegen", &model("puma560.urdf")][..], &args].concat(),
        "",
    );
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert!(run.stdout.contains("#define FGDYN_NV 6"));
    assert!(run.stdout.contains(
        "int fgdyn_solve(const double *q, const double *qd, const double *known, double *solved)"
    ));
    assert!(run.stdout.contains("ordering: aba"));
}

/// Closed loops: `fgdyn codegen fourbar_tree.urdf --loops fourbar_loop.json` (and the SDF
/// form) gains the `loops` output; the generated C, compiled and run on the states of
/// tests/reference/fourbar.json, gives Pinocchio's forward dynamics (q̈) and the crank's
/// inverse dynamics (the hybrid problem: q̈_jA given, τ = 0 at jB and jD) to 1e-9; inverse
/// dynamics with every joint actuated is generated, its header naming the minimum-norm
/// torques (their values: `crates/codegen/tests/compiled_loops.rs`).
#[test]
fn codegen_loops_gains_the_loop_outputs_and_matches_pinocchio() {
    let dir = fresh_dir("codegen-loops");
    let models = reference_dir().join("models");
    let (tree, loops) = (
        models.join("fourbar_tree.urdf"),
        models.join("fourbar_loop.json"),
    );
    let (tree, loops) = (tree.to_string_lossy(), loops.to_string_lossy());
    let sdf = models.join("fourbar.sdf");
    let sdf = sdf.to_string_lossy();
    let codegen = |problem: &[&str], out: &str| {
        let mut args = vec![
            "codegen", &*tree, "--loops", &*loops, "--lang", "c", "-o", out,
        ];
        args.extend(problem);
        fgdyn(&args, "")
    };
    let (fwd, hyb) = (dir.join("forward.c"), dir.join("hybrid.c"));
    let run = codegen(&["--problem", "forward"], fwd.to_str().unwrap());
    assert_eq!(run.code, 0, "{}", run.stderr);
    let text = std::fs::read_to_string(&fwd).unwrap();
    assert!(text.contains("#define FGDYN_NL 7"), "{text}");
    assert!(text.contains("double *solved, double *loops)"), "{text}");
    assert!(text.contains("closed loops"), "the header names the loops");
    let hybrid = ["--problem", "hybrid", "--known-qdd", "jA"];
    let run = codegen(&hybrid, hyb.to_str().unwrap());
    assert_eq!(run.code, 0, "{}", run.stderr);
    // The SDF form, in Rust.
    let run = fgdyn(
        &[
            "codegen",
            &*sdf,
            "--problem",
            "forward",
            "--lang",
            "rust",
            "-o",
            "-",
        ],
        "",
    );
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert!(
        run.stdout.contains("loops: &mut [f64; NL]"),
        "{}",
        run.stdout
    );
    let run = fgdyn(
        &[
            "codegen",
            &*sdf,
            "--problem",
            "inverse",
            "--lang",
            "c",
            "-o",
            "-",
        ],
        "",
    );
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert!(
        run.stdout
            .contains("redundant actuation: the minimum-norm torques"),
        "{}",
        run.stdout
    );
    // Compile both and run them on the reference's states.
    let main = "#include <stdio.h>
        #define fgdyn_solve forward_solve
#include \"forward.c\"
#undef fgdyn_solve
        #undef FGDYN_NQ
#undef FGDYN_NV
#undef FGDYN_NL
        #define fgdyn_solve hybrid_solve
#include \"hybrid.c\"
#undef fgdyn_solve
        int main(void) {
  double v[9], s[3], l[7];
  int k;
        while (scanf(\"%d\", &k) == 1) {
    for (int i = 0; i < 9; ++i) if (scanf(\"%lf\", &v[i]) != 1) return 3;
        int rc = k == 0 ? forward_solve(v, v + 3, v + 6, s, l) : hybrid_solve(v, v + 3, v + 6, s, l);
        printf(\"%d %.17g %.17g %.17g\\n\", rc, s[0], s[1], s[2]);
  }
  return 0;
}
";
    std::fs::write(dir.join("main.c"), main).unwrap();
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let bin = dir.join("fourbar");
    let out = std::process::Command::new(cc)
        .current_dir(&dir)
        .args(["-std=c99", "-O2", "-o"])
        .arg(&bin)
        .arg("main.c")
        .arg("-lm")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r = reference("fourbar");
    let f = |v: &serde_json::Value| -> Vec<f64> {
        (v.as_array().unwrap().iter())
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let fmt = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:?}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let (mut input, mut want) = (String::new(), Vec::new());
    for case in r["cases"].as_array().unwrap() {
        let (q, v) = (f(&case["q"]), f(&case["v"]));
        input.push_str(&format!(
            "0 {} {} {}\n",
            fmt(&q),
            fmt(&v),
            fmt(&f(&case["forward"]["tau"]))
        ));
        want.push(f(&case["forward"]["a"]));
        let a = f(&case["inverse"]["a"]);
        input.push_str(&format!("1 {} {} {} 0 0\n", fmt(&q), fmt(&v), a[0]));
        want.push(vec![f(&case["inverse"]["tau_actuated"])[0], a[1], a[2]]);
    }
    let input_file = dir.join("input.txt");
    std::fs::write(&input_file, input).unwrap();
    let out = std::process::Command::new(&bin)
        .stdin(std::fs::File::open(&input_file).unwrap())
        .output()
        .unwrap();
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), want.len(), "{text}");
    for (line, want) in lines.iter().zip(&want) {
        let got: Vec<f64> = line
            .split_whitespace()
            .map(|x| x.parse().unwrap())
            .collect();
        assert_eq!(got[0], 0.0, "{line}");
        assert_close("fourbar (generated C vs Pinocchio)", &got[1..], want, 1e-9);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `fgdyn --floating-base codegen solo12.urdf --problem P --lang L EXTRA.. -o -`.
fn solo_codegen(problem: &str, lang: &str, extra: &[&str]) -> Run {
    let solo = reference_dir().join("models/solo12.urdf");
    let solo = solo.to_string_lossy();
    let args = [
        "--floating-base",
        "codegen",
        &*solo,
        "--problem",
        problem,
        "--lang",
        lang,
    ];
    fgdyn(&[&args[..], extra, &["-o", "-"]].concat(), "")
}

#[test]
fn codegen_floating_base_has_nq_and_the_root_first() {
    let run = solo_codegen("forward", "c", &[]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert!(run.stdout.contains("#define FGDYN_NQ 19"), "{}", run.stdout);
    assert!(run.stdout.contains("#define FGDYN_NV 18"));
    assert!(run.stdout.contains("joints: root_joint, FL_HAA"));
    assert!(run.stdout.contains("return 3;"), "the quaternion test");
    let run = solo_codegen("inverse", "rust", &[]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert!(run.stdout.contains("pub const NQ: usize = 19;"));
    assert!(run
        .stdout
        .contains("pub fn solve(q: &[f64; NQ], qd: &[f64; NV]"));
    assert!(run.stdout.contains("NotUnitQuaternion"));
}

#[test]
fn codegen_contacts_adds_the_contact_wrenches_and_refuses_the_world_frame() {
    let dir =
        std::env::temp_dir().join(format!("fgdyn-cli-codegen-contacts-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p.to_string_lossy().into_owned()
    };
    let feet = ["FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"];
    let list = |frame: &str| {
        let items: Vec<String> = (feet.iter())
            .map(|f| format!("{{\"link\": \"{f}\", \"type\": \"point\", \"frame\": \"{frame}\"}}"))
            .collect();
        format!("[{}]", items.join(", "))
    };
    let (link, world) = (
        write("link.json", &list("link")),
        write("world.json", &list("world")),
    );
    let codegen = |problem, lang, file| solo_codegen(problem, lang, &["--contacts", file]);
    let run = codegen("forward", "c", &link);
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert!(run.stdout.contains("#define FGDYN_NC 12"), "{}", run.stdout);
    assert!(run.stdout.contains(
        "int fgdyn_solve(const double *q, const double *qd, const double *known, double *solved, double *contacts)"
    ));
    assert!(
        run.stdout.contains("FL_FOOT (point)"),
        "the header lists the contacts"
    );
    let run = codegen("forward", "rust", &link);
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert!(run.stdout.contains("pub const NC: usize = 12;"));
    assert!(run.stdout.contains("contacts: &mut [f64; NC]"));
    let run = codegen("forward", "c", &world);
    assert_ne!(run.code, 0);
    assert!(run.stderr.contains("link axes only"), "{}", run.stderr);
    let run = codegen("inverse", "c", &link);
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert!(
        run.stdout.contains("minimum-norm contact wrenches"),
        "{}",
        run.stdout
    );
    assert!(run.stdout.contains("double *contacts)"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A floating base with loops: `fgdyn --floating-base codegen fourbar_tree.urdf --loops
/// fourbar_loop.json` generates the fourbar's loop between two bodies with the root pose in `q`
/// (forward, hybrid and inverse dynamics); a loop description whose side is the root link
/// (which moves with a floating base: no side on no body reaches the world from a file) is
/// refused with the graph's reason.
#[test]
fn codegen_floating_base_with_loops_generates_and_refuses_loops_to_the_base() {
    let dir = fresh_dir("codegen-floating-loops");
    let models = reference_dir().join("models");
    let tree = models.join("fourbar_tree.urdf");
    let tree = tree.to_string_lossy();
    let codegen = |loops: &str, problem: &[&str]| {
        let args = ["--floating-base", "codegen", &*tree, "--loops", loops];
        let tail = ["--lang", "c", "-o", "-"];
        fgdyn(&[&args[..], problem, &tail].concat(), "")
    };
    let loops = models.join("fourbar_loop.json");
    let loops = loops.to_string_lossy();
    for problem in [
        &["--problem", "forward"][..],
        &["--problem", "hybrid", "--known-qdd", "jA"],
        &["--problem", "inverse"],
    ] {
        let run = codegen(&loops, problem);
        assert_eq!(run.code, 0, "{problem:?}: {}", run.stderr);
        for line in [
            "#define FGDYN_NQ 10",
            "#define FGDYN_NV 9",
            "#define FGDYN_NL 7",
        ] {
            assert!(run.stdout.contains(line), "{problem:?}: {line}");
        }
        assert!(run.stdout.contains("closed loops"), "{problem:?}");
    }
    // A pin from the root link "ground" onto the crank at jA's axis (coincident at q = 0).
    let pin = dir.join("pin.json");
    std::fs::write(
        &pin,
        r#"{"closure": {"name": "pin", "type": "revolute_y", "body1": "ground",
            "point1": [0, 0, 0], "body2": "crank", "point2": [0, 0, 0]}}"#,
    )
    .unwrap();
    let run = codegen(&pin.to_string_lossy(), &["--problem", "forward"]);
    assert_eq!(run.code, 1, "{}", run.stdout);
    assert!(
        run.stderr.contains("pin") && run.stderr.contains("floating base"),
        "{}",
        run.stderr
    );
    let _ = std::fs::remove_dir_all(&dir);
}
