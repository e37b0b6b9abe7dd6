//! The block-sparse matrix of the graph (Fig. 4b) and of the eliminated system R (Fig. 6b).

use crate::scene::{esc, fmt, text_width, FONT};
use crate::style;
use fgdyn_dynamics::{DynamicsPlan, VarKind};
use fgdyn_elim::{BlockKind, FactorId, Graph, Plan, VarId};
use std::fmt::Write;

/// One block of the picture: block row, variable, kind, whether it is fill-in.
struct Block {
    row: usize,
    var: VarId,
    kind: BlockKind,
    fill: bool,
}

/// What the matrix pictures need of a plan: the graph, the elimination, names and labels (for a
/// tree's [`DynamicsPlan`] or a closed-loop plan, see `loops.rs`).
pub(crate) struct View<'a> {
    pub graph: &'a Graph,
    pub plan: &'a Plan,
    pub robot: String,
    pub problem: String,
    pub ordering: String,
    pub var_label: Box<dyn Fn(VarId) -> String + 'a>,
    pub var_kind: Box<dyn Fn(VarId) -> VarKind + 'a>,
    pub factor_label: Box<dyn Fn(FactorId) -> String + 'a>,
}

/// The view of a tree's plan; factors named by equation: (5), (6), (7).
pub(crate) fn view(p: &DynamicsPlan) -> View<'_> {
    let g = p.dynamics_graph();
    View {
        graph: g.graph(),
        plan: p.plan(),
        robot: g.robot().name.clone(),
        problem: g.problem_name().to_string(),
        ordering: p.ordering_name().to_string(),
        var_label: Box::new(move |v| style::var_label(g, v)),
        var_kind: Box::new(move |v| g.var_info(v).0),
        factor_label: Box::new(move |f| {
            for i in 0..g.robot().dof() {
                let fs = g.factors_of(i);
                if let Some(k) = fs.iter().position(|&x| x == f) {
                    let s = style::sub(i + 1);
                    return match k {
                        0 => format!("(5) accel{s}"),
                        1 => format!("(6) wrench{s}"),
                        _ => format!("(7) torque{s}"),
                    };
                }
            }
            if style::base_factor(g) == Some(f) {
                return format!("(6) wrench{}", style::sub(0));
            }
            format!("f{}", f.0)
        }),
    }
}

/// The picture's content, shared by the SVG and DOT forms: row labels and heights, blocks,
/// fill-in count.
struct Content {
    row_labels: Vec<String>,
    row_h: Vec<usize>,
    blocks: Vec<Block>,
    n_fill: usize,
}

fn content(p: &View, filled: bool) -> Content {
    let gr = p.graph;
    let plan = p.plan;
    let order = plan.ordering().as_slice();
    let nv = gr.num_variables();
    let mut pos = vec![usize::MAX; nv];
    for (k, v) in order.iter().enumerate() {
        pos[v.0] = k;
    }
    // Rows: factors (sorted by their first-eliminated variable) or conditionals.
    let mut row_labels: Vec<String> = Vec::new();
    let mut row_h: Vec<usize> = Vec::new();
    let mut blocks: Vec<Block> = Vec::new();
    // Which variable pairs share an original factor (the structure of A).
    let mut share = vec![vec![false; nv]; nv];
    for f in 0..gr.num_factors() {
        let vs: Vec<VarId> = gr.factor_blocks(FactorId(f)).map(|b| b.0).collect();
        for &a in &vs {
            for &b in &vs {
                share[a.0][b.0] = true;
            }
        }
    }
    let mut n_fill = 0;
    if !filled {
        let mut fs: Vec<usize> = (0..gr.num_factors()).collect();
        fs.sort_by_key(|&f| {
            let first = gr
                .factor_blocks(FactorId(f))
                .map(|(v, _)| pos[v.0])
                .min()
                .unwrap_or(usize::MAX);
            (first, f)
        });
        for (r, &f) in fs.iter().enumerate() {
            row_labels.push((p.factor_label)(FactorId(f)));
            row_h.push(gr.factor_rows(FactorId(f)));
            for (v, kind) in gr.factor_blocks(FactorId(f)) {
                blocks.push(Block {
                    row: r,
                    var: v,
                    kind,
                    fill: false,
                });
            }
        }
    } else {
        for (r, c) in plan.conditionals().iter().enumerate() {
            row_labels.push(format!("{} |", (p.var_label)(c.frontal)));
            row_h.push(gr.var_dim(c.frontal));
            blocks.push(Block {
                row: r,
                var: c.frontal,
                kind: BlockKind::Identity,
                fill: false,
            });
            for &par in &c.parents {
                let fill = !share[c.frontal.0][par.0];
                n_fill += fill as usize;
                blocks.push(Block {
                    row: r,
                    var: par,
                    kind: BlockKind::Dense,
                    fill,
                });
            }
        }
    }
    Content {
        row_labels,
        row_h,
        blocks,
        n_fill,
    }
}

/// The matrix in DOT: one node, an HTML-like table with a cell per (block row, variable) —
/// the factor's or conditional's label, then `I`/`−I`/`■` for identity, negative identity and
/// dense blocks (fill-in in red) with their size.
pub(crate) fn dot(p: &View, filled: bool) -> String {
    let gr = p.graph;
    let order = p.plan.ordering().as_slice();
    let c = content(p, filled);
    let mut out = String::new();
    let what = if filled { "R" } else { "A" };
    let _ = writeln!(out, "digraph matrix {{");
    let _ = writeln!(
        out,
        "  label=\"{} of \\\"{}\\\" ({}, ordering {}), fill-in {}\";",
        what,
        esc(&p.robot),
        p.problem,
        p.ordering,
        c.n_fill
    );
    let _ = writeln!(out, "  node [shape=plaintext fontname=\"Helvetica\"];");
    let _ = write!(
        out,
        "  m [label=<<table border=\"0\" cellborder=\"1\" cellspacing=\"0\"><tr><td></td>"
    );
    for &v in order {
        let _ = write!(out, "<td><b>{}</b></td>", esc(&(p.var_label)(v)));
    }
    let _ = write!(out, "</tr>");
    for (r, label) in c.row_labels.iter().enumerate() {
        let _ = write!(out, "<tr><td align=\"left\">{}</td>", esc(label));
        for &v in order {
            let cell = c.blocks.iter().find(|b| b.row == r && b.var == v);
            match cell {
                None => {
                    let _ = write!(out, "<td></td>");
                }
                Some(b) => {
                    let sym = match b.kind {
                        BlockKind::Identity => "I",
                        BlockKind::NegIdentity => "−I",
                        BlockKind::Dense => "■",
                    };
                    let size = format!("{}×{}", c.row_h[r], gr.var_dim(v));
                    let color = if b.fill { " bgcolor=\"#f4a6a6\"" } else { "" };
                    let _ = write!(out, "<td{color} title=\"{size}\">{sym}</td>");
                }
            }
        }
        let _ = write!(out, "</tr>");
    }
    let _ = writeln!(out, "</table>>];");
    let _ = writeln!(out, "}}");
    out
}

pub(crate) fn svg(p: &View, filled: bool) -> String {
    let gr = p.graph;
    let order = p.plan.ordering().as_slice();
    let mut pos = vec![usize::MAX; gr.num_variables()];
    for (k, v) in order.iter().enumerate() {
        pos[v.0] = k;
    }
    // Column offsets (scalars) in elimination order.
    let mut col_off = vec![0usize; order.len() + 1];
    for (k, &v) in order.iter().enumerate() {
        col_off[k + 1] = col_off[k] + gr.var_dim(v);
    }
    let total_cols = col_off[order.len()];
    let Content {
        row_labels,
        row_h,
        blocks,
        n_fill,
    } = content(p, filled);
    let mut row_off = vec![0usize; row_h.len() + 1];
    for (r, h) in row_h.iter().enumerate() {
        row_off[r + 1] = row_off[r] + h;
    }
    let total_rows = row_off[row_h.len()];
    let u = if total_cols.max(total_rows) <= 60 {
        12.0
    } else {
        (800.0 / total_cols.max(total_rows) as f64).max(5.0)
    };
    let font = (u * 0.95).clamp(8.0, 12.0);
    let label_w = row_labels
        .iter()
        .map(|l| text_width(l, font))
        .fold(0.0, f64::max)
        + 10.0;
    let col_labels: Vec<String> = order.iter().map(|&v| (p.var_label)(v)).collect();
    let label_h = col_labels
        .iter()
        .map(|l| text_width(l, font))
        .fold(0.0, f64::max)
        + 10.0;
    let margin = 20.0;
    let head = 56.0;
    let x0 = margin + label_w;
    let y0 = margin + head + label_h;
    let mw = total_cols as f64 * u;
    let mh = total_rows as f64 * u;
    let title = if filled {
        format!(
            "Eliminated system R of \"{}\" ({}, ordering {})",
            p.robot, p.problem, p.ordering
        )
    } else {
        format!(
            "Block-sparse matrix A of \"{}\" ({}, columns in {} order)",
            p.robot, p.problem, p.ordering
        )
    };
    let subtitle = if filled {
        format!(
            "rows: conditionals in elimination order; blocks (frontal, parent); {} fill-in blocks in red",
            n_fill
        )
    } else {
        format!(
            "rows: factors; {} × {} blocks, {} × {} scalars, {} nonzero blocks",
            row_h.len(),
            order.len(),
            total_rows,
            total_cols,
            blocks.len()
        )
    };
    let legend_h = 30.0;
    let width = (x0 + mw + margin)
        .max(text_width(&title, 15.0) + 2.0 * margin)
        .max(text_width(&subtitle, 12.0) + 2.0 * margin);
    let height = y0 + mh + margin + legend_h;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r##"<?xml version="1.0" encoding="UTF-8"?>
<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="{FONT}">
<title>{t}</title>
<rect x="0" y="0" width="{w}" height="{h}" fill="white"/>
<text class="title" x="{cx}" y="{ty}" font-size="15" font-weight="bold" text-anchor="middle">{t}</text>
<text class="subtitle" x="{cx}" y="{sy}" font-size="12" fill="#444" text-anchor="middle">{st}</text>"##,
        w = fmt(width),
        h = fmt(height),
        t = esc(&title),
        st = esc(&subtitle),
        cx = fmt(width / 2.0),
        ty = fmt(margin + 6.0),
        sy = fmt(margin + 24.0),
    );
    // Frame and block grid.
    let _ = writeln!(
        s,
        r##"<rect class="frame" x="{}" y="{}" width="{}" height="{}" fill="none" stroke="#999" stroke-width="1"/>"##,
        fmt(x0),
        fmt(y0),
        fmt(mw),
        fmt(mh)
    );
    s.push_str(r##"<g class="grid" stroke="#e2e2e2" stroke-width="1">"##);
    for &c in &col_off[1..order.len()] {
        let x = x0 + c as f64 * u;
        let _ = write!(
            s,
            r#"<line x1="{}" y1="{}" x2="{}" y2="{}"/>"#,
            fmt(x),
            fmt(y0),
            fmt(x),
            fmt(y0 + mh)
        );
    }
    for &r in &row_off[1..row_h.len()] {
        let y = y0 + r as f64 * u;
        let _ = write!(
            s,
            r#"<line x1="{}" y1="{}" x2="{}" y2="{}"/>"#,
            fmt(x0),
            fmt(y),
            fmt(x0 + mw),
            fmt(y)
        );
    }
    s.push_str("</g>\n<g class=\"blocks\">\n");
    for b in &blocks {
        let k = pos[b.var.0];
        let kind = (p.var_kind)(b.var);
        let colour = if b.fill {
            style::FILL
        } else {
            style::colour(kind)
        };
        let fill = if b.fill {
            "#fbb4b4"
        } else {
            style::tint(colour)
        };
        let x = x0 + col_off[k] as f64 * u;
        let y = y0 + row_off[b.row] as f64 * u;
        let w = gr.var_dim(b.var) as f64 * u;
        let h = row_h[b.row] as f64 * u;
        let class = if b.fill { "block fill-in" } else { "block" };
        let _ = write!(
            s,
            r#"<rect class="{class}" x="{}" y="{}" width="{}" height="{}" fill="{fill}" stroke="{colour}" stroke-width="1.2"/>"#,
            fmt(x + 0.6),
            fmt(y + 0.6),
            fmt(w - 1.2),
            fmt(h - 1.2)
        );
        // Identity blocks (and the unit diagonal of R) get their diagonal drawn.
        if b.kind != BlockKind::Dense && w > 1.5 * u {
            let _ = write!(
                s,
                r#"<line x1="{}" y1="{}" x2="{}" y2="{}" stroke="{colour}" stroke-width="1.2"/>"#,
                fmt(x + 2.0),
                fmt(y + 2.0),
                fmt(x + w - 2.0),
                fmt(y + h - 2.0)
            );
        }
        s.push('\n');
    }
    s.push_str("</g>\n<g class=\"labels\" font-size=\"");
    s.push_str(&fmt(font));
    s.push_str("\">\n");
    for (k, l) in col_labels.iter().enumerate() {
        let cx = x0 + (col_off[k] as f64 + gr.var_dim(order[k]) as f64 / 2.0) * u + 0.35 * font;
        let y = y0 - 5.0;
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" transform="rotate(-90 {} {})" fill="{}">{}</text>"#,
            fmt(cx),
            fmt(y),
            fmt(cx),
            fmt(y),
            style::colour((p.var_kind)(order[k])),
            esc(l)
        );
    }
    for (r, l) in row_labels.iter().enumerate() {
        let cy = y0 + (row_off[r] as f64 + row_h[r] as f64 / 2.0) * u + 0.35 * font;
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" text-anchor="end">{}</text>"#,
            fmt(x0 - 5.0),
            fmt(cy),
            esc(l)
        );
    }
    s.push_str("</g>\n");
    // Legend.
    let ly = height - margin - 6.0;
    let mut lx = margin;
    s.push_str("<g class=\"legend\" font-size=\"12\">\n");
    let mut items: Vec<(String, &str, &str)> = Vec::new();
    for kind in [
        fgdyn_dynamics::VarKind::Tau,
        fgdyn_dynamics::VarKind::Wrench,
        fgdyn_dynamics::VarKind::TwistAccel,
        fgdyn_dynamics::VarKind::Qdd,
    ] {
        if order.iter().any(|&v| (p.var_kind)(v) == kind) {
            let c = style::colour(kind);
            items.push((format!("{} column", style::symbol(kind)), c, style::tint(c)));
        }
    }
    if filled {
        items.push(("fill-in".into(), style::FILL, "#fbb4b4"));
    }
    for (label, stroke, fill) in items {
        let _ = writeln!(
            s,
            r#"<rect x="{}" y="{}" width="14" height="14" fill="{fill}" stroke="{stroke}"/><text x="{}" y="{}">{}</text>"#,
            fmt(lx),
            fmt(ly - 7.0),
            fmt(lx + 19.0),
            fmt(ly + 4.0),
            esc(&label)
        );
        lx += 19.0 + text_width(&label, 12.0) + 18.0;
    }
    s.push_str("</g>\n</svg>\n");
    s
}
