//! Prints the generated solver of a model: `cargo run -p fgdyn-codegen --example generate --
//! MODEL inverse|forward|hybrid ORDERING c|rust`.
use fgdyn_codegen::{generate_file, Lang, Options};
use fgdyn_dynamics::{Known, Ordering};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let get = |i: usize, d: &str| args.get(i).cloned().unwrap_or_else(|| d.to_string());
    let model = get(
        0,
        concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/rrr.urdf"),
    );
    let robot = fgdyn_model::Robot::from_file(&model)?;
    let n = robot.dof();
    let known: Vec<Known> = match get(1, "inverse").as_str() {
        "inverse" => vec![Known::Qdd; n],
        "forward" => vec![Known::Tau; n],
        _ => (0..n)
            .map(|j| if j == 0 { Known::Qdd } else { Known::Tau })
            .collect(),
    };
    let ordering: Ordering = get(2, "rnea").parse()?;
    let lang = if get(3, "c") == "rust" {
        Lang::Rust
    } else {
        Lang::C
    };
    let g = generate_file(model.as_ref(), &known, &ordering, &Options::new(lang))?;
    print!("{}", g.source);
    eprintln!(
        "plan flops {}, generated ops {}, run-time pivots {}",
        g.plan_flops, g.ops, g.runtime_pivots
    );
    Ok(())
}
