//! The back-substitution program an ordering implies (paper Algorithm 1 for RNEA).

use crate::style::{self, sub, sub2};
use crate::{AlgorithmLine, Pass};
use fgdyn_dynamics::{DynamicsPlan, VarKind};
use fgdyn_elim::{Conditional, FactorOrigin, Graph, PivotMethod, Plan, Step, VarId};
use std::fmt::Write;

/// Display width of `s` in a monospace terminal (combining marks take no column).
fn cols(s: &str) -> usize {
    s.chars()
        .filter(|&c| !(0x300..0x370).contains(&(c as u32)))
        .count()
}

pub(crate) fn lines(p: &DynamicsPlan) -> Vec<AlgorithmLine> {
    let g = p.dynamics_graph();
    let gr = g.graph();
    let plan = p.plan();
    let robot = g.robot();
    let norig = gr.num_factors();
    let mut out = Vec::with_capacity(plan.conditionals().len());
    for k in (0..plan.conditionals().len()).rev() {
        let c = &plan.conditionals()[k];
        let st = &plan.steps()[k];
        let (kind, i) = g.var_info(c.frontal);
        let lhs = style::label_of(g, kind, i);
        let pass = if style::is_motion(kind)
            && c.parents.iter().all(|&v| style::is_motion(g.var_info(v).0))
        {
            Pass::Forward
        } else {
            Pass::Backward
        };
        // An original equation read off by substitution: write it out solved for the frontal.
        let exact = match st.method {
            PivotMethod::Substitution { factor, .. }
                if factor < norig
                    && matches!(plan.factors()[factor].origin, FactorOrigin::Original(_)) =>
            {
                let num = style::number(g, kind, i);
                let s = sub(num);
                match kind {
                    VarKind::TwistAccel if style::is_base(g, kind, i) => None,
                    VarKind::TwistAccel => {
                        let p = robot.joints[i].parent.map_or(0, |p| p + 1);
                        Some(format!(
                            "Ad(T{})V\u{307}{} + A{s}q\u{308}{s} + ad(V{s})A{s}q\u{307}{s}",
                            sub2(i + 1, p),
                            sub(p)
                        ))
                    }
                    VarKind::Wrench => {
                        // The floating base (link 0) has the root joints as children.
                        let children = match robot.bodies.get(i) {
                            Some(b) => &b.children,
                            None => &robot.base_children,
                        };
                        let mut t = String::new();
                        for &ch in children {
                            let _ = write!(t, "Ad(T{})ᵀF{} + ", sub2(ch + 1, num), sub(ch + 1));
                        }
                        let _ = write!(t, "G{s}V\u{307}{s} − ad(V{s})ᵀG{s}V{s} − G{s}[0; g{s}]");
                        Some(t)
                    }
                    VarKind::Tau if i < robot.joints.len() => Some(format!("A{s}ᵀF{s}")),
                    VarKind::Tau => None,
                    VarKind::Qdd => None,
                    VarKind::LoopWrench | VarKind::LoopQdd | VarKind::LoopTau => None,
                    VarKind::ContactMultiplier => None,
                }
            }
            _ => None,
        };
        let text = match exact {
            Some(rhs) => format!("{lhs} ← {rhs}"),
            None => generic_text(&lhs, &c.parents, &|v| style::var_label(g, v)),
        };
        out.push(line(gr, c, st, pass, text));
    }
    out
}

/// One listing line of conditional `c` (eliminated by `st`).
pub(crate) fn line(
    gr: &Graph,
    c: &Conditional,
    st: &Step,
    pass: Pass,
    text: String,
) -> AlgorithmLine {
    let d = gr.var_dim(c.frontal) as u64;
    let m: u64 = c.parents.iter().map(|&v| gr.var_dim(v) as u64).sum();
    AlgorithmLine {
        variable: c.frontal,
        name: gr.var_name(c.frontal).to_string(),
        pass,
        text,
        method: st.method.name(),
        flops: st.flops,
        back_substitution_flops: d * m,
    }
}

/// `x ← f(parents)` with the given labels.
pub(crate) fn generic_text(
    lhs: &str,
    parents: &[VarId],
    label: &dyn Fn(VarId) -> String,
) -> String {
    let ps: Vec<String> = parents.iter().map(|&v| label(v)).collect();
    if ps.is_empty() {
        format!("{lhs} ← f(known inputs)")
    } else {
        format!("{lhs} ← f({})", ps.join(", "))
    }
}

pub(crate) fn listing(p: &DynamicsPlan) -> String {
    let g = p.dynamics_graph();
    let what = format!("{} of \"{}\"", g.problem_name(), g.robot().name);
    listing_of(&what, p.ordering_name(), p.plan(), &lines(p))
}

/// The listing of `ls` (from [`lines`] or a closed-loop plan) under a title.
pub(crate) fn listing_of(what: &str, ordering: &str, plan: &Plan, ls: &[AlgorithmLine]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Algorithm: {what} by back-substitution, ordering {ordering}"
    );
    let _ = writeln!(
        s,
        "(one line per conditional, in reverse elimination order; flops = multiply-adds of the"
    );
    let _ = writeln!(
        s,
        " elimination step including its back-substitution; backsub = the line itself)"
    );
    let width = ls.iter().map(|l| cols(&l.text)).max().unwrap_or(0);
    let mw = ls.iter().map(|l| l.method.len() + 2).max().unwrap_or(0);
    let mut current: Option<Pass> = None;
    for (n, l) in ls.iter().enumerate() {
        if current != Some(l.pass) {
            let _ = writeln!(s, "\n{}", l.pass.name());
            current = Some(l.pass);
        }
        let pad = width - cols(&l.text);
        let _ = writeln!(
            s,
            "{:>4}  {}{}   {:<mw$}  {:>7} flops  (backsub {})",
            n + 1,
            l.text,
            " ".repeat(pad),
            format!("[{}]", l.method),
            l.flops,
            l.back_substitution_flops
        );
    }
    let back: u64 = ls.iter().map(|l| l.back_substitution_flops).sum();
    let _ = writeln!(
        s,
        "\ntotal: {} lines, {} flops ({} of them back-substitution), fill-in {}",
        ls.len(),
        plan.flops(),
        back,
        plan.fill_in()
    );
    s
}
