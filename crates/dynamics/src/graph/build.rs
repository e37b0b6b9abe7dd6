//! Building the one dynamics factor graph: eqs. (5)–(7) for every tree joint, and for every
//! loop-closing joint its loop wrench, closure, torque and (planar loops) planar wrench factors
//! (see [`crate::loops`]). A tree is the case of no loops.

use super::{BaseVars, DynamicsGraph};
use crate::loops::{closure_rows, LoopVars};
use crate::{
    DynamicsError, FactorRole, Known, LoopProblem, LoopSpec, PlaneMode, TreeJoint, VarKind,
};
use fgdyn_elim::{BlockKind, ElimError, FactorKind, Graph, VarId};
use fgdyn_model::Robot;

impl DynamicsGraph {
    /// Builds the graph of eqs. (5)–(7) for `robot` with `known[j]` saying which of q̈_j, τ_j
    /// is given at each joint. A robot with loop-closing joints ([`Robot::loop_joints`]) gets
    /// them too, passive (`τ = 0` given); see [`DynamicsGraph::with_loops`] for other choices.
    /// With a floating base `known` has one entry per joint in `info` order, the root joint's
    /// first (its q̈ = the base acceleration, its τ = the wrench on the base), as
    /// `fgdyn_classic::hybrid_ff`.
    pub fn new(robot: &Robot, known: &[Known]) -> Result<DynamicsGraph, DynamicsError> {
        let root = usize::from(robot.floating_base.is_some());
        let n = robot.dof() + root;
        if known.len() != n {
            return Err(DynamicsError::Length {
                what: "known",
                got: known.len(),
                expected: n,
            });
        }
        let mut problem = LoopProblem::from_known(&known[root..]);
        if root == 1 {
            problem.root = LoopProblem::from_known(&known[..1]).joints[0];
        }
        Self::from_robot(robot, problem)
    }

    /// The graph for `robot` with its own loop-closing joints ([`Robot::loop_joints`], planes
    /// detected) and `problem` saying what is given at every joint, tree and loop.
    pub fn from_robot(robot: &Robot, problem: LoopProblem) -> Result<DynamicsGraph, DynamicsError> {
        Self::with_loops(robot, &model_loops(robot)?, problem)
    }

    /// The graph for `robot` (its own loop-closing joints included) held by rigid `contacts`:
    /// each a closure to the world ([`LoopSpec::contact`]) after the robot's loop joints, its
    /// `Floop` the wrench the world applies (output `loop_wrench`). With a floating base:
    /// the root τ-given (`τ_root = 0`, [`TreeJoint::Free`]) for forward dynamics with contacts
    /// (the exact solution of the KKT system), or both its q̈ and τ given
    /// ([`TreeJoint::Passive`]) for inverse dynamics with contacts (the minimum-norm contact
    /// wrenches `Σ |f|² + |m|²`, moments about the link origins, and the torques that follow).
    /// `problem.loops`, if not empty, gives the robot's loop joints only.
    pub fn with_contacts(
        robot: &Robot,
        contacts: &[fgdyn_model::Contact],
        mut problem: LoopProblem,
    ) -> Result<DynamicsGraph, DynamicsError> {
        let mut loops = model_loops(robot)?;
        if !problem.loops.is_empty() {
            problem.loops.resize(loops.len(), TreeJoint::Free);
            problem
                .loops
                .extend(contacts.iter().map(|_| TreeJoint::Free));
        }
        for c in contacts {
            loops.push(LoopSpec::contact(robot, c)?);
        }
        Self::with_loops(robot, &loops, problem)
    }

    /// The graph for `robot` (its spanning tree) closed by `loops`, with `problem` saying what
    /// is given at every joint: per tree joint, then per loop joint (see [`LoopProblem`]).
    pub fn with_loops(
        robot: &Robot,
        loops: &[LoopSpec],
        problem: LoopProblem,
    ) -> Result<DynamicsGraph, DynamicsError> {
        let n = robot.dof();
        if problem.joints.len() != n {
            return Err(DynamicsError::Length {
                what: "problem joints",
                got: problem.joints.len(),
                expected: n,
            });
        }
        if !problem.loops.is_empty() && problem.loops.len() != loops.len() {
            return Err(DynamicsError::Length {
                what: "problem loop joints",
                got: problem.loops.len(),
                expected: loops.len(),
            });
        }
        // Each loop joint's choice; a fixed loop joint has neither θ̈ nor τ.
        let modes: Vec<TreeJoint> = (0..loops.len())
            .map(|k| problem.loops.get(k).copied().unwrap_or(TreeJoint::Free))
            .collect();
        let floating = robot.floating_base.is_some();
        // The root joint of a floating base counts as 6 DoF of its choice.
        let root = |f: fn(TreeJoint) -> bool| if floating && f(problem.root) { 6 } else { 0 };
        let rows = closure_rows(robot, loops)?;
        let loop_dof = loops.iter().filter(|l| l.movable()).count();
        let closure: usize = rows.iter().map(|r| r.sel.len()).sum();
        let mobility = (n + loop_dof + root(|_| true)) as i64 - closure as i64;
        let loop_given = |k: usize, f: fn(TreeJoint) -> bool| loops[k].movable() && f(modes[k]);
        let given = problem.joints.iter().filter(|j| j.qdd_known()).count()
            + root(TreeJoint::qdd_known)
            + (0..loops.len())
                .filter(|&k| loop_given(k, TreeJoint::qdd_known))
                .count();
        let unknown_tau = problem.joints.iter().filter(|j| !j.tau_known()).count()
            + root(|m| !m.tau_known())
            + (0..loops.len())
                .filter(|&k| loop_given(k, |m| !m.tau_known()))
                .count();
        let needed = (given as i64).min(mobility.max(0)) as usize;
        if unknown_tau < needed {
            let names: Vec<String> = loops.iter().map(|l| format!("\"{}\"", l.name)).collect();
            return Err(DynamicsError::UnderActuated {
                loops: if names.is_empty() {
                    "none (a tree)".into()
                } else {
                    names.join(", ")
                },
                unknown: unknown_tau,
                given,
                needed,
                mobility,
            });
        }
        let redundant = unknown_tau > needed;
        // Rigid contacts (loops fixed to the world): with redundancy the minimum-norm contact
        // wrenches (soft factors on them), not torques; with every acceleration given their
        // closure rows only restate the given motion, so they are left out.
        let contacts = loops.iter().any(LoopSpec::is_world_fixed);
        let every_qdd_given = problem.joints.iter().all(|j| j.qdd_known())
            && (!floating || problem.root.qdd_known())
            && (0..loops.len()).all(|k| !loops[k].movable() || modes[k].qdd_known());

        // Variables, named after the paper with 1-based indices; the kind and index of each.
        let mut graph = Graph::new();
        let mut var_kind = Vec::new();
        // The floating base ("link 0", index n in `var_kind`): V̇_0 where the root's q̈ is not
        // given, F_0 (the wrench on the base through the root joint) where its τ is not given.
        let mut base_var = |g: &mut Graph, kind: VarKind, unknown: bool| {
            (floating && unknown).then(|| {
                var_kind.push((kind, n));
                g.add_variable(format!("{}[0]", kind.prefix()), 6)
            })
        };
        let base_twist_accel = base_var(&mut graph, VarKind::TwistAccel, !problem.root.qdd_known());
        let base_wrench = base_var(&mut graph, VarKind::Wrench, !problem.root.tau_known());
        let mut add = |g: &mut Graph, kind: VarKind, i: usize, dim: usize| {
            var_kind.push((kind, i));
            g.add_variable(format!("{}[{}]", kind.prefix(), i + 1), dim)
        };
        let (mut twist_accel, mut wrench) = (Vec::with_capacity(n), Vec::with_capacity(n));
        let (mut qdd, mut tau) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for (i, j) in problem.joints.iter().enumerate() {
            twist_accel.push(add(&mut graph, VarKind::TwistAccel, i, 6));
            wrench.push(add(&mut graph, VarKind::Wrench, i, 6));
            qdd.push((!j.qdd_known()).then(|| add(&mut graph, VarKind::Qdd, i, 1)));
            tau.push((!j.tau_known()).then(|| add(&mut graph, VarKind::Tau, i, 1)));
        }
        let mut loop_vars = Vec::with_capacity(loops.len());
        for (k, l) in loops.iter().enumerate() {
            // A point closure's wrench is a force (3, in C's axes; its moment about C is 0).
            let dim = if l.plane == PlaneMode::Point { 3 } else { 6 };
            let w = add(&mut graph, VarKind::LoopWrench, k, dim);
            let q =
                loop_given(k, |m| !m.qdd_known()).then(|| add(&mut graph, VarKind::LoopQdd, k, 1));
            let t =
                loop_given(k, |m| !m.tau_known()).then(|| add(&mut graph, VarKind::LoopTau, k, 1));
            loop_vars.push((w, q, t));
        }
        let err = |e: ElimError| DynamicsError::Elim {
            context: format!("building the graph of robot \"{}\"", robot.name),
            source: e,
        };
        let mut roles = Vec::new();
        let mut factor = |g: &mut Graph, role, kind, rows, blocks: &[(VarId, BlockKind)]| {
            roles.push(role);
            g.add_factor(kind, rows, blocks).map_err(err)
        };
        // Redundant actuation without contacts: the minimum-norm torques, `τ = 0` as a soft row
        // per unknown τ (with contacts the minimum norm is on the contact wrenches instead).
        let min_norm_tau = |t: Option<VarId>| {
            let t = t.filter(|_| redundant && !contacts)?;
            Some((FactorRole::MinNorm(t), [(t, BlockKind::Identity)]))
        };
        // Tree factors.
        let mut body_loops: Vec<Vec<(usize, usize, f64)>> = vec![Vec::new(); n];
        let (mut accel_factor, mut wrench_factor) = (Vec::new(), Vec::new());
        let (mut torque_factor, mut soft_tau) = (Vec::new(), Vec::new());
        use FactorKind::{Hard, Soft};
        for i in 0..n {
            // (5): V̇_i − Ad(T_{i,p}) V̇_p − A_i q̈_i = ad(V_i) A_i q̇_i
            let mut blocks = vec![(twist_accel[i], BlockKind::Identity)];
            match robot.joints[i].parent {
                Some(p) => blocks.push((twist_accel[p], BlockKind::Dense)),
                None => blocks.extend(base_twist_accel.map(|v| (v, BlockKind::Dense))),
            }
            blocks.extend(qdd[i].map(|v| (v, BlockKind::Dense)));
            accel_factor.push(factor(&mut graph, FactorRole::Accel(i), Hard, 6, &blocks)?);
            // (6): Σ_c Ad(T_{c,i})ᵀ F_c ± Σ_k Ad(T_{C_k,i})ᵀ Floop_k − F_i + G_i V̇_i = rhs
            let mut blocks = vec![(wrench[i], BlockKind::NegIdentity)];
            for &c in &robot.bodies[i].children {
                blocks.push((wrench[c], BlockKind::Dense));
            }
            for (k, l) in loops.iter().enumerate() {
                for (side, sign) in [(l.parent, 1.0), (l.child, -1.0)] {
                    if side == Some(i) {
                        body_loops[i].push((k, blocks.len(), sign));
                        blocks.push((loop_vars[k].0, BlockKind::Dense));
                    }
                }
            }
            blocks.push((twist_accel[i], BlockKind::Dense));
            wrench_factor.push(factor(&mut graph, FactorRole::Wrench(i), Hard, 6, &blocks)?);
            // (7): A_iᵀ F_i − τ_i = 0
            let mut blocks = vec![(wrench[i], BlockKind::Dense)];
            blocks.extend(tau[i].map(|t| (t, BlockKind::NegIdentity)));
            torque_factor.push(factor(&mut graph, FactorRole::Torque(i), Hard, 1, &blocks)?);
            if let Some((role, blocks)) = min_norm_tau(tau[i]) {
                soft_tau.push(factor(&mut graph, role, Soft, 1, &blocks)?);
            }
        }
        // (6) of the floating base: −F_0 + Σ_c Ad(T_{c,0})ᵀ F_c + G_0 V̇_0 = rhs (no parent).
        let base = match floating {
            false => None,
            true => {
                let mut blocks: Vec<_> = (base_wrench.iter())
                    .map(|&f| (f, BlockKind::NegIdentity))
                    .collect();
                blocks.extend(
                    robot
                        .base_children
                        .iter()
                        .map(|&c| (wrench[c], BlockKind::Dense)),
                );
                blocks.extend(base_twist_accel.map(|v| (v, BlockKind::Dense)));
                if blocks.is_empty() {
                    return Err(DynamicsError::Unsupported(format!(
                        "robot \"{}\": a floating base with no joint and both its q̈ and τ given",
                        robot.name
                    )));
                }
                let role = FactorRole::Wrench(n);
                Some(BaseVars {
                    twist_accel: base_twist_accel,
                    wrench: base_wrench,
                    factor: factor(&mut graph, role, Hard, 6, &blocks)?,
                })
            }
        };
        // Minimum-norm contact wrenches: λ_k = S_k Ad(T_{C_k,0}) μ, μ the multiplier of the
        // floating base's 6 equations (λ_k = 0 on a fixed base).
        let mut min_norm = (redundant && contacts).then(|| {
            let mu = floating.then(|| {
                var_kind.push((VarKind::ContactMultiplier, 0));
                graph.add_variable("mu[0]", 6)
            });
            (mu, Vec::new())
        });
        // Loop factors.
        let mut loop_data = Vec::with_capacity(loops.len());
        for (k, (l, r)) in loops.iter().zip(rows).enumerate() {
            let (w, q, t) = loop_vars[k];
            let mut blocks = Vec::new();
            blocks.extend(l.child.map(|b| (twist_accel[b], BlockKind::Dense)));
            blocks.extend(l.parent.map(|a| (twist_accel[a], BlockKind::Dense)));
            blocks.extend(q.map(|q| (q, BlockKind::Dense)));
            if blocks.is_empty() {
                return Err(DynamicsError::Loop {
                    name: l.name.clone(),
                    why: "a fixed joint between two world-fixed links".into(),
                });
            }
            let role = FactorRole::Closure(k);
            let closure = match l.is_world_fixed() && every_qdd_given {
                true => None,
                false => {
                    let f = factor(&mut graph, role, Hard, r.sel.len(), &blocks)?;
                    // Closure rows constrain the bodies' accelerations, which the wrench
                    // balances define: the LU pivot of the loop wrench, not of a body.
                    graph.mark_constraint(f, w);
                    Some(f)
                }
            };
            let torque = if l.movable() {
                let mut blocks = vec![(w, BlockKind::Dense)];
                blocks.extend(t.map(|t| (t, BlockKind::NegIdentity)));
                Some(factor(
                    &mut graph,
                    FactorRole::LoopTorque(k),
                    Hard,
                    1,
                    &blocks,
                )?)
            } else {
                None
            };
            if let Some((role, blocks)) = min_norm_tau(t) {
                soft_tau.push(factor(&mut graph, role, Soft, 1, &blocks)?);
            }
            if let (true, true, Some((mu, fs))) = (redundant, l.is_world_fixed(), &mut min_norm) {
                let role = FactorRole::ContactMinNorm(k);
                let mut blocks = vec![(w, BlockKind::Identity)];
                blocks.extend(mu.map(|m| (m, BlockKind::Dense)));
                let rows = graph.var_dim(w);
                fs.push((k, factor(&mut graph, role, Hard, rows, &blocks)?));
            }
            let planar = if r.perp.is_empty() {
                None
            } else {
                let blocks = [(w, BlockKind::Dense)];
                Some(factor(
                    &mut graph,
                    FactorRole::Planar(k),
                    Hard,
                    r.perp.len(),
                    &blocks,
                )?)
            };
            loop_data.push(LoopVars {
                spec: l.clone(),
                mode: modes[k],
                rows: r,
                wrench: w,
                qdd: q,
                tau: t,
                closure,
                torque,
                planar,
            });
        }
        // The tree problems' vocabulary: q̈ given or not (exact when no loops and every joint
        // has exactly one of q̈, τ given, see `is_tree_problem`).
        let known = (problem.joints.iter())
            .map(|j| {
                if j.qdd_known() {
                    Known::Qdd
                } else {
                    Known::Tau
                }
            })
            .collect();
        Ok(DynamicsGraph {
            robot: robot.clone(),
            known,
            problem: LoopProblem {
                loops: modes,
                ..problem
            },
            graph,
            var_kind,
            twist_accel,
            wrench,
            qdd,
            tau,
            accel_factor,
            wrench_factor,
            torque_factor,
            soft_tau,
            contact_min_norm: min_norm,
            roles,
            body_loops,
            loops: loop_data,
            base,
            mobility,
        })
    }

    /// Whether this is a tree problem: no loops and exactly one of q̈, τ given at every joint
    /// (the problems the lane executor, the derivatives and code generation take).
    pub fn is_tree_problem(&self) -> bool {
        self.loops.is_empty()
            && self.base.is_none()
            && (self.problem.joints.iter()).all(|j| j.qdd_known() != j.tau_known())
    }

    /// The kind and body/joint (or loop) index (0-based) of a variable.
    pub fn var_info(&self, v: VarId) -> (VarKind, usize) {
        self.var_kind[v.0]
    }

    /// A variable's name with the link or joint it belongs to, for messages.
    pub fn describe_var(&self, name: &str) -> String {
        match self.graph.var(name) {
            None => name.to_string(),
            Some(v) => {
                let (kind, i) = self.var_info(v);
                let base = self
                    .robot
                    .floating_base
                    .as_ref()
                    .filter(|_| i == self.robot.dof());
                match kind {
                    VarKind::TwistAccel | VarKind::Wrench if base.is_some() => {
                        let b = base.map_or("", |b| &b.body.name);
                        format!("{name} (floating base \"{b}\")")
                    }
                    VarKind::TwistAccel => {
                        format!("{name} (link \"{}\")", self.robot.bodies[i].name)
                    }
                    VarKind::ContactMultiplier => {
                        format!("{name} (multiplier of the floating base's equations)")
                    }
                    VarKind::LoopWrench | VarKind::LoopQdd | VarKind::LoopTau => {
                        format!("{name} (loop joint \"{}\")", self.loops[i].spec.name)
                    }
                    _ => format!("{name} (joint \"{}\")", self.robot.joints[i].name),
                }
            }
        }
    }

    /// Resolves a user's variable name: the canonical `Vdot[3]`, `F[3]`, `qdd[3]`, `tau[3]`,
    /// `Floop[1]`, `qdd_loop[1]`, `tau_loop[1]`, or the same with a link name (`Vdot[link3]`,
    /// `F[link3]`) or joint name (`F[joint3]`, `qdd[joint3]`, `Floop[j5]`) in the brackets.
    pub fn resolve_var(&self, name: &str) -> Result<VarId, DynamicsError> {
        let name = name.trim();
        if let Some(v) = self.graph.var(name) {
            return Ok(v);
        }
        let bad = |why: &str| DynamicsError::Ordering(format!("variable \"{name}\": {why}"));
        let expected = "expected Vdot[..], F[..], qdd[..], tau[..], Floop[..], qdd_loop[..] or \
                        tau_loop[..]";
        let (prefix, rest) = name.split_once('[').ok_or_else(|| bad(expected))?;
        let inner = rest
            .strip_suffix(']')
            .ok_or_else(|| bad("missing closing bracket"))?;
        let kind = [
            VarKind::TwistAccel,
            VarKind::Wrench,
            VarKind::Qdd,
            VarKind::Tau,
            VarKind::LoopWrench,
            VarKind::LoopQdd,
            VarKind::LoopTau,
        ]
        .into_iter()
        .find(|k| k.prefix() == prefix)
        .ok_or_else(|| bad(expected))?;
        let is_loop = matches!(
            kind,
            VarKind::LoopWrench | VarKind::LoopQdd | VarKind::LoopTau
        );
        let count = if is_loop {
            self.loops.len()
        } else {
            self.robot.dof()
        };
        // The floating base: `Vdot[0]`, `F[0]`, or its link's or root joint's name.
        if let (Some(b), VarKind::TwistAccel | VarKind::Wrench) = (&self.base, kind) {
            let fb = self.robot.floating_base.as_ref();
            if inner == "0" || fb.is_some_and(|f| f.body.name == inner || f.joint_name == inner) {
                let v = match kind {
                    VarKind::TwistAccel => b.twist_accel,
                    _ => b.wrench,
                };
                return v.ok_or_else(|| {
                    bad(&format!(
                        "{prefix} of the floating base is known in this problem"
                    ))
                });
            }
        }
        let i = if let Ok(k) = inner.parse::<usize>() {
            if k == 0 || k > count {
                return Err(bad(&format!("index out of 1..={count}")));
            }
            k - 1
        } else if is_loop {
            (self.loops.iter().position(|l| l.spec.name == inner))
                .ok_or_else(|| bad(&format!("\"{inner}\" is not a loop-closing joint")))?
        } else if let Some(b) = self.robot.body_index(inner) {
            b
        } else if let Ok(j) = self.robot.joint_index(inner) {
            j
        } else {
            return Err(bad(&format!(
                "\"{inner}\" is neither a link moved by a joint nor a movable joint"
            )));
        };
        let var = match kind {
            VarKind::TwistAccel => Some(self.twist_accel[i]),
            VarKind::Wrench => Some(self.wrench[i]),
            VarKind::Qdd => self.qdd[i],
            VarKind::Tau => self.tau[i],
            VarKind::LoopWrench => Some(self.loops[i].wrench),
            VarKind::LoopQdd => self.loops[i].qdd,
            VarKind::LoopTau => self.loops[i].tau,
            // `mu[0]` resolves by its name above.
            VarKind::ContactMultiplier => None,
        };
        var.ok_or_else(|| {
            let joint = if is_loop {
                &self.loops[i].spec.name
            } else {
                &self.robot.joints[i].name
            };
            bad(&format!(
                "{prefix} of joint \"{joint}\" is known in this problem, not a variable"
            ))
        })
    }
}

/// The robot's own loop-closing joints as loop specs. A side on no body is the world for a
/// fixed base, but the root link for a floating base, which moves with it: a [`LoopSpec`]'s
/// `None` side is always the world, so such a loop would silently pin the base to the world.
/// Loops to a floating base are refused until the graph can close them to the base.
fn model_loops(robot: &Robot) -> Result<Vec<LoopSpec>, DynamicsError> {
    (robot.loop_joints.iter())
        .map(|j| {
            let on_root = j.parent.is_none() || j.child.is_none();
            if robot.floating_base.is_some() && on_root {
                let link = if j.parent.is_none() {
                    &j.parent_link
                } else {
                    &j.child_link
                };
                return Err(DynamicsError::Loop {
                    name: j.name.clone(),
                    why: format!(
                        "it closes to the link \"{link}\" of the floating base, which moves with \
                         the base: loops to a floating base are not supported yet (loops \
                         between two other links are)"
                    ),
                });
            }
            Ok(LoopSpec::from_loop_joint(j))
        })
        .collect()
}
