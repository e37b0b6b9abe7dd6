//! The loop factor graph's scene (Fig. 12): variables in the loop layout's columns, tree and
//! loop factors with their equations as titles, the world side of every contact, the legend;
//! and the same graph tagged with the steps of an elimination for the explain report.

use super::layout::{layout, LoopLayout, GROUND_ROW, MU_FACTOR_ROW, MU_ROW};
use super::{classify_vars, loop_label, loops_phrase, loops_title, problem_name, LOOP, V};
use crate::factor_graph::{kind_name, EDGE};
use crate::scene::{Edge, LegendKind, Node, Scene, Shape};
use crate::style::{self, Layout, CW, RH};
use fgdyn_dynamics::{DynamicsGraph, DynamicsPlan, FactorRole as F, VarKind};
use fgdyn_elim::{FactorId, VarId};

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
        let kind = g.factor_role(fid);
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
            F::Wrench(i) if i >= robot.dof() => (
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
            F::MinNorm(v) => {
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
                .find(|&f| matches!(g.factor_role(FactorId(f)), F::Closure(j) if j == k))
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

/// The variable nodes of a loop graph (tree columns as for trees, one column per loop); the
/// node index of every variable. Variables with `pending[v]` are drawn hollow.
pub(crate) fn add_loop_variables(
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
