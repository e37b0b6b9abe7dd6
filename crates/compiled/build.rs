//! Generates the UR5's inverse-dynamics (RNEA ordering) and forward-dynamics (ABA ordering)
//! solvers into `OUT_DIR` at build time: the whole recipe of a robot-specific compiled solver.
use fgdyn_codegen::{generate_file, Lang, Options};
use fgdyn_dynamics::{Known, Ordering};
use std::path::PathBuf;

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let model = manifest.join("../../tests/reference/models/ur5.urdf");
    println!("cargo::rerun-if-changed={}", model.display());
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets it"));
    for (name, known, ordering) in [
        ("ur5_inverse.rs", Known::Qdd, Ordering::Rnea),
        ("ur5_forward.rs", Known::Tau, Ordering::Aba),
    ] {
        let code = generate_file(&model, &[known; 6], &ordering, &Options::new(Lang::Rust))
            .unwrap_or_else(|e| panic!("generating {name}: {e}"));
        std::fs::write(out.join(name), code.source)
            .unwrap_or_else(|e| panic!("writing {name}: {e}"));
    }
}
