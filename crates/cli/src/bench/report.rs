//! The report of one model: the table, the JSON object and the ratios against Pinocchio.

use super::*;

impl Report {
    /// `{"model":..,"problem":..,"dof":..,"simd":..,"rows":[..],"check":[..]}` (`simd`: the
    /// instruction set of the dispatched lane and block kernels, `fgdyn_elim::simd::level`;
    /// `check`: per ordering the largest relative difference from the reference solve;
    /// `"floating_base": true` for a free-flyer model).
    pub fn json(&self) -> Value {
        let mut v = json!({
            "model": self.model,
            "problem": self.problem,
            "dof": self.dof,
            "simd": fgdyn_elim::simd::level().name(),
            "rows": self.rows.iter().map(Row::json).collect::<Vec<_>>(),
            "check": self.check.iter()
                .map(|(o, d)| json!({"ordering": o, "max_rel_diff": d}))
                .collect::<Vec<_>>(),
        });
        if self.floating_base {
            v["floating_base"] = json!(true);
        }
        if self.contacts {
            v["contacts"] = json!(true);
        }
        if self.derivatives {
            v["derivatives"] = json!(true);
        }
        if !self.loops.is_empty() {
            v["loop_joints"] = json!(self.loops);
            v["pinocchio_rows"] = json!("spanning tree");
        }
        v
    }

    /// The Pinocchio algorithm that solves this problem, to compare against.
    fn pinocchio_anchor(&self) -> Option<&'static str> {
        if !self.loops.is_empty() {
            // Pinocchio times the spanning tree: not the same problem.
            return None;
        }
        match (self.problem, self.derivatives) {
            ("forward", false) if self.contacts => Some("constraintDynamics"),
            (_, _) if self.contacts => None,
            ("inverse", false) => Some("rnea"),
            ("forward", false) => Some("aba"),
            ("inverse", true) => Some("rnea_derivs"),
            ("forward", true) => Some("aba_derivs"),
            _ => None,
        }
    }

    /// Ratios ours / Pinocchio: (label, ratio).
    pub fn ratios(&self) -> Vec<(String, f64)> {
        let mut out = Vec::new();
        let Some(anchor) = self.pinocchio_anchor() else {
            return out;
        };
        let find = |m: &str, o: &str| {
            self.rows
                .iter()
                .find(|r| r.method == m && r.ordering == o && r.threads.is_none())
        };
        let Some(pin) = find("pinocchio", anchor) else {
            return out;
        };
        if let Some(best) = best_index(&self.rows, "graph").map(|i| &self.rows[i]) {
            out.push((
                format!(
                    "graph {} (fastest ordering) / pinocchio {anchor}",
                    best.ordering
                ),
                best.median / pin.median,
            ));
        }
        for r in self.rows.iter().filter(|r| r.threads.is_some()) {
            out.push((
                format!(
                    "{} {} x{} per state / pinocchio {anchor} per call",
                    r.method,
                    r.ordering,
                    r.threads.unwrap_or(1)
                ),
                r.median / pin.median,
            ));
        }
        for r in self.rows.iter().filter(|r| r.method == "classic") {
            let other = match r.ordering.as_str() {
                "fd_crba" => "fd_crba_llt",
                o => o,
            };
            if let Some(p) = find("pinocchio", other) {
                out.push((
                    format!("classic {} / pinocchio {other}", r.ordering),
                    r.median / p.median,
                ));
            }
        }
        out
    }

    /// The human table.
    pub fn table(&self) -> String {
        let fastest = self
            .rows
            .iter()
            .filter(|r| r.solves && r.threads.is_none())
            .map(|r| r.median)
            .fold(f64::INFINITY, f64::min);
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{}{} dynamics{} of \"{}\" ({} joints, {}): {STATES} random states cycled, ns per solve \
             (kernels: {})",
            if self.loops.is_empty() { "" } else { "closed-loop " },
            self.problem,
            if self.derivatives {
                " with derivatives"
            } else {
                ""
            },
            self.robot,
            self.dof,
            self.model,
            fgdyn_elim::simd::level().name()
        );
        let _ = writeln!(
            s,
            "{:<12} {:<11} {:>8} {:>11} {:>10} {:>10} {:>7}",
            "method", "ordering", "flops", "median µs", "min µs", "max µs", "ratio"
        );
        let us = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{:.3}", x / 1e3));
        let mut batch = Vec::new();
        for r in &self.rows {
            if r.threads.is_some() {
                batch.push(r);
                continue;
            }
            let ratio = format!("{:.2}", r.median / fastest);
            let _ = writeln!(
                s,
                "{:<12} {:<11} {:>8} {:>11} {:>10} {:>10} {:>7}",
                r.method,
                r.ordering,
                r.flops.map_or("-".into(), |f| f.to_string()),
                us(Some(r.median)),
                us(r.min),
                us(r.max),
                if r.solves {
                    ratio
                } else {
                    format!("({ratio})")
                }
            );
        }
        let _ = writeln!(
            s,
            "ratio: median / the fastest row that solves the problem{}",
            if self.rows.iter().any(|r| !r.solves) {
                "; (in parentheses) rows that do not solve it (other algorithms, e.g. crba: M(q) only)"
            } else {
                ""
            }
        );
        for r in batch {
            let _ = writeln!(
                s,
                "{} {} with {} thread{}: {:.0} states/s ({} µs per state, min {}, max {})",
                r.method,
                r.ordering,
                r.threads.unwrap_or(1),
                if r.threads == Some(1) { "" } else { "s" },
                1e9 / r.median,
                us(Some(r.median)),
                us(r.min),
                us(r.max)
            );
        }
        for (label, ratio) in self.ratios() {
            let _ = writeln!(s, "ours/pinocchio: {label} = {ratio:.2}");
        }
        let worst = self.check.iter().map(|c| c.1).fold(0.0, f64::max);
        let against = match (self.loops.is_empty(), self.check.first()) {
            (false, Some((first, _))) => format!("ordering {first} (classic solves trees only)"),
            _ => "classic".to_string(),
        };
        let _ = writeln!(
            s,
            "check: graph vs {against}, largest relative difference over all states {worst:.1e}"
        );
        if !self.loops.is_empty() {
            let _ = writeln!(
                s,
                "closed loops ({}): graph rows solve the closed mechanism; pinocchio rows, if \
                 any, time its spanning tree (no ratio)",
                self.loops.join(", ")
            );
        }
        if let Some(cmd) = &self.pinocchio {
            let _ = writeln!(s, "pinocchio: {cmd}");
        }
        s
    }
}
