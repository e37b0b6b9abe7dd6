//! The factor graph picture (paper Fig. 3) and the intermediate graphs of the elimination game
//! (Fig. 5a–c).

use crate::scene::{LegendKind, Node, Scene, Shape, P, R_CIRCLE};
use crate::style::{self, Layout, CW, RH};
use crate::FactorGraphOptions;
use fgdyn_dynamics::{DynamicsGraph, DynamicsPlan, VarKind};
use fgdyn_elim::{FactorOrigin, PivotMethod, VarId};

pub(crate) const EDGE: &str = "#333333";

/// Adds one circle per graph variable; returns the node index of every variable.
/// Variables in `eliminated` are drawn hollow.
pub(crate) fn add_variables(
    scene: &mut Scene,
    g: &DynamicsGraph,
    lay: &Layout,
    eliminated: &[bool],
) -> Vec<usize> {
    let gr = g.graph();
    (0..gr.num_variables())
        .map(|v| {
            let (kind, i) = g.var_info(VarId(v));
            let (x, y) = lay.pos(kind, i);
            let c = style::colour(kind);
            let gone = eliminated.get(v).copied().unwrap_or(false);
            scene.add_node(Node {
                id: style::var_id_of(g, kind, i),
                x,
                y,
                shape: Shape::Circle,
                label: style::label_of(g, kind, i),
                fill: if gone { "#ffffff" } else { style::tint(c) },
                stroke: c,
                class: if gone { "var eliminated" } else { "var" },
                title: format!(
                    "{} ({}, dim {})",
                    gr.var_name(VarId(v)),
                    style::owner(g, kind, i),
                    gr.var_dim(VarId(v))
                ),
            })
        })
        .collect()
}

fn legend_kinds(scene: &mut Scene, g: &DynamicsGraph, show_known: bool) {
    let n = g.robot().dof();
    for kind in [
        VarKind::Tau,
        VarKind::Wrench,
        VarKind::TwistAccel,
        VarKind::Qdd,
    ] {
        let present = (0..g.graph().num_variables()).any(|v| g.var_info(VarId(v)).0 == kind);
        if present {
            scene.legend.push((
                format!("{} {}", style::symbol(kind), kind_name(kind)),
                style::colour(kind),
                LegendKind::Circle,
            ));
        }
    }
    if show_known && n > 0 {
        scene
            .legend
            .push(("known".into(), style::KNOWN, LegendKind::Square));
    }
    scene
        .legend
        .push(("factor".into(), "#000000", LegendKind::Dot));
}

pub(crate) fn kind_name(kind: VarKind) -> &'static str {
    match kind {
        VarKind::Tau => "torque",
        VarKind::Wrench => "wrench",
        VarKind::TwistAccel => "twist acceleration",
        VarKind::Qdd => "joint acceleration",
        VarKind::LoopWrench => "loop wrench",
        VarKind::LoopQdd => "loop joint acceleration",
        VarKind::LoopTau => "loop joint torque",
        VarKind::ContactMultiplier => "contact multiplier",
    }
}

/// The scene of the factor graph.
pub(crate) fn scene(g: &DynamicsGraph, opts: FactorGraphOptions) -> Scene {
    let robot = g.robot();
    let gr = g.graph();
    let lay = Layout::new(g);
    let mut sc = Scene {
        title: format!(
            "Factor graph of \"{}\": {}{}",
            robot.name,
            g.problem_name(),
            if robot.floating_base.is_some() {
                ", floating base as link 0"
            } else {
                ""
            }
        ),
        subtitle: format!(
            "{} variables, {} factors (eqs. 5–7, q and q̇ given{})",
            gr.num_variables(),
            gr.num_factors(),
            if opts.show_known {
                "; known quantities as squares"
            } else {
                ""
            }
        ),
        ..Scene::default()
    };
    let vars = add_variables(&mut sc, g, &lay, &[]);
    let n = robot.dof();
    // Known quantities: the given q̈ or τ of every joint, and the base acceleration V̇₀.
    let mut known_joint = vec![usize::MAX; n];
    let mut base = usize::MAX;
    let mut base_wrench = usize::MAX;
    if opts.show_known {
        for (i, slot) in known_joint.iter_mut().enumerate() {
            let kind = style::known_of(g, i);
            let (x, y) = lay.pos(kind, i);
            *slot = sc.add_node(Node {
                id: format!("known_{}", style::var_id(kind, i)),
                x,
                y,
                shape: Shape::Square,
                label: style::label(kind, i),
                fill: "#f4f4f4",
                stroke: style::colour(kind),
                class: "known",
                title: format!(
                    "{} of joint \"{}\" (known)",
                    kind.prefix(),
                    robot.joints[i].name
                ),
            });
        }
        // V̇₀ / F₀ of a floating base are variables unless the root's q̈ / τ is given.
        let base_var = |kind| {
            (0..gr.num_variables()).any(|v| {
                let (k, i) = g.var_info(VarId(v));
                k == kind && style::is_base(g, k, i)
            })
        };
        if robot.floating_base.is_some() && !base_var(VarKind::Wrench) {
            let (x, _) = lay.base_pos();
            base_wrench = sc.add_node(Node {
                id: "known_F0".into(),
                x,
                y: Layout::row(VarKind::Wrench) * RH,
                shape: Shape::Square,
                label: format!("F{}", style::sub(0)),
                fill: "#f4f4f4",
                stroke: style::colour(VarKind::Wrench),
                class: "known",
                title: "F[0]: wrench on the floating base through its root joint (known)".into(),
            });
        }
        if !robot.base_children.is_empty() && !base_var(VarKind::TwistAccel) {
            let (x, y) = lay.base_pos();
            base = sc.add_node(Node {
                id: "known_Vdot0".into(),
                x,
                y,
                shape: Shape::Square,
                label: format!("{}{}", style::symbol(VarKind::TwistAccel), style::sub(0)),
                fill: "#f4f4f4",
                stroke: style::KNOWN,
                class: "known",
                title: "Vdot[0]: base acceleration (known)".into(),
            });
        }
    }
    #[allow(clippy::needless_range_loop)]
    for i in 0..n {
        let fids = g.factors_of(i);
        let pos = lay.factor_pos(i);
        let what = [
            format!("(5) twist acceleration of \"{}\"", robot.bodies[i].name),
            format!("(6) wrench balance of \"{}\"", robot.bodies[i].name),
            format!("(7) torque of joint \"{}\"", robot.joints[i].name),
        ];
        for k in 0..3 {
            let f = sc.add_node(Node {
                id: format!("f{}", fids[k].0),
                x: pos[k].0,
                y: pos[k].1,
                shape: Shape::Dot,
                label: String::new(),
                fill: "#000000",
                stroke: "#000000",
                class: "factor",
                title: what[k].clone(),
            });
            for (v, _) in gr.factor_blocks(fids[k]) {
                sc.edges.push(factor_edge(f, vars[v.0]));
            }
            if opts.show_known {
                let known_kind = style::known_of(g, i);
                let touches_known = match k {
                    0 => known_kind == VarKind::Qdd,
                    2 => known_kind == VarKind::Tau,
                    _ => false,
                };
                let mut extra = Vec::new();
                if touches_known {
                    extra.push(known_joint[i]);
                }
                if k == 0 && robot.joints[i].parent.is_none() && base != usize::MAX {
                    extra.push(base);
                }
                for t in extra {
                    sc.edges.push(known_edge(f, t));
                }
            }
        }
    }
    // The floating base, link 0: its wrench balance (6) in column 0.
    if let Some(fb) = style::base_factor(g) {
        let name = robot
            .floating_base
            .as_ref()
            .map_or("", |f| f.body.name.as_str());
        let at = lay.factor_pos(n)[1];
        let f = sc.add_node(Node {
            id: format!("f{}", fb.0),
            x: at.0,
            y: at.1,
            shape: Shape::Dot,
            label: String::new(),
            fill: "#000000",
            stroke: "#000000",
            class: "factor",
            title: format!("(6) wrench balance of the floating base \"{name}\" (link 0)"),
        });
        for (v, _) in gr.factor_blocks(fb) {
            sc.edges.push(factor_edge(f, vars[v.0]));
        }
        for t in [base, base_wrench] {
            if t != usize::MAX {
                sc.edges.push(known_edge(f, t));
            }
        }
    }
    legend_kinds(&mut sc, g, opts.show_known);
    sc
}

/// The intermediate graphs of the elimination game: after step `k`, the factors still live
/// (original ones not yet gathered and those produced so far), the variables (eliminated ones
/// hollow) and the conditionals produced so far as arrows parent → frontal.
pub(crate) fn step_scenes(p: &DynamicsPlan) -> Vec<(String, Scene)> {
    let order = p.plan().ordering().as_slice();
    (1..=order.len())
        .map(|after| {
            let (kind, i) = p.dynamics_graph().var_info(order[after - 1]);
            let name = format!(
                "step{:02}_{}",
                after,
                style::var_id_of(p.dynamics_graph(), kind, i)
            );
            (name, step_scene(p, after, true))
        })
        .collect()
}

/// The graph after `after` elimination steps (0: before any): live factors, variables
/// (eliminated ones hollow) and, with `conditionals`, the first `after` conditionals as arrows.
pub(crate) fn step_scene(p: &DynamicsPlan, after: usize, conditionals: bool) -> Scene {
    let g = p.dynamics_graph();
    let plan = p.plan();
    let gr = g.graph();
    let lay = Layout::new(g);
    let (born, died) = lifetimes(p);
    let order = plan.ordering().as_slice();
    let after = after.min(order.len());
    let mut eliminated = vec![false; gr.num_variables()];
    for &x in &order[..after] {
        eliminated[x.0] = true;
    }
    let what = if conditionals {
        "remaining factors and the Bayes net so far"
    } else {
        "the factor graph still to eliminate"
    };
    let subtitle = if after == 0 {
        format!("before elimination: {what}")
    } else {
        let (kind, i) = g.var_info(order[after - 1]);
        format!(
            "after eliminating {} by {}: {what}",
            style::label_of(g, kind, i),
            plan.steps()[after - 1].method.name()
        )
    };
    let mut sc = Scene {
        title: format!(
            "Elimination of \"{}\" ({}, ordering {}): step {} of {}",
            g.robot().name,
            g.problem_name(),
            p.ordering_name(),
            after,
            order.len()
        ),
        subtitle,
        ..Scene::default()
    };
    let vars = add_variables(&mut sc, g, &lay, &eliminated);
    if conditionals {
        for c in &plan.conditionals()[..after] {
            for &par in &c.parents {
                sc.edges
                    .push(crate::net_edges::edge(g, &vars, par, c.frontal));
            }
        }
    }
    // Live factors, where the explain report draws them.
    let places = factor_places(p, &sc, &vars, &lay);
    for (f, info) in plan.factors().iter().enumerate() {
        if born[f] > after || died[f] <= after {
            continue;
        }
        let Some(pos) = places[f] else { continue };
        let node = sc.add_node(factor_node(p, f, pos));
        for &v in &info.vars {
            sc.edges.push(factor_edge(node, vars[v.0]));
        }
    }
    legend_kinds(&mut sc, g, false);
    if conditionals {
        sc.legend
            .push(("forward pass".into(), style::FORWARD, LegendKind::Arrow));
        sc.legend
            .push(("backward pass".into(), style::BACKWARD, LegendKind::Arrow));
    }
    sc
}

/// Every step of the elimination game in one picture, for the explain report's step slider:
/// all variables (each with `data-elim="s"`, the step that eliminates it, 1-based) and every
/// factor of the plan, original or produced, with its edges (each with `data-born="b"
/// data-died="d"`: live after steps `b ≤ k < d`). The picture after step `k`
/// ([`step_scene`] without conditionals) is this one with the factors not live at `k` removed
/// and the variables with `s ≤ k` hollow (the places are [`factor_places`], shared by both).
/// A factor updated in place at its old place shares the edges of the factor it updates: one
/// edge per (run of updates, variable), with the run's span. One picture instead of one per
/// step, and edges per run instead of per factor: linear in the graph's size, quadratic for a
/// dense mass matrix (CRBA), whose n²/2 entries are live at once.
pub(crate) fn elimination_scene(p: &DynamicsPlan) -> Scene {
    let g = p.dynamics_graph();
    let plan = p.plan();
    let lay = Layout::new(g);
    let order = plan.ordering().as_slice();
    let (born, died) = lifetimes(p);
    let mut sc = Scene {
        title: format!(
            "Elimination of \"{}\" ({}, ordering {})",
            g.robot().name,
            g.problem_name(),
            p.ordering_name()
        ),
        subtitle: "the factor graph still to eliminate".into(),
        ..Scene::default()
    };
    let vars = add_variables(&mut sc, g, &lay, &[]);
    for (k, &x) in order.iter().enumerate() {
        sc.node_data
            .push((vars[x.0], format!(" data-elim=\"{}\"", k + 1)));
    }
    let pos = factor_places(p, &sc, &vars, &lay);
    // A factor updated in place that keeps its place (see `factor_places`) keeps the edges
    // to the variables it keeps, drawn once for the whole run: (root factor, variable) → edge,
    // and each edge's (born, died). One edge per factor and step made the picture of CRBA's
    // dense mass-matrix rows cubic in the links (849,394 edges, 125 MB for a 100-link chain).
    let mut root: Vec<usize> = (0..plan.factors().len()).collect();
    let mut runs: std::collections::HashMap<(usize, usize), usize> = Default::default();
    let mut spans: Vec<(usize, usize)> = Vec::new();
    for (f, info) in plan.factors().iter().enumerate() {
        let Some(at) = pos[f] else { continue };
        if let Some(src) = continues(p, f).filter(|&src| pos[src] == pos[f]) {
            root[f] = root[src];
        }
        if info.vars.is_empty() || born[f] >= died[f] {
            continue;
        }
        let span = format!(" data-born=\"{}\" data-died=\"{}\"", born[f], died[f]);
        let node = sc.add_node(factor_node(p, f, at));
        sc.node_data.push((node, span));
        for &v in &info.vars {
            match runs.get(&(root[f], v.0)) {
                Some(&e) if spans[e].1 == born[f] => spans[e].1 = died[f],
                _ => {
                    runs.insert((root[f], v.0), sc.edges.len());
                    spans.push((born[f], died[f]));
                    sc.edges.push(factor_edge(node, vars[v.0]));
                }
            }
        }
    }
    sc.edge_data = (spans.iter().enumerate())
        .map(|(e, (b, d))| (e, format!(" data-born=\"{b}\" data-died=\"{d}\"")))
        .collect();
    legend_kinds(&mut sc, g, false);
    sc
}

/// The edge between factor node `from` and variable node `to`.
/// The dashed edge from a factor to a known quantity's square.
fn known_edge(from: usize, to: usize) -> crate::scene::Edge {
    crate::scene::Edge {
        from,
        to,
        directed: false,
        color: "#888888",
        class: "known-edge",
        dashed: true,
    }
}

fn factor_edge(from: usize, to: usize) -> crate::scene::Edge {
    crate::scene::Edge {
        from,
        to,
        directed: false,
        color: EDGE,
        class: "factor-edge",
        dashed: false,
    }
}

/// The dot of plan factor `f` at `at`: black if original, grey if produced.
fn factor_node(p: &DynamicsPlan, f: usize, at: P) -> Node {
    let g = p.dynamics_graph();
    let info = &p.plan().factors()[f];
    let original = f < g.graph().num_factors();
    Node {
        id: format!("f{f}"),
        x: at.0,
        y: at.1,
        shape: Shape::Dot,
        label: String::new(),
        fill: if original { "#000000" } else { "#6b6b6b" },
        stroke: "#000000",
        class: "factor",
        title: format!(
            "{} factor on {} ({} rows{})",
            if original { "original" } else { "new" },
            var_list(g, &info.vars),
            info.rows,
            match info.origin {
                FactorOrigin::Step(s) => format!(", from step {}", s + 1),
                FactorOrigin::Original(_) => String::new(),
            }
        ),
    }
}

/// Variable labels joined by commas, a run of three or more of one kind with consecutive
/// indices (rising or falling) written as its first and last (`q̈₂–q̈₉₉`, `q̈₉₄–q̈₁`): the rows of a dense mass matrix listed
/// in full made the explain report's titles cubic in the links.
fn var_list(g: &DynamicsGraph, fvars: &[VarId]) -> String {
    // (kind, shown number): the floating base is 0, never part of a run of its kind.
    let info: Vec<(VarKind, usize)> = (fvars.iter())
        .map(|&v| {
            let (k, i) = g.var_info(v);
            (k, style::number(g, k, i))
        })
        .collect();
    let lab = |k: VarKind, num: usize| format!("{}{}", style::symbol(k), style::sub(num));
    let mut out = String::new();
    let mut a = 0;
    while a < info.len() {
        let next = |b: usize, up: bool| {
            b < info.len()
                && info[b].0 == info[a].0
                && Some(info[b].1)
                    == if up {
                        info[b - 1].1.checked_add(1)
                    } else {
                        info[b - 1].1.checked_sub(1)
                    }
        };
        let up = next(a + 1, true);
        let mut b = a + 1;
        while next(b, up) {
            b += 1;
        }
        let part = match b - a {
            1 => lab(info[a].0, info[a].1),
            2 => format!(
                "{}, {}",
                lab(info[a].0, info[a].1),
                lab(info[a].0, info[a + 1].1)
            ),
            _ => format!(
                "{}–{}",
                lab(info[a].0, info[a].1),
                lab(info[a].0, info[b - 1].1)
            ),
        };
        if a > 0 {
            out.push_str(", ");
        }
        out.push_str(&part);
        a = b;
    }
    out
}

/// The steps after which each plan factor is live: `born[f] ≤ k < died[f]` (an original
/// factor is born at 0, one produced by step `s` (0-based) at `s + 1`; one never gathered dies
/// at `n + 1`).
fn lifetimes(p: &DynamicsPlan) -> (Vec<usize>, Vec<usize>) {
    let plan = p.plan();
    let nf = plan.factors().len();
    let mut born = vec![0usize; nf];
    let mut died = vec![plan.ordering().as_slice().len() + 1; nf];
    for (f, info) in plan.factors().iter().enumerate() {
        if let FactorOrigin::Step(s) = info.origin {
            born[f] = s + 1;
        }
    }
    for (k, st) in plan.steps().iter().enumerate() {
        for &f in &st.gathered {
            died[f] = died[f].min(k + 1);
        }
    }
    (born, died)
}

/// The factor that plan factor `f` updates in place: `f` is produced by a substitution or LU
/// step from one other gathered factor and the step's pivot (`derived_from == [src, pivot]`).
fn continues(p: &DynamicsPlan, f: usize) -> Option<usize> {
    let plan = p.plan();
    let info = &plan.factors()[f];
    let FactorOrigin::Step(k) = info.origin else {
        return None;
    };
    let (PivotMethod::Substitution { factor: pivot, .. } | PivotMethod::DenseLu { factor: pivot }) =
        plan.steps()[k].method
    else {
        return None;
    };
    match info.derived_from[..] {
        [src, q] if q == pivot && src != pivot => Some(src),
        _ => None,
    }
}

/// Where every plan factor is drawn (`None`: no variables): original factors where designed;
/// a produced factor clear of the factors live when it appears (those of lower index), near
/// the centre of its variables ([`centre`]). A factor updated in place ([`continues`]) stays
/// where the factor it updates is while its centre has moved by at most a quarter of its
/// reach (or half a column) since that place was chosen: its edges are then drawn once for
/// the whole run. Moved at every step, CRBA's dense rows made the explain report cubic in
/// the links; moved never, a row that loses variables one by one ends far from the rest.
/// `sc` holds the variables (`vars`: their node indices).
fn factor_places(p: &DynamicsPlan, sc: &Scene, vars: &[usize], lay: &Layout) -> Vec<Option<P>> {
    let g = p.dynamics_graph();
    let plan = p.plan();
    let (born, died) = lifetimes(p);
    let nf = plan.factors().len();
    let norig = g.graph().num_factors();
    let mut pos = vec![None; nf];
    // The centre of its variables when a produced factor's place was chosen.
    let mut anchor = vec![(0.0, 0.0); nf];
    for i in 0..g.robot().dof() {
        let fids = g.factors_of(i);
        let at = lay.factor_pos(i);
        for k in 0..3 {
            pos[fids[k].0] = Some(at[k]);
            anchor[fids[k].0] = centre(sc, &plan.factors()[fids[k].0].vars, vars).0;
        }
    }
    if let Some(fb) = style::base_factor(g) {
        pos[fb.0] = Some(lay.factor_pos(g.robot().dof())[1]);
        anchor[fb.0] = centre(sc, &plan.factors()[fb.0].vars, vars).0;
    }
    let mut live: Vec<usize> = (0..norig).collect();
    let mut f = norig;
    for step in 1..=plan.ordering().as_slice().len() {
        live.retain(|&h| died[h] > step);
        while f < nf && born[f] == step {
            let fvars = &plan.factors()[f].vars;
            if !fvars.is_empty() {
                let (c, reach) = centre(sc, fvars, vars);
                let kept = continues(p, f).and_then(|src| {
                    let moved = (c.0 - anchor[src].0).hypot(c.1 - anchor[src].1);
                    let at = pos[src]?;
                    (moved <= (0.25 * reach).max(0.5 * CW)).then_some((at, anchor[src]))
                });
                (pos[f], anchor[f]) = match kept {
                    Some((at, a)) => (Some(at), a),
                    None => {
                        let dots: Vec<P> = live.iter().filter_map(|&h| pos[h]).collect();
                        (Some(free_spot(sc, &dots, fvars, vars)), c)
                    }
                };
                live.push(f);
            }
            f += 1;
        }
    }
    pos
}

/// The mean position of variables `fvars` and the largest distance of one from it.
fn centre(sc: &Scene, fvars: &[VarId], vars: &[usize]) -> (P, f64) {
    let pts: Vec<P> = (fvars.iter())
        .map(|v| (sc.nodes[vars[v.0]].x, sc.nodes[vars[v.0]].y))
        .collect();
    let m = pts.len().max(1) as f64;
    let c = (
        pts.iter().map(|p| p.0).sum::<f64>() / m,
        pts.iter().map(|p| p.1).sum::<f64>() / m,
    );
    let reach = (pts.iter()).fold(0.0f64, |r, p| r.max((p.0 - c.0).hypot(p.1 - c.1)));
    (c, reach)
}

/// A place for a produced factor: between its variables (a single-variable factor sits up and
/// to the right of it), moved until it is clear of nodes and other factors.
fn free_spot(sc: &Scene, dots: &[(f64, f64)], fvars: &[VarId], vars: &[usize]) -> (f64, f64) {
    let mut c = centre(sc, fvars, vars).0;
    if fvars.len() == 1 {
        c = (c.0 + 0.32 * CW, c.1 - 0.32 * RH);
    }
    let clear = |p: (f64, f64)| {
        sc.nodes
            .iter()
            .all(|n| (n.x - p.0).hypot(n.y - p.1) > R_CIRCLE + 12.0)
            && dots.iter().all(|d| (d.0 - p.0).hypot(d.1 - p.1) > 16.0)
    };
    if clear(c) {
        return c;
    }
    for r in 1..40 {
        let rad = r as f64 * 7.0;
        for a in 0..12 {
            let t = a as f64 * std::f64::consts::PI / 6.0 + r as f64 * 0.3;
            let p = (c.0 + rad * t.cos(), c.1 + rad * t.sin() * 0.7);
            if clear(p) {
                return p;
            }
        }
    }
    c
}
