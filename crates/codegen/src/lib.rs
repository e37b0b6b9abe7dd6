//! Code generation from the symbolic elimination — the first of the paper's future directions
//! (Xie & Dellaert, section IV.D) — and a search over elimination orderings, the second.
//!
//! [`generate`] turns a [`DynamicsPlan`] (one robot, one known/unknown choice, one ordering)
//! into one self-contained C99 or Rust source file: the fill of eqs. (4)–(7) and the
//! elimination program, unrolled into straight-line code, with the robot's constants folded in
//! (structural zeros of screw axes, inertias and fixed transforms never reach the code,
//! identical operations are computed once), `sin`/`cos` once per joint, no allocation and no
//! dependency beyond the language's standard maths library.
//!
//! * C: `#define FGDYN_NQ` and `FGDYN_NV` and `int fgdyn_solve(const double *q, const double
//!   *qd, const double *known, double *solved)`, 0 on success, 1 for a non-finite input or
//!   result, 2 for a singular pivot (3 for a root quaternion off unit norm, floating base only).
//! * Rust: `pub const NQ, NV: usize`, `pub enum SolveError` and `pub fn solve(q: &[f64; NQ], qd:
//!   &[f64; NV], known: &[f64; NV], solved: &mut [f64; NV]) -> Result<(), SolveError>`, for
//!   `include!` into a module (`SolveError::NotUnitQuaternion` with a floating base only).
//!
//! `known[j]` is q̈_j or τ_j as the problem says, `solved[j]` the other, in the robot's joint
//! order (`fgdyn info`). Gravity is a constant of the generated code. A fixed base has
//! `NQ == NV` (the signature of before floating bases). A **floating base** follows
//! `fgdyn_model::floating` (Pinocchio's conventions): `q = [x, y, z, qx, qy, qz, qw, joints…]`
//! (`NQ = NV + 1`; the quaternion must be of unit norm within 1e-9 and is normalised, the
//! position is read only by a loop to the world), `qd`, `known`, `solved` have the root's 6
//! entries first, `[v; ω]` in
//! the base frame for `qd` and q̈, `[f; m]` for τ (the wrench on the base). Inverse dynamics
//! (every q̈ known, the base's too) solves the base wrench with the joint torques, as `fgdyn
//! solve` on a free-flyer; forward dynamics (every τ known) solves every q̈, the base's 6 too.
//!
//! **Rigid contacts** (`DynamicsGraph::with_contacts` with every τ given: forward dynamics with
//! contacts, Pinocchio's `constraintDynamics`; fixed or floating base) add one output array:
//! C `#define FGDYN_NC` and `int fgdyn_solve(q, qd, known, solved, double *contacts)`, Rust
//! `pub const NC` and `solve(q, qd, known, solved, contacts: &mut [f64; NC])`. `contacts` holds
//! per contact, in the graph's order, the wrench the world applies on the contact link, in the
//! link's axes about the link origin: a point contact's force `[fx, fy, fz]` (3), a 6d
//! contact's `[mx, my, mz, fx, fy, fz]` (6) — the `Floop` of `fgdyn_dynamics::loops`. Without
//! contacts `NC` and the argument do not exist (the signature of before). Inverse dynamics with
//! contacts (every q̈ given, a floating root unactuated: `solved[0..6] = 0`) gives the
//! minimum-norm contact wrenches and the joint torques that follow; the given q̈ must hold
//! the contacts (the generated code does not check it, `solve_into` does).
//!
//! **Closed loops** (loop-closing joints between bodies, or to the world under a fixed or a
//! floating base — there the world side's pose in the base frame, `(w_T_0)⁻¹`, comes from the
//! root pose `q[0..7]`; `fgdyn_dynamics::loops`; the closure (5) around the loop, the loop wrench in both bodies'
//! (6), the loop joint's (7) and the planar wrench rows, see `loops.rs`) add the output array
//! `loops`: C `#define FGDYN_NL` and `int fgdyn_solve(q, qd, known, solved, double *loops)`,
//! Rust `pub const NL` and `solve(q, qd, known, solved, loops: &mut [f64; NL])`. `loops` holds
//! per loop joint, in the graph's order, its wrench `Floop` (from its parent side onto its
//! child side about the loop joint frame's origin, in its axes, `[m; f]`: 6, a point
//! closure's force 3), then its `θ̈` if it moves, then its `τ` if it drives
//! (`TreeJoint::Driving`); a passive loop joint has `τ = 0`. Redundant actuation (more q̈
//! given than the mobility) gives the minimum-norm torques, as `solve_into` (the plan's
//! null-space steps, see `stacked.rs`). A loop joint whose `θ̈` is given (actuated: its `τ`
//! solved; or passive with `τ = 0`) reads it from `known` after the joints' entries: `known`
//! then has `FGDYN_NK` / `NK` entries (C `#define FGDYN_NK`, Rust `pub const NK` and `known:
//! &[f64; NK]`; without such loop joints neither exists). Loops with contacts are refused.
//! Tree joints take one of q̈ and τ as for trees, or both (passive joints of
//! inverse dynamics: `known[j] = q̈_j`, `solved[j] = τ_j = 0`). The states must close the
//! loops (`DynamicsGraph::assemble`), and given q̈ must hold the closures (closure rows that
//! only restate them are left over and not generated: not checked). Plans of loops stack rows
//! (the plan's QR steps; a tree's QR steps, from generic orderings, stay an error): the
//! generator eliminates them by Gaussian elimination with
//! generation-time pivot rows (tested at run time), the same equations; where a dense-LU pivot
//! is singular for every state, it takes the plan's QR fallback (the ordering without dense
//! LU), as the executor does.
//!
//! ```
//! use fgdyn_codegen::{generate, Lang, Options};
//! use fgdyn_dynamics::{DynamicsGraph, Known, Ordering};
//! let robot = fgdyn_model::Robot::from_urdf_file(
//!     concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/rrr.urdf")).unwrap();
//! let plan = DynamicsGraph::new(&robot, &[Known::Qdd; 3]).unwrap().plan(&Ordering::Rnea).unwrap();
//! let code = generate(&plan, &Options::new(Lang::C)).unwrap();
//! assert!(code.source.contains("#define FGDYN_NV 3"));
//! assert!(code.ops > 0 && code.ops < code.plan_flops as usize * 2);
//! ```

mod contacts;
mod eliminate;
mod emit;
mod expr;
mod fill;
mod loops;
mod samples;
pub mod search;
mod stacked;
mod sym;

use fgdyn_dynamics::{DynamicsPlan, Input, Known};
use fgdyn_model::floating::UNIT_QUATERNION_TOL;
use fgdyn_spatial::Vec3;
use samples::{assembled, sample};

/// The generator's version, written into every header.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// Errors of the generator.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CodegenError {
    /// Something the generator does not handle (yet), named.
    #[error("code generation: {0}")]
    Unsupported(String),
    /// A pivot that is singular for every state (a constant pivot at or below the pivot
    /// tolerance of its rows' constant scale), in the plan and in its QR fallback.
    #[error(
        "code generation: the pivot of {0} is singular for every state (choose another ordering)"
    )]
    Singular(String),
    /// A model file that cannot be read or planned.
    #[error("{0}")]
    Model(String),
    /// The generator disagrees with the plan executor at its sample state (a bug).
    #[error("code generation (internal): {0}")]
    Internal(String),
}

/// The output language.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Lang {
    /// C99 (`<math.h>` only).
    C,
    /// Rust (std only), to `include!` in a module.
    Rust,
}

impl Lang {
    /// `c` or `rust`.
    pub fn name(self) -> &'static str {
        match self {
            Lang::C => "c",
            Lang::Rust => "rust",
        }
    }
}

/// Generation options.
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    /// Output language.
    pub lang: Lang,
    /// Gravity in the world frame (folded into the code) [default (0, 0, −9.81)].
    pub gravity: Vec3,
    /// The model file's name and contents' hash, for the header (`None`: the robot's name).
    pub source: Option<(String, String)>,
}

impl Options {
    /// Default gravity, no source file.
    pub fn new(lang: Lang) -> Options {
        Options {
            lang,
            gravity: Vec3::new(0.0, 0.0, -9.81),
            source: None,
        }
    }
}

/// A generated source file and its statistics.
#[derive(Clone, Debug)]
pub struct Generated {
    /// The source text.
    pub source: String,
    /// Entries of `q` (`nv + 1` with a floating base).
    pub nq: usize,
    /// Entries of `qd`, `known`, `solved`: the joints (and 6 for a floating base's root).
    pub nv: usize,
    /// Entries of `known`: `nv`, and one more per loop joint whose θ̈ is given (read after the
    /// joints' entries; `FGDYN_NK` / `NK` and `known` of this length only then).
    pub nk: usize,
    /// Entries of `contacts` (the contact wrenches: 3 per point contact, 6 per 6d contact; 0
    /// without contacts, and the signature has no `contacts` array).
    pub nc: usize,
    /// Entries of `loops` (per loop-closing joint its wrench `Floop`: 6, a point closure's
    /// force 3, then its `θ̈` if it moves; 0 without loops, and the signature has no `loops`
    /// array).
    pub nl: usize,
    /// Multiply-adds of the plan's numeric elimination ([`fgdyn_elim::Plan::flops`]).
    pub plan_flops: u64,
    /// Arithmetic operations of the generated code (fill and elimination; sin/cos not
    /// counted).
    pub ops: usize,
    /// Pivot tests left to run time.
    pub runtime_pivots: usize,
}

/// FNV-1a (64 bit) of a file's bytes, as 16 hex digits: the header's model hash.
pub fn hash_hex(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// Whether `plan` has a dense-LU step.
fn has_dense_lu(plan: &fgdyn_elim::Plan) -> bool {
    (plan.steps().iter()).any(|s| matches!(s.method, fgdyn_elim::PivotMethod::DenseLu { .. }))
}

/// Generates the solver of `plan` (see the crate docs).
///
/// A floating base is generated too (see the crate docs); a fixed base keeps `NQ == NV`.
///
/// Rigid contacts (`DynamicsGraph::with_contacts`: forward dynamics with contacts, inverse
/// dynamics with the minimum-norm contact wrenches) are generated too: the solver gains the
/// output array `contacts` of the contact wrenches (see the crate docs).
///
/// Closed loops are generated too: the solver gains the output array `loops` (see the crate
/// docs).
///
/// Errors: loops with contacts, general screw joints, a tree's plans with stacked (QR, null-space) steps, a
/// pivot that is singular for every state.
pub fn generate(plan: &DynamicsPlan, opts: &Options) -> Result<Generated, CodegenError> {
    let g = plan.dynamics_graph();
    let robot = g.robot();
    let loop_vars = loops::loops(g)?;
    let contact_vars = contacts::contacts(g)?;
    let root = g.robot().floating_base.as_ref().map(|_| g.problem().root);
    // A passive joint (q̈ and τ = 0 given) of a closed mechanism's inverse dynamics: solved[j]
    // is its τ, 0.
    let passive_ok = |j: &fgdyn_dynamics::TreeJoint| {
        *j == fgdyn_dynamics::TreeJoint::Passive && !loop_vars.is_empty()
    };
    let one_known = |j: &fgdyn_dynamics::TreeJoint| j.qdd_known() != j.tau_known() || passive_ok(j);
    // Inverse dynamics with contacts: the root's q̈ given and τ_root = 0 (unactuated).
    let root_ok = |j: &fgdyn_dynamics::TreeJoint| {
        one_known(j) || (*j == fgdyn_dynamics::TreeJoint::Passive && !contact_vars.is_empty())
    };
    if !(g.problem().joints.iter().all(one_known) && root.as_ref().is_none_or(root_ok)) {
        return Err(CodegenError::Unsupported(format!(
            "{} on robot \"{}\" gives some joint both or neither of q̈ and τ: code is generated \
             for one of them given per joint",
            g.problem_name(),
            robot.name
        )));
    }
    let n = robot.dof();
    let (nq, nv) = (robot.nq(), robot.nv());
    let floating = root.is_some();
    let ov = nv - n;
    let q_of = |seed: u64| {
        let mut q = sample(nq, seed);
        if floating {
            // A unit root quaternion.
            let norm = q[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
            q[3..7].iter_mut().for_each(|x| *x /= norm);
        }
        q
    };
    // A closed mechanism's samples are assembled states (pivot rows are chosen at the first).
    let state = |seed: u64| match loop_vars.is_empty() {
        true => (q_of(seed), sample(nv, seed + 1)),
        false => assembled(g, seed).unwrap_or_else(|| (q_of(seed), sample(nv, seed + 1))),
    };
    // `known`: the joints' nv entries, then the given θ̈ of loop joints.
    let nk = nv + loop_vars.iter().filter(|l| l.qdd_given.is_some()).count();
    let ((q, qd), known) = (state(1), sample(nk, 3));
    let ((q2, qd2), known2) = (state(4), sample(nk, 6));
    let second = [q2, qd2, known2];
    let mut tape = expr::Tape::new(q.clone(), qd.clone(), known.clone(), second);
    let mut filled = fill::fill(&mut tape, g, opts.gravity)?;
    contacts::fill_contacts(&mut tape, g, &contact_vars, &mut filled)?;
    loops::fill_loops(&mut tape, g, &loop_vars, &mut filled)?;
    // A closed mechanism: stacked steps generated, and in inverse dynamics (passive joints)
    // closure rows that restate the given q̈ left over, not generated (the given q̈ must hold
    // the closures).
    let leftovers_ok = !loop_vars.is_empty();
    let mut elim_plan = plan.plan();
    let qr_plan;
    let elim = match eliminate::eliminate(
        &mut tape,
        g.graph(),
        elim_plan,
        &filled.values,
        leftovers_ok,
    ) {
        // A dense-LU pivot singular at every state: the plan's executor takes its QR fallback
        // (the same ordering without dense-LU pivots) there; so does the generator.
        Err(CodegenError::Singular(_)) if has_dense_lu(elim_plan) => {
            let options = fgdyn_elim::PlanOptions {
                dense_lu: false,
                ..Default::default()
            };
            qr_plan = fgdyn_elim::Plan::with_options(g.graph(), elim_plan.ordering(), options)
                .map_err(|e| CodegenError::Internal(format!("the QR fallback plan: {e}")))?;
            elim_plan = &qr_plan;
            eliminate::eliminate(
                &mut tape,
                g.graph(),
                elim_plan,
                &filled.values,
                leftovers_ok,
            )?
        }
        r => r?,
    };
    // One unknown per joint: q̈ or τ; the root's 6 first, [v̇; ω̇] or [f; m] (Pinocchio's order)
    // from our [ω̇; v̇] (plus the gravity shift of the fill) or [m; f].
    let mut outputs: Vec<expr::E> = Vec::with_capacity(nv);
    if let Some(b) = fill::base_graph(g)? {
        let (var, shift) = match (b.twist_accel, b.wrench) {
            (Some(v), _) => (Some(v), filled.base_shift),
            (None, Some(f)) => (Some(f), [expr::E::C(0.0); 6]),
            // The unactuated root of inverse dynamics with contacts: τ_root = 0.
            (None, None) => (None, [expr::E::C(0.0); 6]),
        };
        for k in [3, 4, 5, 0, 1, 2] {
            outputs.push(match var {
                Some(v) => tape.add(elim.solution[v.0][k], shift[k]),
                None => expr::E::C(0.0),
            });
        }
    }
    for j in 0..n {
        let (qdd, tau) = g.joint_unknowns(j);
        match qdd.or(tau) {
            Some(v) => outputs.push(elim.solution[v.0][0]),
            // A passive joint: τ_j = 0 given.
            None if passive_ok(&g.problem().joints[j]) => outputs.push(expr::E::C(0.0)),
            None => {
                return Err(CodegenError::Internal(format!(
                    "joint {j} has neither q̈ nor τ unknown"
                )))
            }
        }
    }
    // Then the contact wrenches, contact by contact (see `contacts`).
    for c in &contact_vars {
        outputs.extend(elim.solution[c.wrench.0].iter().copied());
    }
    let nc: usize = contact_vars.iter().map(|c| c.dim).sum();
    // Or the loop joints' wrenches and accelerations, loop by loop (see `loops`).
    for l in &loop_vars {
        outputs.extend(elim.solution[l.wrench.0].iter().copied());
        outputs.extend(l.qdd.map(|v| elim.solution[v.0][0]));
        outputs.extend(l.tau.map(|v| elim.solution[v.0][0]));
    }
    let nl: usize = loop_vars.iter().map(|l| l.len()).sum();
    // Check the symbolic program against the plan executor at the sample state.
    let (mut qdd, mut tau) = (vec![0.0; nv + g.num_loops()], vec![0.0; nv]);
    let modes = root.iter().flat_map(|r| std::iter::repeat_n(*r, ov));
    let modes: Vec<_> = modes.chain(g.problem().joints.iter().copied()).collect();
    for (j, m) in modes.iter().enumerate() {
        match m.qdd_known() {
            true => qdd[j] = known[j],
            false => tau[j] = known[j],
        }
    }
    // Given loop θ̈: Input::qdd's entries after the joints'.
    for l in &loop_vars {
        if let Some(j) = l.qdd_given {
            qdd[nv + l.k] = known[j];
        }
    }
    let mut input = Input::new(&q, &qd, &qdd, &tau);
    input.gravity = opts.gravity;
    if let Ok(out) = plan.solve(&input) {
        let mut wants: Vec<f64> = (modes.iter().enumerate())
            .map(|(j, m)| match m.qdd_known() {
                true => out.tau[j],
                false => out.qdd[j],
            })
            .collect();
        for c in &contact_vars {
            let w = &out.loop_wrench[c.k];
            wants.extend_from_slice(&w.as_slice()[6 - c.dim..]);
        }
        for l in &loop_vars {
            wants.extend_from_slice(&out.loop_wrench[l.k].as_slice()[6 - l.dim..]);
            wants.extend(l.qdd.map(|_| out.loop_qdd[l.k]));
            wants.extend(l.tau.map(|_| out.loop_tau[l.k]));
        }
        for (j, (&output, &want)) in outputs.iter().zip(&wants).enumerate() {
            let got = tape.value(output);
            if (got - want).abs() > 1e-8 * (1.0 + want.abs()) {
                return Err(CodegenError::Internal(format!(
                    "entry {j}: generated program gives {got}, the plan {want}"
                )));
            }
        }
    }
    let mut roots = outputs.clone();
    for c in &elim.checks {
        roots.push(c.pivot);
        roots.extend(c.scale.iter().copied());
    }
    let ops = tape.count_ops(&tape.live(&roots));
    let (file, hash) = opts
        .source
        .clone()
        .unwrap_or_else(|| (format!("robot \"{}\"", robot.name), "-".into()));
    let root_name = robot.floating_base.as_ref().map(|f| f.joint_name.as_str());
    let joint_names: Vec<&str> = root_name
        .into_iter()
        .chain(robot.joints.iter().map(|j| j.name.as_str()))
        .collect();
    let knowns: Vec<&str> = root
        .iter()
        .map(|r| r.qdd_known())
        .chain(g.known().iter().map(|k| *k == Known::Qdd))
        .zip(
            std::iter::repeat_n(false, usize::from(floating))
                .chain(g.problem().joints.iter().map(passive_ok)),
        )
        .map(|(qdd, passive)| match (qdd, passive) {
            (_, true) => "qdd (passive, tau = 0)",
            (true, false) => "qdd",
            (false, false) => "tau",
        })
        .collect();
    let header = emit::Header {
        lines: vec![
            format!("fgdyn-codegen {VERSION}"),
            format!(
                "model: {file} (FNV-1a 64 {hash}), robot \"{}\", {n} joints{}",
                robot.name,
                if floating {
                    " and a floating base (root joint first)"
                } else {
                    ""
                }
            ),
            format!(
                "problem: {} (known per joint: {})",
                g.problem_name(),
                knowns.join(", ")
            ),
            format!("joints: {}", joint_names.join(", ")),
            format!(
                "ordering: {}{} ({})",
                plan.ordering_name(),
                match std::ptr::eq(elim_plan, plan.plan()) {
                    true => "",
                    false => ", without dense-LU pivots (the plan's QR fallback; stacked rows \
                              eliminated by Gaussian elimination)",
                },
                plan.plan()
                    .ordering()
                    .0
                    .iter()
                    .map(|v| plan.plan().var_name(*v))
                    .collect::<Vec<_>>()
                    .join(" ")
            ),
            format!(
                "flops: {} multiply-adds in the plan; {} arithmetic operations generated, {} sin/cos pairs",
                elim_plan.flops(),
                ops,
                robot.joints.iter().filter(|j| j.kind.is_revolute()).count()
            ),
            format!(
                "gravity: ({}, {}, {}) in the world frame",
                opts.gravity.x, opts.gravity.y, opts.gravity.z
            ),
            format!(
                "known[j]: {}; solved[j]: the other",
                match g.problem_name() {
                    "inverse dynamics" => "qdd_j",
                    "forward dynamics" => "tau_j",
                    _ => "qdd_j or tau_j as listed above",
                }
            ),
        ]
        .into_iter()
        .chain((nc > 0).then(|| {
            let list: Vec<String> = (g.loop_specs().zip(&contact_vars))
                .map(|(s, c)| {
                    let kind = if c.dim == 3 { "point" } else { "6d" };
                    format!("{} ({kind})", s.name.trim_start_matches("contact "))
                })
                .collect();
            let what = match g.is_min_norm() {
                true => "inverse dynamics with contacts: the minimum-norm contact wrenches, the \
                         root unactuated (solved[0..6] = 0); the given qdd must hold the contacts \
                         (not checked)",
                false => "the contact wrenches solved",
            };
            format!(
                "rigid contacts ({what}): {}; \
                 contacts[{nc}] = per contact in this order, in the link's axes about the link \
                 origin: a point's force [fx, fy, fz], a 6d contact's [mx, my, mz, fx, fy, fz] \
                 (the wrench the world applies on the link)",
                list.join(", ")
            )
        }))
        .chain((nl > 0).then(|| loops_header(g, &loop_vars, nl)))
        .chain(floating.then(|| {
            format!(
                "floating base (Pinocchio's conventions): q[0..7] = [x, y, z, qx, qy, qz, qw] \
                 (a unit quaternion, within {UNIT_QUATERNION_TOL:e}), joint j at q[7 + j]; qd, \
                 known, solved: the root's 6 first, twists [v; w] in the base frame, wrenches \
                 [f; m]; nq = {nq}, nv = {nv}"
            )
        }))
        .collect(),
    };
    let extra = match (nc, nl) {
        (0, 0) => None,
        (_, 0) => Some(emit::Extra {
            len: nc,
            arg: "contacts",
            konst: "NC",
            doc: "the contact wrenches (3 per point, 6 per 6d contact)",
        }),
        _ => Some(emit::Extra {
            len: nl,
            arg: "loops",
            konst: "NL",
            doc: "per loop-closing joint its wrench (6, a point closure's force 3), its \
                  acceleration if it moves, its torque if it drives",
        }),
    };
    let shape = emit::Shape {
        nq,
        nv,
        nk,
        extra,
        floating,
    };
    let source = emit::emit(opts.lang, &header, &tape, shape, &outputs, &elim.checks);
    Ok(Generated {
        source,
        nq,
        nv,
        nk,
        nc,
        nl,
        plan_flops: elim_plan.flops(),
        ops,
        runtime_pivots: elim.checks.len(),
    })
}

/// The header line of the loop-closing joints: their names, closure rows and the layout of
/// `loops`.
fn loops_header(g: &fgdyn_dynamics::DynamicsGraph, ls: &[loops::LoopVars], nl: usize) -> String {
    let specs: Vec<_> = g.loop_specs().collect();
    let list: Vec<String> = ls
        .iter()
        .map(|l| {
            let s = specs[l.k];
            let rows = g.closure_rows(l.k);
            let kind = match (g.loop_plane(l.k), s.plane) {
                (Some(_), _) => "planar",
                (None, fgdyn_dynamics::PlaneMode::Point) => "point",
                (None, _) => "spatial",
            };
            let what = match (l.qdd.is_some(), l.tau.is_some(), l.qdd_given) {
                (true, true, _) => "driving: wrench, qdd, tau".to_string(),
                (true, false, _) => "passive: wrench, qdd".to_string(),
                (false, true, Some(j)) => format!("actuated, qdd given in known[{j}]: wrench, tau"),
                (false, false, Some(j)) => {
                    format!("passive, qdd given in known[{j}], tau = 0: wrench")
                }
                _ => "fixed: wrench".to_string(),
            };
            format!("{} ({kind}, {rows} closure rows; {what})", s.name)
        })
        .collect();
    let redundant = match g.is_min_norm() {
        true => {
            "; redundant actuation: the minimum-norm torques (min sum tau_j^2 over the \
                 solved torques; the given qdd must hold the closures, not checked)"
        }
        false => "",
    };
    format!(
        "closed loops (loop-closing joints passive, tau = 0, or driving, tau solved), mobility \
         {}{redundant}: {}; loops[{nl}] = per loop joint in this order its wrench Floop [mx, my, mz, fx, \
         fy, fz] (a point closure's [fx, fy, fz]), the wrench the loop joint transmits from its \
         parent side onto its child side about the loop joint frame's origin in its axes, then \
         its qdd if it moves, then its tau if it is driving",
        g.mobility(),
        list.join(", ")
    )
}

/// Loads a model file, plans `known` under `ordering` and generates its solver — the one call
/// of a `build.rs` (the header names the file and its hash).
pub fn generate_file(
    model: &std::path::Path,
    known: &[Known],
    ordering: &fgdyn_dynamics::Ordering,
    opts: &Options,
) -> Result<Generated, CodegenError> {
    let shown = model.display().to_string();
    let bytes = std::fs::read(model).map_err(|e| CodegenError::Model(format!("{shown}: {e}")))?;
    let robot =
        fgdyn_model::Robot::from_file(model).map_err(|e| CodegenError::Model(e.to_string()))?;
    let plan = fgdyn_dynamics::DynamicsGraph::new(&robot, known)
        .and_then(|g| g.plan(ordering))
        .map_err(|e| CodegenError::Model(format!("{shown}: {e}")))?;
    let name = model
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or(shown);
    let opts = Options {
        source: Some((name, hash_hex(&bytes))),
        ..opts.clone()
    };
    generate(&plan, &opts)
}
