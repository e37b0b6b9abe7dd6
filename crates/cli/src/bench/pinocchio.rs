//! Pinocchio's timing harness (tools/pinocchio/bench_pin.cpp): running it on the same model,
//! pinned to one core, and reading its rows.
use super::*;

/// bench_pin's first six columns, the names assumed when its output has no header line.
pub const PIN_ALGOS: [&str; 6] = ["rnea", "aba", "crba", "nle", "fd_crba_sp", "fd_crba_llt"];

pub(super) fn check_harness(path: &Path) -> Result<(), CliError> {
    if !path.is_file() {
        return Err(CliError::Other(format!(
            "--vs-pinocchio {}: no such file (build the harness with `bash tools/pinocchio/build.sh`)",
            path.display()
        )));
    }
    Ok(())
}

/// One timed algorithm of a bench_pin line: its column name, median and (if given) fastest batch.
#[derive(Clone, Debug, PartialEq)]
pub struct PinColumn {
    pub algo: String,
    pub median: f64,
    pub min: Option<f64>,
}

/// One model's result line of bench_pin: the name and one entry per column.
#[derive(Clone, Debug, PartialEq)]
pub struct PinLine {
    pub name: String,
    pub columns: Vec<PinColumn>,
}

/// Parses bench_pin's table: a header `model nq nv | name name ..` naming the columns, then per
/// model `name nq nv | median.. [min..] check ..` (tools/pinocchio/bench_pin.cpp). Without a
/// header the columns are [`PIN_ALGOS`]. Lines that do not fit (`constraintDynamics ..`, text) are
/// skipped.
pub fn parse_bench_pin(text: &str) -> Vec<PinLine> {
    let mut names: Vec<String> = PIN_ALGOS.iter().map(|s| s.to_string()).collect();
    let mut out = Vec::new();
    for line in text.lines() {
        let Some((left, right)) = line.split_once('|') else {
            continue;
        };
        let tokens: Vec<&str> = right.split_whitespace().collect();
        let nums: Vec<f64> = tokens.iter().map_while(|t| t.parse::<f64>().ok()).collect();
        if nums.is_empty() {
            // A header: the column names up to the first parenthesised remark.
            let header: Vec<String> = tokens
                .iter()
                .take_while(|t| !t.starts_with('('))
                .map(|t| t.to_string())
                .collect();
            if !header.is_empty() {
                names = header;
            }
            continue;
        }
        if nums.len() < names.len() || nums.iter().any(|x| !x.is_finite()) {
            continue;
        }
        let mins: Option<Vec<f64>> = right
            .split_once('[')
            .and_then(|(_, r)| r.split_once(']'))
            .map(|(inside, _)| {
                inside
                    .split_whitespace()
                    .filter_map(|t| t.parse().ok())
                    .collect::<Vec<f64>>()
            })
            .filter(|v| v.len() == names.len());
        let columns = names
            .iter()
            .enumerate()
            .map(|(k, algo)| PinColumn {
                algo: algo.clone(),
                median: nums[k],
                min: mins.as_ref().map(|m| m[k]),
            })
            .collect();
        // The name is the first token(s) before nq, nv: drop trailing integers.
        let mut words: Vec<&str> = left.split_whitespace().collect();
        while words.len() > 1 && words.last().is_some_and(|w| w.parse::<u64>().is_ok()) {
            words.pop();
        }
        out.push(PinLine {
            name: words.join(" "),
            columns,
        });
    }
    out
}

pub(super) fn on_path(program: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|paths| std::env::split_paths(&paths).any(|dir| dir.join(program).is_file()))
}

/// Runs bench_pin on `model` (as `taskset -c 1 PATH --reps R MODEL` when taskset exists) and
/// returns the command line and its rows.
pub(super) fn run_pinocchio(
    path: &Path,
    reps: usize,
    model: &Path,
    known: &[Known],
    derivatives: bool,
    (floating, contacts): (bool, &str),
) -> Result<(String, Vec<Row>), CliError> {
    check_harness(path)?;
    let reps_s = reps.to_string();
    let mut harness_args: Vec<&std::ffi::OsStr> = vec![path.as_os_str()];
    if floating {
        harness_args.push("--ff".as_ref());
    }
    if !contacts.is_empty() {
        harness_args.extend([
            std::ffi::OsStr::new("--contacts"),
            std::ffi::OsStr::new(contacts),
        ]);
    }
    harness_args.extend(["--reps".as_ref(), reps_s.as_ref(), model.as_os_str()]);
    let mut attempts: Vec<Vec<&std::ffi::OsStr>> = Vec::new();
    if on_path("taskset") {
        let mut v: Vec<&std::ffi::OsStr> = vec!["-c".as_ref(), "1".as_ref()];
        v.extend(&harness_args);
        attempts.push(v);
    }
    attempts.push(harness_args.clone());
    let shown = |a: &[&std::ffi::OsStr], pinned: bool| {
        let mut s = if pinned {
            "taskset ".to_string()
        } else {
            String::new()
        };
        s.push_str(
            &a.iter()
                .map(|x| x.to_string_lossy())
                .collect::<Vec<_>>()
                .join(" "),
        );
        s
    };
    let mut last_err = String::new();
    for (i, a) in attempts.iter().enumerate() {
        let pinned = i == 0 && attempts.len() == 2;
        let (program, rest) = if pinned {
            ("taskset".as_ref(), &a[..])
        } else {
            (a[0], &a[1..])
        };
        let cmd = shown(a, pinned);
        let output = match Command::new(program).args(rest).output() {
            Ok(o) => o,
            Err(e) => {
                last_err = format!("{cmd}: cannot run it: {e}");
                continue;
            }
        };
        let stdout = String::from_utf8_lossy(&output.stdout);
        let stderr = String::from_utf8_lossy(&output.stderr);
        if !output.status.success() {
            last_err = format!(
                "{cmd}: failed ({}){}",
                output.status,
                tail(&stderr).map_or(String::new(), |t| format!(": {t}"))
            );
            // taskset itself refusing (no CPU 1): try unpinned.
            if pinned && stderr.contains("taskset") {
                continue;
            }
            return Err(CliError::Other(format!("--vs-pinocchio: {last_err}")));
        }
        let lines = parse_bench_pin(&stdout);
        let Some(line) = lines.first() else {
            return Err(CliError::Other(format!(
                "--vs-pinocchio: {cmd}: no result line in its output{}",
                tail(&stdout).map_or(String::new(), |t| format!(" (it printed: {t})"))
            )));
        };
        let with_contacts = !contacts.is_empty();
        let solves = |name: &str| match (problem_name(known), derivatives) {
            // Pinocchio's contact row has no derivatives: no row solves that problem.
            _ if with_contacts => {
                !derivatives && name == "constraintDynamics" && problem_name(known) == "forward"
            }
            ("inverse", false) => name == "rnea",
            ("forward", false) => matches!(name, "aba" | "fd_crba_sp" | "fd_crba_llt"),
            ("inverse", true) => name == "rnea_derivs",
            ("forward", true) => name == "aba_derivs",
            _ => false,
        };
        let wanted = ["rnea_derivs", "aba_derivs"];
        if derivatives
            && !line
                .columns
                .iter()
                .any(|c| wanted.contains(&c.algo.as_str()))
        {
            return Err(CliError::Other(format!(
                "--vs-pinocchio: {cmd}: this harness prints no rnea_derivs/aba_derivs columns \
                 (rebuild it with `bash tools/pinocchio/build.sh`)"
            )));
        }
        let mut columns = line.columns.clone();
        columns.extend(parse_constraint_dynamics(&stdout));
        let rows = columns
            .iter()
            .map(|c| Row {
                method: "pinocchio",
                ordering: c.algo.clone(),
                flops: None,
                median: c.median,
                min: c.min,
                max: None,
                threads: None,
                solves: solves(&c.algo),
            })
            .collect();
        return Ok((cmd, rows));
    }
    Err(CliError::Other(format!("--vs-pinocchio: {last_err}")))
}

/// The `NAME constraintDynamics (SPEC): M ns median, m min` line of bench_pin `--contacts`.
pub(super) fn parse_constraint_dynamics(text: &str) -> Option<PinColumn> {
    let line = text.lines().find(|l| l.contains(" constraintDynamics ("))?;
    let (_, rest) = line.split_once("): ")?;
    let nums: Vec<f64> = (rest.split(|c: char| c == ',' || c.is_whitespace()))
        .filter_map(|t| t.parse().ok())
        .collect();
    match nums[..] {
        [median, min, ..] => Some(PinColumn {
            algo: "constraintDynamics".into(),
            median,
            min: Some(min),
        }),
        _ => None,
    }
}

/// The last few lines of a program's output, on one line.
pub(super) fn tail(text: &str) -> Option<String> {
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    if lines.is_empty() {
        return None;
    }
    Some(lines[lines.len().saturating_sub(3)..].join(" / "))
}
