//! The factor graph of a closed-loop mechanism (paper Fig. 12): the spanning tree drawn as for
//! trees (one column per link, rows τ, F, V̇, q̈, factors (5)–(7) as black dots) plus, per
//! loop-closing joint, a column with its loop wrench `Floop`, its `q̈`/`τ` if unknown, the
//! closure (acceleration) factor on the V̇ row linking the V̇ of both sides, the loop torque
//! factor between τ and F, and for a planar loop the planar wrench factor (hollow, labelled
//! "planar") under `Floop`.
//!
//! **Layout.** With one loop, the tree is laid out as a ring: the common ancestors, then the
//! path down to the parent-side body, the loop column, and the path from the child-side body
//! back up to the base (right to left, its factors mirrored), so that the loop joint sits
//! between the two bodies it joins. Bodies off the loop follow. With several loops, the tree
//! keeps its depth-first layout and the loop columns come after it.
//!
//! Every factor's equation is the graph's own record ([`DynamicsGraph::factor_role`]),
//! not a guess from its structure.

use crate::factor_graph::{kind_name, EDGE};
use crate::scene::{Edge, LegendKind, Node, Scene, Shape};
use crate::style::{self, Layout, CW, RH};
use fgdyn_dynamics::{DynamicsGraph, DynamicsPlan, FactorRole, TreeJoint, VarKind};
use fgdyn_elim::{FactorId, VarId};

/// Colour of the loop factors and their edges.
pub(crate) const LOOP: &str = "#c2185b";

/// What a graph variable is.
#[derive(Clone, Copy, Debug, PartialEq)]
enum V {
    /// Tree variable (kind, 0-based joint/body index).
    Tree(VarKind, usize),
    /// Loop variable (kind: Wrench = Floop, Qdd, Tau) of loop k.
    Loop(VarKind, usize),
    /// The floating base, link 0: `V̇₀` (TwistAccel) or `F₀` (Wrench).
    Base(VarKind),
    /// `μ₀`, the multiplier of the floating base's equations (minimum-norm contact wrenches).
    Mu,
}

/// What a graph factor is.
#[derive(Clone, Copy, Debug, PartialEq)]
enum F {
    Accel(usize),
    Wrench(usize),
    Torque(usize),
    Closure(usize),
    LoopTorque(usize),
    Planar(usize),
    /// Soft `τ = 0` of redundant actuation, on variable v.
    Soft(VarId),
    /// Eq. (6) of the floating base (link 0).
    BaseWrench,
    /// The minimum-norm contact wrench factor of world-fixed loop k.
    ContactMinNorm(usize),
}

fn classify_vars(g: &DynamicsGraph) -> Vec<V> {
    let gr = g.graph();
    let n = g.robot().dof();
    let mut out = vec![V::Tree(VarKind::Qdd, usize::MAX); gr.num_variables()];
    let (vd, w) = (g.twist_accel_vars(), g.wrench_vars());
    for i in 0..n {
        out[vd[i].0] = V::Tree(VarKind::TwistAccel, i);
        out[w[i].0] = V::Tree(VarKind::Wrench, i);
        if let Some(v) = gr.var(&format!("qdd[{}]", i + 1)) {
            out[v.0] = V::Tree(VarKind::Qdd, i);
        }
        if let Some(v) = gr.var(&format!("tau[{}]", i + 1)) {
            out[v.0] = V::Tree(VarKind::Tau, i);
        }
    }
    for (v, slot) in out.iter_mut().enumerate() {
        match g.var_info(VarId(v)) {
            (kind @ (VarKind::TwistAccel | VarKind::Wrench), i) if i >= n => *slot = V::Base(kind),
            (VarKind::ContactMultiplier, _) => *slot = V::Mu,
            _ => {}
        }
    }
    for k in 0..g.loop_specs().count() {
        let (fl, q, t) = g.loop_vars(k);
        out[fl.0] = V::Loop(VarKind::Wrench, k);
        if let Some(q) = q {
            out[q.0] = V::Loop(VarKind::Qdd, k);
        }
        if let Some(t) = t {
            out[t.0] = V::Loop(VarKind::Tau, k);
        }
    }
    out
}

/// The factor's equation, as the graph records it ([`DynamicsGraph::factor_role`]).
fn classify_factor(g: &DynamicsGraph, _vars: &[V], f: FactorId) -> F {
    match g.factor_role(f) {
        FactorRole::Wrench(i) if i >= g.robot().dof() => F::BaseWrench,
        FactorRole::Accel(i) => F::Accel(i),
        FactorRole::Wrench(i) => F::Wrench(i),
        FactorRole::Torque(i) => F::Torque(i),
        FactorRole::Closure(k) => F::Closure(k),
        FactorRole::LoopTorque(k) => F::LoopTorque(k),
        FactorRole::Planar(k) => F::Planar(k),
        FactorRole::MinNorm(v) => F::Soft(v),
        FactorRole::ContactMinNorm(k) => F::ContactMinNorm(k),
    }
}

/// Columns (x positions) of the tree bodies and the loops, and the direction (−1/+1) of every
/// body's parent.
struct LoopLayout {
    x: Vec<f64>,
    dir: Vec<f64>,
    loop_x: Vec<f64>,
}

fn path_from_root(g: &DynamicsGraph, b: Option<usize>) -> Vec<usize> {
    let mut v = Vec::new();
    let mut cur = b;
    while let Some(i) = cur {
        v.push(i);
        cur = g.robot().joints[i].parent;
    }
    v.reverse();
    v
}

fn layout(g: &DynamicsGraph) -> LoopLayout {
    let robot = g.robot();
    let n = robot.dof();
    let specs: Vec<_> = g.loop_specs().collect();
    let tree = Layout::from_robot(robot);
    if !specs.is_empty() && specs.iter().all(|s| s.is_world_fixed()) {
        return contact_layout(&tree, &specs, n);
    }
    if specs.len() != 1 {
        let last = tree.col.iter().copied().max().unwrap_or(0);
        return LoopLayout {
            x: tree.col.iter().map(|&c| c as f64 * CW).collect(),
            dir: vec![-1.0; n],
            loop_x: (0..specs.len())
                .map(|k| (last + 1 + k) as f64 * CW)
                .collect(),
        };
    }
    let (pa, pb) = (
        path_from_root(g, specs[0].parent),
        path_from_root(g, specs[0].child),
    );
    let common = pa.iter().zip(&pb).take_while(|(a, b)| a == b).count();
    let mut order: Vec<usize> = pa.clone();
    let loop_col = order.len() + 1;
    let right: Vec<usize> = pb[common..].iter().rev().copied().collect();
    order.extend(&right);
    // Bodies off the loop, in the tree's depth-first order.
    let mut rest: Vec<usize> = (0..n).filter(|i| !order.contains(i)).collect();
    rest.sort_by_key(|&i| tree.col[i]);
    order.extend(rest);
    let mut col = vec![0usize; n];
    for (k, &i) in order.iter().enumerate() {
        col[i] = if k + 1 >= loop_col { k + 2 } else { k + 1 };
    }
    let dir = (0..n)
        .map(|i| match robot.joints[i].parent {
            Some(p) if col[p] > col[i] => 1.0,
            Some(_) => -1.0,
            None if right.contains(&i) => 1.0,
            None => -1.0,
        })
        .collect();
    LoopLayout {
        x: col.iter().map(|&c| c as f64 * CW).collect(),
        dir,
        loop_x: vec![loop_col as f64 * CW],
    }
}

/// Rigid contacts (loops to the world): the tree's depth-first columns, each contact's column
/// right after the body it holds (its closure beside the body's V̇, its force beside the body's
/// wrench factor), the world below it.
fn contact_layout(tree: &Layout, specs: &[&fgdyn_dynamics::LoopSpec], n: usize) -> LoopLayout {
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by_key(|&i| tree.col[i]);
    let (mut col, mut loop_col) = (vec![0usize; n], vec![usize::MAX; specs.len()]);
    let mut next = 1;
    for i in order {
        col[i] = next;
        next += 1;
        for (k, s) in specs.iter().enumerate() {
            if s.child.or(s.parent) == Some(i) {
                loop_col[k] = next;
                next += 1;
            }
        }
    }
    for c in loop_col.iter_mut().filter(|c| **c == usize::MAX) {
        *c = next;
        next += 1;
    }
    LoopLayout {
        x: col.iter().map(|&c| c as f64 * CW).collect(),
        dir: vec![-1.0; n],
        loop_x: loop_col.iter().map(|&c| c as f64 * CW).collect(),
    }
}

/// Where `μ₀` is drawn: above the base column (its factors' row is [`MU_FACTOR_ROW`]).
const MU_ROW: f64 = -0.9;
const MU_FACTOR_ROW: f64 = -0.45;
/// The row of the world (ground) box of a contact.
const GROUND_ROW: f64 = 3.0;

fn problem_name(g: &DynamicsGraph) -> &'static str {
    let j = &g.problem().joints;
    if j.iter().all(|&t| t == TreeJoint::Free) {
        "forward dynamics"
    } else if j.iter().all(|&t| t != TreeJoint::Free) {
        "inverse dynamics"
    } else {
        "hybrid dynamics"
    }
}

fn loop_label(kind: VarKind, k: usize) -> String {
    format!("{}\u{2097}{}", style::symbol(kind), style::sub(k + 1))
}

/// The scene of a closed-loop factor graph.
pub(crate) fn scene(g: &DynamicsGraph) -> Scene {
    scene_parts(g).0
}

/// An original factor's node in a scene and the range of its edges.
type FactorNode = (usize, std::ops::Range<usize>);

/// The loop factor graph scene, the node of every variable, and per original factor its node
/// and the range of its edges.
fn scene_parts(g: &DynamicsGraph) -> (Scene, Vec<usize>, Vec<FactorNode>) {
    let robot = g.robot();
    let gr = g.graph();
    let specs: Vec<_> = g.loop_specs().cloned().collect();
    let lay = layout(g);
    let vars = classify_vars(g);
    let planar = (0..specs.len())
        .filter(|&k| g.loop_plane(k).is_some())
        .count();
    let all_contacts = specs.iter().all(|s| s.is_world_fixed());
    let mut sc = Scene {
        title: format!(
            "Factor graph of \"{}\" ({}) {}",
            robot.name,
            problem_name(g),
            loops_phrase(g)
        ),
        subtitle: match all_contacts {
            true => format!(
                "{} variables, {} factors: tree eqs. 5–7{}, and per contact its force and a \
                 closure to the world{} (q and q̇ given)",
                gr.num_variables(),
                gr.num_factors(),
                if robot.floating_base.is_some() {
                    " with the floating base as link 0"
                } else {
                    ""
                },
                if vars.contains(&V::Mu) {
                    " or a minimum-norm factor on μ₀"
                } else {
                    ""
                }
            ),
            false => format!(
                "{} variables, {} factors: tree eqs. 5–7, and per loop joint a closure, a loop \
                 torque{} factor (q and q̇ given)",
                gr.num_variables(),
                gr.num_factors(),
                if planar > 0 {
                    " and a planar wrench"
                } else {
                    ""
                }
            ),
        },
        ..Scene::default()
    };
    let node_of = add_loop_variables(&mut sc, g, &lay, &vars, &[]);
    let mut factor_nodes = Vec::with_capacity(gr.num_factors());
    // Factors.
    for f in 0..gr.num_factors() {
        let fid = FactorId(f);
        let kind = classify_factor(g, &vars, fid);
        let fv: Vec<VarId> = gr.factor_blocks(fid).map(|(v, _)| v).collect();
        let at = |i: usize, k: usize| Layout::factor_pos_at(lay.x[i], lay.dir[i])[k];
        let tree_what = |k: usize, i: usize| match k {
            0 => format!("(5) twist acceleration of \"{}\"", robot.bodies[i].name),
            1 => format!("(6) wrench balance of \"{}\"", robot.bodies[i].name),
            _ => format!("(7) torque of joint \"{}\"", robot.joints[i].name),
        };
        let loop_y = |r: f64| r * RH;
        let base_name = robot
            .floating_base
            .as_ref()
            .map_or("", |b| b.body.name.as_str());
        let (pos, fill, stroke, class, label, title) = match kind {
            F::BaseWrench => (
                Layout::factor_pos_at(0.0, -1.0)[1],
                "#000000",
                "#000000",
                "factor",
                "",
                format!("(6) wrench balance of the floating base \"{base_name}\" (link 0)"),
            ),
            F::ContactMinNorm(k) => (
                (lay.loop_x[k], MU_FACTOR_ROW * RH),
                "#6b6b6b",
                "#6b6b6b",
                "factor soft contact-min-norm",
                "",
                format!(
                    "minimum-norm contact wrench factor of \"{}\": {} = S Ad(T)\u{1d40} \u{3bc}\u{2080} \
                     (soft, {} rows)",
                    specs[k].name,
                    loop_label(VarKind::LoopWrench, k),
                    gr.factor_rows(fid)
                ),
            ),
            F::Accel(i) => (
                at(i, 0),
                "#000000",
                "#000000",
                "factor",
                "",
                tree_what(0, i),
            ),
            F::Wrench(i) => (
                at(i, 1),
                "#000000",
                "#000000",
                "factor",
                "",
                tree_what(1, i),
            ),
            F::Torque(i) => (
                at(i, 2),
                "#000000",
                "#000000",
                "factor",
                "",
                tree_what(2, i),
            ),
            F::Closure(k) => (
                (lay.loop_x[k], loop_y(Layout::row(VarKind::TwistAccel))),
                LOOP,
                LOOP,
                "factor loop",
                "closure",
                format!(
                    "closure (acceleration) factor of loop joint \"{}\" ({} rows)",
                    specs[k].name,
                    gr.factor_rows(fid)
                ),
            ),
            F::LoopTorque(k) => (
                (lay.loop_x[k], loop_y(Layout::row(VarKind::Tau) + 0.5)),
                LOOP,
                LOOP,
                "factor loop",
                "",
                format!("torque factor of loop joint \"{}\"", specs[k].name),
            ),
            F::Planar(k) => (
                (lay.loop_x[k], loop_y(Layout::row(VarKind::Wrench) + 0.5)),
                "#ffffff",
                LOOP,
                "factor planar",
                "planar",
                format!(
                    "planar wrench factor of loop joint \"{}\": the {} out-of-plane components \
                     of its wrench are zero (paper Fig. 12)",
                    specs[k].name,
                    gr.factor_rows(fid)
                ),
            ),
            F::Soft(v) => {
                let n = &sc.nodes[node_of[v.0]];
                (
                    (n.x + 0.3 * CW, n.y + 0.25 * RH),
                    "#6b6b6b",
                    "#6b6b6b",
                    "factor soft",
                    "",
                    format!("soft factor {} = 0 (minimum norm)", gr.var_name(v)),
                )
            }
        };
        let is_loop = matches!(
            kind,
            F::Closure(_) | F::LoopTorque(_) | F::Planar(_) | F::ContactMinNorm(_)
        );
        let node = sc.add_node(Node {
            id: format!("f{f}"),
            x: pos.0,
            y: pos.1,
            shape: Shape::Dot,
            label: label.into(),
            fill,
            stroke,
            class,
            title,
        });
        let first_edge = sc.edges.len();
        for v in fv {
            if node_of[v.0] == usize::MAX {
                continue;
            }
            // Tree wrench factors meeting a loop wrench: that edge is a loop edge too.
            let loop_edge = is_loop || matches!(vars[v.0], V::Loop(..));
            sc.edges.push(Edge {
                from: node,
                to: node_of[v.0],
                directed: false,
                color: if loop_edge { LOOP } else { EDGE },
                class: if loop_edge {
                    "factor-edge loop"
                } else {
                    "factor-edge"
                },
                dashed: false,
            });
        }
        factor_nodes.push((node, first_edge..sc.edges.len()));
    }
    // The world side of every contact (world-fixed loop): a ground box under its column, a
    // dashed edge to its closure factor (or to its force when every q̈ is given and the closure
    // is left out).
    let closure_node: Vec<Option<usize>> = (0..specs.len())
        .map(|k| {
            (0..gr.num_factors())
                .find(
                    |&f| matches!(classify_factor(g, &vars, FactorId(f)), F::Closure(j) if j == k),
                )
                .map(|f| factor_nodes[f].0)
        })
        .collect();
    let mut grounds = 0;
    for (k, spec) in specs.iter().enumerate() {
        if !spec.is_world_fixed() {
            continue;
        }
        grounds += 1;
        let ground = sc.add_node(Node {
            id: format!("ground{}", k + 1),
            x: lay.loop_x[k],
            y: GROUND_ROW * RH,
            shape: Shape::Box(58.0),
            label: "world".into(),
            fill: "#eeeeee",
            stroke: "#555555",
            class: "ground",
            title: format!("the world (ground) side of \"{}\"", spec.name),
        });
        let to = closure_node[k].unwrap_or(node_of[g.loop_vars(k).0 .0]);
        sc.edges.push(Edge {
            from: ground,
            to,
            directed: false,
            color: "#888888",
            class: "ground-edge",
            dashed: true,
        });
    }
    // Legend.
    for kind in [
        VarKind::Tau,
        VarKind::Wrench,
        VarKind::TwistAccel,
        VarKind::Qdd,
    ] {
        if vars
            .iter()
            .any(|v| matches!(v, V::Tree(k, i) | V::Loop(k, i) if *k == kind && *i != usize::MAX))
        {
            sc.legend.push((
                format!("{} {}", style::symbol(kind), kind_name(kind)),
                style::colour(kind),
                LegendKind::Circle,
            ));
        }
    }
    if vars.contains(&V::Mu) {
        sc.legend.push((
            "μ contact multiplier".into(),
            style::colour(VarKind::ContactMultiplier),
            LegendKind::Circle,
        ));
    }
    sc.legend
        .push(("factor".into(), "#000000", LegendKind::Dot));
    if grounds > 0 {
        sc.legend
            .push(("world (contact)".into(), "#555555", LegendKind::Square));
    }
    sc.legend.push((
        format!(
            "loop factor{}",
            if planar > 0 {
                " (hollow: planar wrench)"
            } else {
                ""
            }
        ),
        LOOP,
        LegendKind::Dot,
    ));
    (sc, node_of, factor_nodes)
}

/// The loop factor graph with the steps of `p`'s elimination it lives (for the explain
/// report): every variable with `data-elim` (its step), every original factor and its edges with
/// `data-born="0"` and `data-died` (the step that gathers it). Factors produced by the
/// elimination are not drawn: the Bayes net beside it shows what they become.
pub(crate) fn elimination_scene(p: &DynamicsPlan) -> Scene {
    let g = p.dynamics_graph();
    let plan = p.plan();
    let (mut sc, node_of, factors) = scene_parts(g);
    let order = plan.ordering().as_slice();
    for (k, &x) in order.iter().enumerate() {
        if node_of[x.0] != usize::MAX {
            sc.node_data
                .push((node_of[x.0], format!(" data-elim=\"{}\"", k + 1)));
        }
    }
    let mut died = vec![order.len() + 1; factors.len()];
    for (k, st) in plan.steps().iter().enumerate() {
        for &f in &st.gathered {
            if f < died.len() {
                died[f] = died[f].min(k + 1);
            }
        }
    }
    for (f, (node, edges)) in factors.into_iter().enumerate() {
        let span = format!(" data-born=\"0\" data-died=\"{}\"", died[f]);
        sc.node_data.push((node, span.clone()));
        for e in edges {
            sc.edge_data.push((e, span.clone()));
        }
    }
    sc.title = format!(
        "Elimination of {}, ordering {}",
        loops_title(g),
        p.ordering_name()
    );
    sc.subtitle = "the factor graph still to eliminate (original factors)".into();
    sc
}

/// [`dag_scene`] with every frontal tagged `data-elim` and every edge `data-step` (its
/// conditional's step), for the explain report.
pub(crate) fn net_scene(p: &DynamicsPlan) -> Scene {
    let mut sc = dag_scene(p);
    let g = p.dynamics_graph();
    let vars = classify_vars(g);
    // dag_scene adds the variable nodes first, in variable order, then one edge per parent.
    let mut node = vec![usize::MAX; vars.len()];
    let mut next = 0;
    for (v, kind) in vars.iter().enumerate() {
        if !matches!(kind, V::Tree(_, i) if *i == usize::MAX) {
            node[v] = next;
            next += 1;
        }
    }
    let mut e = 0;
    for (k, c) in p.plan().conditionals().iter().enumerate() {
        if node[c.frontal.0] != usize::MAX {
            sc.node_data
                .push((node[c.frontal.0], format!(" data-elim=\"{}\"", k + 1)));
        }
        for _ in &c.parents {
            sc.edge_data.push((e, format!(" data-step=\"{}\"", k + 1)));
            e += 1;
        }
    }
    sc
}

/// The variable nodes of a loop graph (tree columns as for trees, one column per loop); the
/// node index of every variable. Variables with `pending[v]` are drawn hollow.
fn add_loop_variables(
    sc: &mut Scene,
    g: &DynamicsGraph,
    lay: &LoopLayout,
    vars: &[V],
    pending: &[bool],
) -> Vec<usize> {
    let robot = g.robot();
    let gr = g.graph();
    let specs: Vec<_> = g.loop_specs().collect();
    let mut node_of = vec![usize::MAX; gr.num_variables()];
    for v in 0..gr.num_variables() {
        let (x, kind, label, class, title) = match vars[v] {
            V::Tree(kind, i) if i != usize::MAX => (
                lay.x[i],
                kind,
                style::label(kind, i),
                "var",
                format!(
                    "{} ({} \"{}\", dim {})",
                    gr.var_name(VarId(v)),
                    if kind == VarKind::TwistAccel {
                        "link"
                    } else {
                        "joint"
                    },
                    if kind == VarKind::TwistAccel {
                        &robot.bodies[i].name
                    } else {
                        &robot.joints[i].name
                    },
                    gr.var_dim(VarId(v))
                ),
            ),
            V::Base(kind) => (
                0.0,
                kind,
                format!("{}{}", style::symbol(kind), style::sub(0)),
                "var base",
                format!(
                    "{} (floating base \"{}\", link 0, dim {})",
                    gr.var_name(VarId(v)),
                    robot
                        .floating_base
                        .as_ref()
                        .map_or("", |b| b.body.name.as_str()),
                    gr.var_dim(VarId(v))
                ),
            ),
            V::Mu => (
                0.0,
                VarKind::ContactMultiplier,
                format!(
                    "{}{}",
                    style::symbol(VarKind::ContactMultiplier),
                    style::sub(0)
                ),
                "var mu",
                format!(
                    "{} (multiplier of the floating base's equations: minimum-norm contact \
                     wrenches, dim {})",
                    gr.var_name(VarId(v)),
                    gr.var_dim(VarId(v))
                ),
            ),
            V::Loop(kind, k) => (
                lay.loop_x[k],
                kind,
                loop_label(kind, k),
                "var loop",
                format!(
                    "{} (loop joint \"{}\", dim {})",
                    gr.var_name(VarId(v)),
                    specs[k].name,
                    gr.var_dim(VarId(v))
                ),
            ),
            V::Tree(..) => continue,
        };
        let c = style::colour(kind);
        let y = match vars[v] {
            V::Mu => MU_ROW,
            _ => Layout::row(kind),
        } * RH;
        node_of[v] = sc.add_node(Node {
            id: gr.var_name(VarId(v)).replace(['[', ']', '_'], ""),
            x,
            y,
            shape: Shape::Circle,
            label,
            fill: if pending.get(v).copied().unwrap_or(false) {
                "#ffffff"
            } else {
                style::tint(c)
            },
            stroke: c,
            class,
            title,
        });
    }
    node_of
}

/// The short label of a loop-graph variable (`V̇₂`, `Fₗ₁`, ...).
fn var_label(vars: &[V], v: VarId) -> String {
    match vars[v.0] {
        V::Tree(kind, i) => style::label(kind, i),
        V::Loop(kind, k) => loop_label(kind, k),
        V::Base(kind) => format!("{}{}", style::symbol(kind), style::sub(0)),
        V::Mu => format!(
            "{}{}",
            style::symbol(VarKind::ContactMultiplier),
            style::sub(0)
        ),
    }
}

fn var_kind(vars: &[V], v: VarId) -> VarKind {
    match vars[v.0] {
        V::Tree(kind, _) | V::Loop(kind, _) | V::Base(kind) => kind,
        V::Mu => VarKind::ContactMultiplier,
    }
}

fn loops_title(g: &DynamicsGraph) -> String {
    format!(
        "\"{}\": {} {}",
        g.robot().name,
        problem_name(g),
        loops_phrase(g)
    )
}

/// `with 2 closed loops (a, b)`, `with 4 rigid contacts (..)`, a floating base named first.
fn loops_phrase(g: &DynamicsGraph) -> String {
    let specs: Vec<_> = g.loop_specs().collect();
    let contacts = specs.iter().filter(|s| s.is_world_fixed()).count();
    let what = match contacts == specs.len() {
        true => "rigid contact",
        false => "closed loop",
    };
    let names: Vec<&str> = specs.iter().map(|s| s.name.as_str()).collect();
    format!(
        "{}with {} {what}{} ({})",
        if g.robot().floating_base.is_some() {
            "of a floating base "
        } else {
            ""
        },
        names.len(),
        if names.len() == 1 { "" } else { "s" },
        names.join(", ")
    )
}

/// The Bayes net of a closed-loop elimination on the loop graph's layout, edges parent →
/// frontal: forward pass (between V̇/q̈ variables, loop q̈ included) and backward pass.
pub(crate) fn dag_scene(p: &DynamicsPlan) -> Scene {
    let g = p.dynamics_graph();
    let plan = p.plan();
    let n_edges: usize = plan.conditionals().iter().map(|c| c.parents.len()).sum();
    let mut sc = Scene {
        title: format!(
            "Bayes net of {}, ordering {}",
            loops_title(g),
            p.ordering_name()
        ),
        subtitle: format!(
            "{} conditionals, {} edges parent → frontal, fill-in {}, {} flops",
            plan.conditionals().len(),
            n_edges,
            plan.fill_in(),
            plan.flops()
        ),
        ..Scene::default()
    };
    let lay = layout(g);
    let vars = classify_vars(g);
    let node_of = add_loop_variables(&mut sc, g, &lay, &vars, &[]);
    for c in plan.conditionals() {
        for &par in &c.parents {
            let forward = style::is_motion(var_kind(&vars, par))
                && style::is_motion(var_kind(&vars, c.frontal));
            let pass = if forward {
                crate::Pass::Forward
            } else {
                crate::Pass::Backward
            };
            sc.edges.push(crate::dag::pass_edge(
                node_of[par.0],
                node_of[c.frontal.0],
                pass,
            ));
        }
    }
    crate::dag::pass_legend(&mut sc);
    sc
}

/// The Bayes tree of a closed-loop elimination.
pub(crate) fn tree_scene(p: &DynamicsPlan) -> Scene {
    let g = p.dynamics_graph();
    let vars = classify_vars(g);
    let title = format!(
        "Bayes tree of {}, ordering {}",
        loops_title(g),
        p.ordering_name()
    );
    crate::tree::scene_of(title, p.plan().bayes_tree(), &|v| var_label(&vars, v))
}

/// The matrix view of a closed-loop plan: tree factors by equation, loop factors by name.
pub(crate) fn matrix_view(p: &DynamicsPlan) -> crate::matrix::View<'_> {
    let g = p.dynamics_graph();
    let vars = classify_vars(g);
    let factors: Vec<String> = (0..g.graph().num_factors())
        .map(|f| {
            let s = |i: usize| style::sub(i + 1);
            match classify_factor(g, &vars, FactorId(f)) {
                F::Accel(i) => format!("(5) accel{}", s(i)),
                F::Wrench(i) => format!("(6) wrench{}", s(i)),
                F::Torque(i) => format!("(7) torque{}", s(i)),
                F::Closure(k) => format!("closure\u{2097}{}", s(k)),
                F::LoopTorque(k) => format!("torque\u{2097}{}", s(k)),
                F::Planar(k) => format!("planar\u{2097}{}", s(k)),
                F::Soft(v) => format!("soft {} = 0", var_label(&vars, v)),
                F::BaseWrench => format!("(6) wrench{}", style::sub(0)),
                F::ContactMinNorm(k) => format!("min-norm\u{2097}{}", s(k)),
            }
        })
        .collect();
    let title = loops_title(g);
    let (robot, problem) = match title.split_once(": ") {
        Some((r, rest)) => (r.trim_matches('"').to_string(), rest.to_string()),
        None => (g.robot().name.clone(), title.clone()),
    };
    let labels = vars.clone();
    crate::matrix::View {
        graph: g.graph(),
        plan: p.plan(),
        robot,
        problem,
        ordering: p.ordering_name().to_string(),
        var_label: Box::new(move |v| var_label(&labels, v)),
        var_kind: Box::new(move |v| var_kind(&vars, v)),
        factor_label: Box::new(move |f| factors[f.0].clone()),
    }
}

/// The back-substitution listing of a closed-loop plan: `x ← f(parents)` per conditional, in
/// reverse elimination order, forward pass (V̇/q̈ from V̇/q̈) and backward pass.
pub(crate) fn algorithm_listing(p: &DynamicsPlan) -> String {
    let g = p.dynamics_graph();
    let gr = g.graph();
    let plan = p.plan();
    let vars = classify_vars(g);
    let label = |v: VarId| var_label(&vars, v);
    let lines: Vec<crate::AlgorithmLine> = (0..plan.conditionals().len())
        .rev()
        .map(|k| {
            let c = &plan.conditionals()[k];
            let forward = style::is_motion(var_kind(&vars, c.frontal))
                && c.parents
                    .iter()
                    .all(|&v| style::is_motion(var_kind(&vars, v)));
            let pass = if forward {
                crate::Pass::Forward
            } else {
                crate::Pass::Backward
            };
            let text = crate::algorithm::generic_text(&label(c.frontal), &c.parents, &label);
            crate::algorithm::line(gr, c, &plan.steps()[k], pass, text)
        })
        .collect();
    crate::algorithm::listing_of(&loops_title(g), p.ordering_name(), plan, &lines)
}
