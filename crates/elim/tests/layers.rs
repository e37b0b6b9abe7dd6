//! The module layers of `elim` (ARCHITECTURE.md, invariants): `graph`, `ordering`, `kernels`,
//! `simd` → `fast` (the compiled program) → `plan` (symbolic elimination and its lowering) →
//! the executors' entry points (`solve`, `solve_lanes`, `multi_rhs`). No module names one of a
//! later layer outside comments and its own tests, so there is no import cycle (`plan` ⇄
//! `fast` in particular). Names re-exported at the crate root are defined in the lowest layer
//! that uses them (`simd::Lane`, `simd::LANES`), so `crate::X` never reaches up either.

use std::path::Path;

/// The `.rs` files of `src/<module>.rs` and `src/<module>/` (recursively).
fn files_of(module: &str) -> Vec<std::path::PathBuf> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    let single = src.join(format!("{module}.rs"));
    if single.exists() {
        files.push(single);
    }
    let mut dirs = vec![src.join(module)];
    while let Some(dir) = dirs.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries {
            let path = e.unwrap().path();
            if path.is_dir() {
                dirs.push(path);
            } else if path.extension().is_some_and(|x| x == "rs") {
                files.push(path);
            }
        }
    }
    assert!(!files.is_empty(), "no source of module {module}");
    files
}

/// Asserts that no code line (comments skipped) of `module` names `crate::<later>` or
/// `crate::<Type>` of a later layer.
fn assert_below(module: &str, later: &[&[&str]]) {
    for file in files_of(module) {
        let text = std::fs::read_to_string(&file).unwrap();
        // A module's own tests (`#[cfg(test)]` to the end of the file) may use any layer.
        let code_lines = text.lines().take_while(|l| l.trim() != "#[cfg(test)]");
        for (k, line) in code_lines.enumerate() {
            let code = line.split("//").next().unwrap_or("");
            for name in later.iter().copied().flatten() {
                let path = format!("crate::{name}");
                let hit = code.match_indices(&path).any(|(i, _)| {
                    let next = code[i + path.len()..].chars().next();
                    !next.is_some_and(|c| c.is_alphanumeric() || c == '_')
                });
                assert!(
                    !hit,
                    "{}:{}: `{module}` names `{path}` of a later layer: {line}",
                    file.display(),
                    k + 1
                );
            }
        }
    }
}

/// The names of the executors' layer and of the plan's.
const EXECUTORS: &[&str] = &[
    "solve",
    "solve_lanes",
    "multi_rhs",
    "Workspace",
    "RhsWorkspace",
    "LaneWorkspace",
];
const PLAN: &[&str] = &["plan", "Plan", "PlanOptions"];

#[test]
fn fast_knows_nothing_of_plans_or_executors() {
    assert_below("fast", &[PLAN, EXECUTORS]);
}

#[test]
fn plan_knows_nothing_of_the_executors() {
    assert_below("plan", &[EXECUTORS]);
}

#[test]
fn the_lowest_layer_knows_nothing_above_it() {
    for module in ["graph", "ordering", "kernels", "simd"] {
        assert_below(module, &[&["fast"], PLAN, EXECUTORS]);
    }
}
