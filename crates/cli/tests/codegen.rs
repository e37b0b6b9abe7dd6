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
fn codegen_writes_c_to_stdout_and_refuses_loops() {
    let forward_c = |file: &str| {
        let args = ["--problem", "forward", "--lang", "c", "-o", "-"];
        fgdyn(&[&["codegen", &model(file)][..], &args].concat(), "")
    };
    let run = forward_c("puma560.urdf");
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert!(run.stdout.contains("#define FGDYN_NV 6"));
    assert!(run.stdout.contains(
        "int fgdyn_solve(const double *q, const double *qd, const double *known, double *solved)"
    ));
    assert!(run.stdout.contains("ordering: aba"));
    let run = forward_c("fivebar.sdf");
    assert_ne!(run.code, 0);
    assert!(run.stderr.contains("loop"), "{}", run.stderr);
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
