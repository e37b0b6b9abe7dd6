//! Models with loop-closing joints (SDFormat files in which a link has two parents, or any model
//! plus a `--loops` description): loading, the loop part of `fgdyn info` and the closed-loop
//! `fgdyn solve` (see CONTRACT.md, "Models with loops"), through
//! [`fgdyn_dynamics::DynamicsGraph`].

use crate::case::CASE_FIELDS;
use crate::error::LineError;
use crate::output::table;
use crate::solve::Method;
use fgdyn_classic::Gravity;
use fgdyn_dynamics::{
    DynamicsGraph, DynamicsPlan, Input, LoopProblem, LoopSpec, Ordering, OrderingMethod, PlaneMode,
    TreeJoint,
};
use fgdyn_model::{RawJointKind, Robot};
use fgdyn_spatial::{Twist, Vec3};
use serde_json::{json, Map, Value};
use std::collections::HashMap;

/// Grübler mobility of the closed mechanism (`None` if the loop graph cannot be built).
pub fn mobility(robot: &Robot) -> Result<i64, fgdyn_dynamics::DynamicsError> {
    DynamicsGraph::from_robot(robot, LoopProblem::forward(robot)).map(|g| g.mobility())
}

/// Adds `loop_joints` and `mobility` to the `info --json` object (only for models with loops).
pub fn add_info_json(robot: &Robot, info: &mut Value) {
    if robot.loop_joints.is_empty() {
        return;
    }
    let loops = fgdyn_model::info::loop_joints_json(robot);
    if let Value::Object(m) = info {
        m.insert("loop_joints".into(), loops);
        m.insert(
            "mobility".into(),
            mobility(robot).map_or(Value::Null, |m| json!(m)),
        );
    }
}

/// The loop section of `info` (empty for models without loops).
pub fn info_text(robot: &Robot) -> String {
    if robot.loop_joints.is_empty() {
        return String::new();
    }
    use crate::output::Align::*;
    let rows: Vec<Vec<String>> = robot
        .loop_joints
        .iter()
        .enumerate()
        .map(|(k, l)| {
            vec![
                (robot.dof() + k).to_string(),
                l.name.clone(),
                fgdyn_model::info::loop_type(l.kind).to_string(),
                format!("{} {} {}", l.axis.x, l.axis.y, l.axis.z),
                l.parent_link.clone(),
                l.child_link.clone(),
            ]
        })
        .collect();
    let mut s = String::from(
        "\nloop-closing joints (after the tree joints in solve's vectors; q, qd follow from the \
         tree state):\n",
    );
    s.push_str(&table(
        &["#", "joint", "type", "axis", "parent link", "child link"],
        &[Right, Left, Left, Left, Left, Left],
        &rows,
    ));
    match mobility(robot) {
        Ok(m) => s.push_str(&format!("mechanism degrees of freedom (mobility): {m}\n")),
        Err(e) => s.push_str(&format!("mechanism degrees of freedom: unknown ({e})\n")),
    }
    s
}

/// Solves the JSON Lines cases of a model with loops.
pub struct LoopSolver {
    robot: Robot,
    /// Tree joints, then loop joints.
    names: Vec<String>,
    ordering: Ordering,
    gravity: Vec3,
    assembler: DynamicsGraph,
    /// The model's loop joints with the chosen closure rows.
    specs: Vec<LoopSpec>,
    /// Plans per choice of given quantities (tree joints, then loop joints).
    plans: HashMap<(Vec<TreeJoint>, Vec<TreeJoint>), Result<DynamicsPlan, LineError>>,
    /// `--derivatives`: each case also writes its Jacobians along the independent coordinates
    /// (`"derivatives"`, CONTRACT.md).
    derivatives: bool,
}

/// `--plane`: `auto` (or absent), `spatial`, or a normal `X,Y,Z`.
pub fn parse_plane(text: Option<&str>) -> Result<PlaneMode, LineError> {
    match text.map(str::trim) {
        None | Some("auto") => Ok(PlaneMode::Auto),
        Some("spatial") => Ok(PlaneMode::Spatial),
        Some(t) => {
            let parts: Vec<&str> = t.split(',').collect();
            let v: Vec<f64> = parts
                .iter()
                .filter_map(|p| p.trim().parse::<f64>().ok())
                .filter(|x| x.is_finite())
                .collect();
            if parts.len() != 3 || v.len() != 3 {
                return Err(LineError::Input(format!(
                    "--plane: expected auto, spatial or a normal X,Y,Z of 3 finite numbers, got \"{t}\""
                )));
            }
            let n = Vec3::new(v[0], v[1], v[2]);
            if n.norm() < 1e-12 {
                return Err(LineError::Input(format!(
                    "--plane: the normal \"{t}\" is zero"
                )));
            }
            Ok(PlaneMode::Normal(n))
        }
    }
}

type Partial = Vec<Option<f64>>;

fn number(what: &dyn Fn() -> String, v: &Value) -> Result<f64, LineError> {
    match v {
        Value::Number(n) => match n.as_f64() {
            Some(x) if x.is_finite() => Ok(x),
            _ => Err(LineError::Input(format!(
                "{} is not a finite number: {n}",
                what()
            ))),
        },
        other => Err(LineError::Input(format!(
            "{} must be a number, got {other}",
            what()
        ))),
    }
}

impl LoopSolver {
    /// A solver for `robot` (which has loop joints); the method's ordering must be generic.
    pub fn new(
        robot: &Robot,
        method: &Method,
        gravity: Gravity,
        plane: PlaneMode,
    ) -> Result<LoopSolver, LineError> {
        let derivatives = matches!(method, Method::Graph(o) if o.derivatives);
        let ordering = match method {
            Method::Classic => {
                return Err(LineError::Input(format!(
                    "robot \"{}\" has loop-closing joints: --method classic solves trees only; \
                     use --method graph",
                    robot.name
                )))
            }
            // Default colamd; the named orderings take the tree variables as for a tree, then
            // the loop variables.
            Method::Graph(o) => {
                (o.ordering.clone()).unwrap_or(Ordering::Generic(OrderingMethod::Colamd))
            }
        };
        let specs: Vec<LoopSpec> = (robot.loop_joints.iter())
            .map(|l| LoopSpec::from_loop_joint(l).with_plane(plane))
            .collect();
        let assembler = DynamicsGraph::with_loops(robot, &specs, LoopProblem::forward(robot))
            .map_err(LineError::from)?;
        let mut names: Vec<String> = robot.joints.iter().map(|j| j.name.clone()).collect();
        names.extend(robot.loop_joints.iter().map(|l| l.name.clone()));
        Ok(LoopSolver {
            robot: robot.clone(),
            names,
            ordering,
            gravity: gravity.0,
            assembler,
            specs,
            plans: HashMap::new(),
            derivatives,
        })
    }

    fn vector(&self, obj: &Map<String, Value>, what: &str) -> Result<Partial, LineError> {
        let all = self.names.len();
        let n = self.robot.dof();
        let mut out = vec![None; all];
        match obj.get(what) {
            None | Some(Value::Null) => {}
            Some(Value::Array(items)) => {
                if items.len() != all && items.len() != n {
                    return Err(LineError::Input(format!(
                        "{what}: expected {all} values (the {n} tree joints, then the loop \
                         joints: {}) or {n}, got {}",
                        self.names.join(", "),
                        items.len()
                    )));
                }
                for (j, v) in items.iter().enumerate() {
                    if !v.is_null() {
                        out[j] = Some(number(
                            &|| format!("{what}[{j}] (joint \"{}\")", self.names[j]),
                            v,
                        )?);
                    }
                }
            }
            Some(Value::Object(m)) => {
                for (key, v) in m {
                    let Some(j) = self.names.iter().position(|x| x == key) else {
                        return Err(LineError::Input(format!(
                            "{what}: robot \"{}\" has no joint named \"{key}\" (joints: {})",
                            self.robot.name,
                            self.names.join(", ")
                        )));
                    };
                    if !v.is_null() {
                        out[j] = Some(number(&|| format!("{what}.{key}"), v)?);
                    }
                }
            }
            Some(other) => {
                return Err(LineError::Input(format!(
                    "{what} must be an array or an object keyed by joint name, got {other}"
                )))
            }
        }
        Ok(out)
    }

    /// Solves one case line (already trimmed, not empty): the output object or the message.
    pub fn solve_line(&mut self, text: &str) -> Result<Value, LineError> {
        let value: Value =
            fgdyn_model::json::parse_strict(text).map_err(|e| match e.is_data() {
                true => LineError::Input(e.to_string()), // a field given twice
                false => LineError::Input(format!("not valid JSON: {e}")),
            })?;
        let Value::Object(obj) = value else {
            return Err(LineError::input("a case must be a JSON object"));
        };
        for key in obj.keys() {
            if !CASE_FIELDS.contains(&key.as_str()) {
                return Err(LineError::Input(format!(
                    "unknown field \"{}\" (expected {})",
                    fgdyn_model::excerpt(key),
                    CASE_FIELDS.join(", ")
                )));
            }
        }
        for what in ["q", "qd"] {
            if obj.get(what).is_none_or(Value::is_null) {
                return Err(LineError::Input(format!("missing field \"{what}\"")));
            }
        }
        let ext_wrenches: Vec<crate::case::ExtWrench> = match obj.get("external_wrenches") {
            None | Some(Value::Null) => Vec::new(),
            Some(Value::Array(items)) => items
                .iter()
                .enumerate()
                .map(|(k, w)| crate::case::json_wrench(&self.robot, k, w).map_err(LineError::from))
                .collect::<Result<_, _>>()?,
            Some(other) => {
                return Err(LineError::Input(format!(
                    "external_wrenches must be an array, got {other}"
                )))
            }
        };
        let gravity = match obj.get("gravity") {
            None | Some(Value::Null) => self.gravity,
            Some(Value::Array(g)) if g.len() == 3 => {
                let mut v = [0.0; 3];
                for (i, x) in g.iter().enumerate() {
                    v[i] = number(&|| format!("gravity[{i}]"), x)?;
                }
                Vec3::new(v[0], v[1], v[2])
            }
            Some(other) => {
                return Err(LineError::Input(format!(
                    "gravity must be 3 numbers, got {other}"
                )))
            }
        };
        let q = self.vector(&obj, "q")?;
        let qd = self.vector(&obj, "qd")?;
        let qdd = self.vector(&obj, "qdd")?;
        let tau = self.vector(&obj, "tau")?;
        let n = self.robot.dof();
        let mut joints = Vec::with_capacity(n);
        let mut loops = Vec::with_capacity(self.names.len() - n);
        for j in 0..self.names.len() {
            let name = &self.names[j];
            // Loop joints take a known τ or a known q̈ exactly like tree joints; a fixed (welded)
            // loop joint has neither, so its entry can only say 0.
            if j >= n && !self.specs[j - n].movable() {
                if let Some(x) = qdd[j].or(tau[j]).filter(|x| *x != 0.0) {
                    return Err(LineError::Input(format!(
                        "joint {j} (\"{name}\") is a fixed loop-closing joint: it has no q̈ or \
                         τ; give tau = 0 (or qdd = 0), got {x}"
                    )));
                }
            }
            match (qdd[j], tau[j]) {
                (Some(_), Some(_)) => {
                    return Err(LineError::Input(format!(
                        "joint {j} (\"{name}\"): both qdd and tau are given; give exactly one"
                    )))
                }
                (None, None) => {
                    return Err(LineError::Input(format!(
                        "joint {j} (\"{name}\"): neither qdd nor tau is given; give exactly one"
                    )))
                }
                (Some(_), None) if j >= n => loops.push(TreeJoint::Actuated),
                (None, Some(_)) if j >= n => loops.push(TreeJoint::Free),
                (Some(_), None) => joints.push(TreeJoint::Actuated),
                (None, Some(_)) => joints.push(TreeJoint::Free),
            }
        }
        let (qv, qdv) = self
            .assembler
            .assemble(&q[..n], &qd[..n])
            .map_err(LineError::from)?;
        let robot = &self.robot;
        let ordering = &self.ordering;
        let specs = &self.specs;
        let plan = self
            .plans
            .entry((joints.clone(), loops.clone()))
            .or_insert_with(|| {
                DynamicsGraph::with_loops(
                    robot,
                    specs,
                    LoopProblem {
                        joints,
                        loops,
                        root: TreeJoint::Free,
                    },
                )
                .and_then(|g| g.plan(ordering))
                .map_err(LineError::from)
            })
            .as_ref()
            .map_err(Clone::clone)?;
        // Tree joints, then loop joints (the plan reads the given ones).
        let qdd_t: Vec<f64> = qdd.iter().map(|x| x.unwrap_or(0.0)).collect();
        let tau_t: Vec<f64> = tau.iter().map(|x| x.unwrap_or(0.0)).collect();
        let mut input = Input::new(&qv, &qdv, &qdd_t, &tau_t);
        input.gravity = gravity;
        input.base_accel = Twist::zeros();
        // External wrenches, summed per body in its frame (at the assembled q).
        let mut ext = vec![Twist::zeros(); n];
        if !ext_wrenches.is_empty() {
            let world_T_body = robot.forward_kinematics(&qv).map_err(LineError::from)?;
            for w in &ext_wrenches {
                if let Some((b, on_body)) = robot
                    .external_wrench_on_body(&w.link, w.frame, &w.wrench, &world_T_body)
                    .map_err(LineError::from)?
                {
                    ext[b] += on_body;
                }
            }
            input.ext = Some(&ext);
        }
        let (out, derivatives) = match self.derivatives {
            false => (plan.solve(&input).map_err(LineError::from)?, None),
            true => {
                let (out, d) = plan.derivatives(&input).map_err(LineError::from)?;
                (out, Some(crate::output::derivatives_json(&d)))
            }
        };
        // Given loop joint q/qd must agree with the tree state.
        for (k, l) in robot.loop_joints.iter().enumerate() {
            let j = n + k;
            for (what, given, got) in [("q", q[j], out.loop_q[k]), ("qd", qd[j], out.loop_qd[k])] {
                if let Some(g) = given {
                    let mut d = g - got;
                    if what == "q" && matches!(l.kind, RawJointKind::Movable(m) if m.is_revolute())
                    {
                        d = d.sin().atan2(d.cos());
                    }
                    if d.abs() > fgdyn_dynamics::loops::ASSEMBLY_TOL {
                        return Err(LineError::Input(format!(
                            "loop joint \"{}\": the given {what} = {g} violates the loop \
                             closure: the tree state gives {got} (difference {:.3e} > 1e-9)",
                            l.name,
                            d.abs()
                        )));
                    }
                }
            }
        }
        let mut all_q = qv.clone();
        all_q.extend(&out.loop_q);
        let mut all_qd = qdv.clone();
        all_qd.extend(&out.loop_qd);
        let mut all_qdd = out.qdd.clone();
        all_qdd.extend(&out.loop_qdd);
        let mut all_tau = out.tau.clone();
        all_tau.extend(&out.loop_tau);
        for (what, v) in [("qdd", &all_qdd), ("tau", &all_tau)] {
            if let Some(j) = v.iter().position(|x| !x.is_finite()) {
                return Err(LineError::Input(format!(
                    "{what} of joint \"{}\" is not finite: the input overflows",
                    self.names[j]
                )));
            }
        }
        let mut wrenches = Map::new();
        for (k, l) in robot.loop_joints.iter().enumerate() {
            // About C's origin in world axes -> about the world origin.
            let w = out.loop_wrench_world(k);
            let p = out.world_T_loop[k].trans;
            let f = Vec3::new(w[3], w[4], w[5]);
            let m = Vec3::new(w[0], w[1], w[2]) + p.cross(&f);
            wrenches.insert(l.name.clone(), json!([m.x, m.y, m.z, f.x, f.y, f.z]));
        }
        let mut o = Map::new();
        o.insert("joints".into(), json!(self.names));
        o.insert("q".into(), json!(all_q));
        o.insert("qd".into(), json!(all_qd));
        o.insert("qdd".into(), json!(all_qdd));
        o.insert("tau".into(), json!(all_tau));
        o.insert("loop_wrenches".into(), Value::Object(wrenches));
        if let Some(d) = derivatives {
            o.insert("derivatives".into(), d);
        }
        Ok(Value::Object(o))
    }
}

/// A `--q`/`--qd`/`--qdd`/`--tau` value of `inverse`, `forward`, `hybrid` on a model with loops:
/// `v1,v2,..` (the tree joints, or every joint: tree then loop) or `name=value,..` pairs naming
/// tree or loop joints. `None` per joint not given.
fn cli_vector(names: &[String], n: usize, flag: &str, text: &str) -> Result<Partial, LineError> {
    let items: Vec<&str> = text.split(',').map(str::trim).collect();
    if text.trim().is_empty() {
        return Err(LineError::Input(format!("{flag}: no values given")));
    }
    let parse = |what: String, s: &str| -> Result<f64, LineError> {
        match s.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(LineError::Input(format!(
                "{what}: \"{s}\" is not a finite number"
            ))),
        }
    };
    let named = items.iter().filter(|s| s.contains('=')).count();
    let mut out = vec![None; names.len()];
    if named == 0 {
        if items.len() != n && items.len() != names.len() {
            return Err(LineError::Input(format!(
                "{flag} has {} values: give {n} (the tree joints) or {} (then the loop joints), \
                 in this order: {}; or name=value pairs",
                items.len(),
                names.len(),
                names.join(", ")
            )));
        }
        for (j, s) in items.iter().enumerate() {
            out[j] = Some(parse(format!("{flag}[{j}] (\"{}\")", names[j]), s)?);
        }
        return Ok(out);
    }
    if named != items.len() {
        return Err(LineError::Input(format!(
            "{flag}: mixes plain values and name=value pairs in \"{text}\"; use one form"
        )));
    }
    for item in items {
        let (name, value) = item.split_once('=').unwrap_or((item, ""));
        let name = name.trim();
        let Some(j) = names.iter().position(|x| x == name) else {
            return Err(LineError::Input(format!(
                "{flag}: no joint named \"{name}\" (joints: {})",
                names.join(", ")
            )));
        };
        if out[j].is_some() {
            return Err(LineError::Input(format!(
                "{flag}: joint \"{name}\" is given twice"
            )));
        }
        out[j] = Some(parse(format!("{flag} {name}"), value)?);
    }
    Ok(out)
}

/// The raw values of `fgdyn inverse|forward|hybrid` on a model with loops.
pub struct HumanArgs<'a> {
    /// `inverse`, `forward` or `hybrid`.
    pub kind: crate::case::Kind,
    /// `--q`, `--qd`, `--qdd`, `--tau` as given.
    pub q: &'a str,
    /// `--qd`.
    pub qd: &'a str,
    /// `--qdd`.
    pub qdd: Option<&'a str>,
    /// `--tau`.
    pub tau: Option<&'a str>,
    /// `--json`.
    pub json: bool,
}

/// `fgdyn inverse|forward|hybrid` on a model with loops: the case goes through the closed-loop
/// `solve` ([`LoopSolver::solve_line`]), so the rules are those of CONTRACT.md's "Models with
/// loops". A loop joint for which neither `--qdd` nor `--tau` gives a value is passive
/// (`tau = 0`); `inverse` with only the tree joints' q̈ thus actuates the tree joints and
/// leaves the loop joints passive (redundant actuation: the minimum-norm torques).
pub fn human(
    robot: &Robot,
    method: &Method,
    gravity: Gravity,
    args: &HumanArgs,
) -> Result<String, LineError> {
    use crate::case::Kind;
    let mut solver = LoopSolver::new(robot, method, gravity, PlaneMode::Auto)?;
    let names = solver.names.clone();
    let n = robot.dof();
    let vector = |flag: &str, text: Option<&str>| match text {
        None => Ok(vec![None; names.len()]),
        Some(t) => cli_vector(&names, n, flag, t),
    };
    let q = vector("--q", Some(args.q))?;
    let qd = vector("--qd", Some(args.qd))?;
    let qdd = vector("--qdd", args.qdd)?;
    let mut tau = vector("--tau", args.tau)?;
    let complete = match args.kind {
        Kind::Inverse => Some(("--qdd", &qdd)),
        Kind::Forward => Some(("--tau", &tau)),
        Kind::Hybrid => None,
    };
    if let Some((flag, v)) = complete {
        if let Some(j) = v[..n].iter().position(Option::is_none) {
            return Err(LineError::Input(format!(
                "{flag}: no value for joint {j} (\"{}\"); give every tree joint",
                names[j]
            )));
        }
    }
    for j in n..names.len() {
        if qdd[j].is_none() && tau[j].is_none() {
            tau[j] = Some(0.0);
        }
    }
    let case = json!({"q": q, "qd": qd, "qdd": qdd, "tau": tau});
    let out = solver.solve_line(&case.to_string())?;
    if args.json {
        return Ok(format!("{out}\n"));
    }
    let col = |key: &str| -> Vec<f64> {
        (out[key].as_array().into_iter().flatten())
            .map(|v| v.as_f64().unwrap_or(f64::NAN))
            .collect()
    };
    let (qv, qdv, qddv, tauv) = (col("q"), col("qd"), col("qdd"), col("tau"));
    use crate::output::Align::*;
    let rows: Vec<Vec<String>> = (0..names.len())
        .map(|j| {
            let given = |v: &Partial| if v[j].is_some() { " (given)" } else { "" };
            vec![
                names[j].clone(),
                if j < n { "tree" } else { "loop" }.to_string(),
                format!("{:.6}", qv[j]),
                format!("{:.6}", qdv[j]),
                format!("{:.6}{}", qddv[j], given(&qdd)),
                format!("{:.6}{}", tauv[j], given(&tau)),
            ]
        })
        .collect();
    let g = gravity.0;
    let mut s = format!(
        "{} dynamics of \"{}\" (closed loops; graph, ordering {}), gravity ({}, {}, {})\n",
        args.kind.name(),
        robot.name,
        solver.ordering.name(),
        g.x,
        g.y,
        g.z
    );
    s.push_str(&table(
        &["joint", "", "q", "qd", "qdd", "tau"],
        &[Left, Left, Right, Right, Right, Right],
        &rows,
    ));
    s.push_str(
        "loop wrenches (parent side onto child side, about the world origin, world axes):\n",
    );
    if let Some(Value::Object(w)) = out.get("loop_wrenches") {
        for (name, v) in w {
            let x: Vec<String> = (v.as_array().into_iter().flatten())
                .map(|x| format!("{:.6}", x.as_f64().unwrap_or(f64::NAN)))
                .collect();
            s.push_str(&format!(
                "  {name}: m = [{}], f = [{}]\n",
                x[..3].join(", "),
                x[3..].join(", ")
            ));
        }
    }
    Ok(s)
}
