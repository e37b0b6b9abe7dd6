//! `fgdyn demo`: inverse, forward and hybrid dynamics of the bundled PUMA 560 at a fixed state,
//! and the round-trip checks forward(inverse(q̈)) = q̈ and hybrid = inverse; then the paper's
//! figures of the bundled 3R arm and PUMA 560 (fgdyn-viz) into a folder.

use crate::case::Case;
use crate::output::solution_table;
use crate::solve::{Method, Solver};
use crate::{shown, CliError};
use fgdyn_classic::{Gravity, Known};
use fgdyn_model::Robot;
use std::path::Path;

/// Largest round-trip error accepted.
const TOLERANCE: f64 = 1e-9;

const Q: [f64; 6] = [0.0, 0.5, -1.0, 0.0, 0.5, 0.0];
const QD: [f64; 6] = [0.2, -0.1, 0.3, 0.0, 0.1, -0.2];
const QDD: [f64; 6] = [0.5, -0.5, 1.0, 0.0, -1.0, 0.5];

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).fold(0.0, |m, (x, y)| m.max((x - y).abs()))
}

/// The bundled robots whose figures the demo draws: (model file, folder name).
const FIGURE_ROBOTS: [(&str, &str); 2] = [("rrr.urdf", "rrr"), ("puma560.urdf", "puma560")];

/// Writes [`fgdyn_viz::paper_figures`] of the bundled robots of `models` into
/// `<out>/<robot>/`, with an `index.html` showing them all; returns what it wrote, to print.
pub fn write_figures(models: &Path, out: &Path) -> Result<String, CliError> {
    let io = |what: String| move |source| CliError::Io { what, source };
    let mut index = String::from(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>fgdyn demo figures</title></head>\n<body style=\"font-family:sans-serif\">\n<h1>Figures of Xie &amp; Dellaert, drawn by fgdyn demo</h1>\n",
    );
    let mut count = 0;
    for (file, name) in FIGURE_ROBOTS {
        let robot = Robot::from_urdf_file(models.join(file))?;
        let figures = fgdyn_viz::paper_figures(&robot)?;
        let dir = out.join(name);
        std::fs::create_dir_all(&dir).map_err(io(format!("{}: cannot create it", shown(&dir))))?;
        index.push_str(&format!("<h2>{name}</h2>\n"));
        for f in &figures {
            let path = dir.join(&f.file);
            std::fs::write(&path, &f.content)
                .map_err(io(format!("{}: cannot write it", shown(&path))))?;
            let link = format!("{name}/{}", f.file);
            if f.file.ends_with(".svg") {
                index.push_str(&format!(
                    "<figure><img src=\"{link}\" alt=\"{link}\" style=\"max-width:100%\"><figcaption>{}</figcaption></figure>\n",
                    f.caption
                ));
            } else {
                index.push_str(&format!(
                    "<p><a href=\"{link}\">{link}</a>: {}</p>\n",
                    f.caption
                ));
            }
            count += 1;
        }
    }
    index.push_str("</body></html>\n");
    let path = out.join("index.html");
    std::fs::write(&path, index).map_err(io(format!("{}: cannot write it", shown(&path))))?;
    Ok(format!(
        "\nfigures: {count} files of the paper's figures for {} written to {} (open {})\n",
        FIGURE_ROBOTS.map(|r| r.1).join(" and "),
        shown(out),
        shown(&path)
    ))
}

/// `path` relative to the repository fgdyn was built from when it lies inside it (the bundled
/// `models/`), else relative to the working directory when inside that, else as given: never an
/// absolute path of the build machine for a bundled file.
fn shown_in_repository(path: &Path) -> String {
    let repository = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let Ok(full) = path.canonicalize() else {
        return shown(path);
    };
    let bases = [repository.canonicalize(), std::env::current_dir()];
    for base in bases.into_iter().flatten() {
        if let Ok(rel) = full.strip_prefix(&base) {
            return rel.display().to_string();
        }
    }
    shown(path)
}

/// Runs the demo on `<dir>/puma560.urdf`, writes the figures into `figures`
/// ([`write_figures`]) and returns the text to print.
pub fn run(dir: &Path, figures: &Path) -> Result<String, CliError> {
    let path = dir.join("puma560.urdf");
    let robot = Robot::from_urdf_file(&path)?;
    if robot.dof() != 6 {
        return Err(CliError::Other(format!(
            "{}: expected the 6-joint PUMA 560, found {} joints",
            shown(&path),
            robot.dof()
        )));
    }
    // The factor-graph method (default orderings: rnea for inverse, aba for forward and
    // hybrid), cross-checked against the classical algorithms below.
    let method = Method::default();
    let gravity = Gravity::default();
    let mut solver = Solver::new(&robot, method.clone(), gravity);
    let mut classic = Solver::new(&robot, Method::Classic, gravity);
    let mut e_classic = 0.0f64;
    let n = robot.dof();
    let mut case = Case {
        q: Q.to_vec(),
        qd: QD.to_vec(),
        known: vec![Known::Qdd; n],
        qdd: QDD.to_vec(),
        tau: vec![0.0; n],
        gravity: None,
        ext_wrenches: Vec::new(),
        contacts: None,
    };
    let mut text = format!(
        "PUMA 560 ({}), {} joints, gravity (0, 0, -9.81), method {}\n\n",
        shown_in_repository(&path),
        n,
        method.name()
    );

    let inverse = solver.solve(&case)?;
    e_classic = e_classic.max(max_diff(&classic.solve(&case)?.tau, &inverse.tau));
    text.push_str(&format!(
        "inverse dynamics ({}): tau from q, qd, qdd\n",
        method.algorithm(case.kind())
    ));
    text.push_str(&solution_table(&robot, &case, &inverse));

    case.known = vec![Known::Tau; n];
    case.qdd = vec![0.0; n];
    case.tau = inverse.tau.clone();
    let forward = solver.solve(&case)?;
    e_classic = e_classic.max(max_diff(&classic.solve(&case)?.qdd, &forward.qdd));
    text.push_str(&format!(
        "\nforward dynamics ({}): qdd from q, qd and the tau above\n",
        method.algorithm(case.kind())
    ));
    text.push_str(&solution_table(&robot, &case, &forward));

    // Hybrid: the arm joints' accelerations and the wrist joints' torques are known.
    case.known = (0..n)
        .map(|j| if j < 3 { Known::Qdd } else { Known::Tau })
        .collect();
    case.qdd = (0..n).map(|j| if j < 3 { QDD[j] } else { 0.0 }).collect();
    case.tau = (0..n)
        .map(|j| if j < 3 { 0.0 } else { inverse.tau[j] })
        .collect();
    let hybrid = solver.solve(&case)?;
    let hybrid_classic = classic.solve(&case)?;
    e_classic = e_classic
        .max(max_diff(&hybrid_classic.qdd, &hybrid.qdd))
        .max(max_diff(&hybrid_classic.tau, &hybrid.tau));
    text.push_str(&format!(
        "\nhybrid dynamics ({}): qdd known on joints 1-3, tau on joints 4-6\n",
        method.algorithm(case.kind())
    ));
    text.push_str(&solution_table(&robot, &case, &hybrid));

    let e_fwd = max_diff(&forward.qdd, &QDD);
    let e_hyb = max_diff(&hybrid.qdd, &QDD).max(max_diff(&hybrid.tau, &inverse.tau));
    text.push_str(&format!(
        "\ncheck: max |forward(inverse(qdd)) - qdd| = {e_fwd:.3e}\n\
         check: max |hybrid - inverse| (qdd and tau) = {e_hyb:.3e}\n\
         check: max |graph - classic (RNEA, ABA, hybrid ABA)| = {e_classic:.3e}\n"
    ));
    if !(e_fwd <= TOLERANCE && e_hyb <= TOLERANCE && e_classic <= TOLERANCE) {
        return Err(CliError::Other(format!(
            "{text}demo check failed: errors above the tolerance {TOLERANCE:e}"
        )));
    }
    text.push_str(&format!("ok (tolerance {TOLERANCE:e})\n"));
    text.push_str(&write_figures(dir, figures)?);
    Ok(text)
}
