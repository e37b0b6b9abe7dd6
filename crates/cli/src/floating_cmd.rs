//! Floating-base models (the global `--floating-base`, or a URDF `floating` joint from a `world`
//! link): the `info` part and `fgdyn solve` with free-flyer vectors (see CONTRACT.md,
//! "Floating base"; the conventions are `fgdyn_model::floating`'s), by the factor graph (the
//! default; one plan per known/unknown pattern) or `--method classic`. The picture commands,
//! `plan` and `explain` draw the base as link 0 (`fgdyn-viz`); `inverse`, `forward` and
//! `hybrid` refuse such a model.

use crate::case::{json_wrench, CASE_FIELDS};
use crate::error::LineError;
use fgdyn_classic::{self as classic, Gravity, Known};
use fgdyn_model::floating::{ROOT_NQ, ROOT_NV};
use fgdyn_model::json::type_name;
use fgdyn_model::{Robot, WrenchFrame};
use fgdyn_spatial::{Pose, Vec3, Wrench};
use serde_json::{json, Map, Value};

/// Adds `nq`, `nv`, `floating_base` to `info --json`, and each joint's `nq`, `nv`, `idx_q`,
/// `idx_v`, with the root joint first (`joints` in info order; `index` = position in it).
pub fn add_info_json(robot: &Robot, info: &mut Value) {
    let layout = robot.joint_layout();
    let Some(m) = info.as_object_mut() else {
        return;
    };
    m.insert("nq".into(), json!(robot.nq()));
    m.insert("nv".into(), json!(robot.nv()));
    let base = robot.floating_base.as_ref().map(|f| {
        let i = &f.body.inertia;
        json!({
            "joint": f.joint_name,
            "body": f.body.name,
            "mass": i.mass,
            "com": [i.com.x, i.com.y, i.com.z],
            "children": f.body.children.iter().map(|&c| robot.joints[c].name.clone())
                .collect::<Vec<_>>(),
        })
    });
    m.insert("floating_base".into(), base.unwrap_or(Value::Null));
    let Some(Value::Array(joints)) = m.get_mut("joints") else {
        return;
    };
    let offset = layout.len() - joints.len();
    for (k, j) in joints.iter_mut().enumerate() {
        let slot = &layout[k + offset];
        if let Some(o) = j.as_object_mut() {
            o.insert("index".into(), json!(k + offset));
            o.insert("nq".into(), json!(slot.nq));
            o.insert("nv".into(), json!(slot.nv));
            o.insert("idx_q".into(), json!(slot.idx_q));
            o.insert("idx_v".into(), json!(slot.idx_v));
        }
    }
    if let Some(f) = &robot.floating_base {
        joints.insert(
            0,
            json!({
                "index": 0,
                "name": f.joint_name,
                "type": "floating",
                "axis": null,
                "parent_link": null,
                "child_link": f.body.name,
                "parent_joint": null,
                "limits": null,
                "nq": ROOT_NQ, "nv": ROOT_NV, "idx_q": 0, "idx_v": 0,
            }),
        );
    }
}

/// The floating-base part of the human `info` text (empty for a fixed base).
pub fn info_text(robot: &Robot) -> String {
    let Some(f) = &robot.floating_base else {
        return String::new();
    };
    format!(
        "\nfloating base: joint \"{}\" (free-flyer, first in every vector) moves body \"{}\" \
         ({} kg); nq = {}, nv = {}\n  q = [x, y, z, qx, qy, qz, qw, joints...] (base position in \
         the world, unit quaternion); qd, qdd = [vx, vy, vz, wx, wy, wz, joints...] (base twist in \
         the base frame, linear first); tau = [fx, fy, fz, mx, my, mz, joints...] (wrench on the \
         base, base frame)\n",
        f.joint_name,
        f.body.name,
        crate::output::short(f.body.inertia.mass),
        robot.nq(),
        robot.nv()
    )
}

/// One value per entry of a generalized vector (`None` = not given).
type Partial = Vec<Option<f64>>;

fn number(what: &str, v: &Value) -> Result<f64, LineError> {
    match v.as_f64() {
        Some(x) if x.is_finite() => Ok(x),
        Some(x) => Err(LineError::Input(format!(
            "{what} is not a finite number: {x}"
        ))),
        None => Err(LineError::Input(format!(
            "{what} must be a number, got {}",
            type_name(v)
        ))),
    }
}

/// Solves the JSON Lines cases of a floating-base model: by the factor graph (`ordering`:
/// `None` = `rnea` when every q̈ is given, the root's included, else `aba`) or by the
/// classical free-flyer algorithms.
pub struct FloatingSolver<'r> {
    robot: &'r Robot,
    gravity: Gravity,
    data: Box<classic::Data>,
    names: Vec<String>,
    /// `Some(ordering)` for the graph method.
    graph: Option<Option<fgdyn_dynamics::Ordering>>,
    /// One plan per known/unknown pattern (root first), with its buffers.
    plans: crate::plan_cache::PlanCache<Vec<fgdyn_model::Known>>,
    /// `--derivatives`: each graph solve also writes its Jacobians (`"derivatives"`).
    derivatives: bool,
    /// The graph's plans of cases with contacts.
    contacts: crate::contacts_cmd::GraphContacts,
    /// The contacts of every case without its own `"contacts"` (`solve --contacts FILE`).
    pub default_contacts: Vec<fgdyn_model::Contact>,
}

impl<'r> FloatingSolver<'r> {
    /// A solver for `robot` (which has a floating base).
    pub fn new(
        robot: &'r Robot,
        method: &crate::solve::Method,
        gravity: Gravity,
    ) -> Result<FloatingSolver<'r>, LineError> {
        let (graph, derivatives) = match method {
            crate::solve::Method::Classic => (None, false),
            crate::solve::Method::Graph(o) => (Some(o.ordering.clone()), o.derivatives),
        };
        Ok(FloatingSolver {
            robot,
            gravity,
            data: Box::new(classic::Data::new(robot)),
            names: robot.joint_layout().into_iter().map(|s| s.name).collect(),
            graph,
            plans: Default::default(),
            derivatives,
            contacts: Default::default(),
            default_contacts: Vec::new(),
        })
    }

    /// Solves one state by the graph: the plan of this known pattern (made on first use); with
    /// `--derivatives` also the Jacobians, as the output's `"derivatives"` object.
    #[allow(clippy::too_many_arguments)]
    fn solve_graph(
        &mut self,
        ordering: Option<fgdyn_dynamics::Ordering>,
        known: &[Known],
        (q, qd): (&[f64], &[f64]),
        (qdd, tau): (&mut [f64], &mut [f64]),
        gravity: &Gravity,
        ext: Option<&[Wrench]>,
    ) -> Result<Option<Value>, LineError> {
        let mut input = fgdyn_dynamics::Input::new(q, qd, qdd, tau);
        input.gravity = gravity.0;
        input.ext = ext;
        let make = || {
            let ordering = ordering.unwrap_or_else(|| crate::problem::default_ordering(known));
            let plan = fgdyn_dynamics::DynamicsGraph::new(self.robot, known)
                .and_then(|g| g.plan(&ordering))
                .map_err(LineError::from)?;
            Ok((known.to_vec(), plan))
        };
        let nv = self.derivatives.then(|| self.robot.nv());
        let slot = self.plans.slot(|k| k == known, make, nv)?;
        let derivatives = match &mut slot.derivatives {
            None => {
                (slot.plan)
                    .solve_into(&mut slot.ws, &input, &mut slot.out)
                    .map_err(LineError::from)?;
                None
            }
            Some((dws, d)) => {
                (slot.plan)
                    .derivatives_into(dws, &input, &mut slot.out, d)
                    .map_err(LineError::from)?;
                Some(crate::output::derivatives_json(d))
            }
        };
        qdd.copy_from_slice(&slot.out.qdd);
        tau.copy_from_slice(&slot.out.tau);
        Ok(derivatives)
    }

    /// A generalized vector: a flat array in info order (`q`: nq entries, else nv) or an object
    /// by joint name (the root's value an array of 7 or 6).
    fn vector(
        &self,
        what: &str,
        v: &Value,
        nullable: bool,
        is_q: bool,
    ) -> Result<Partial, LineError> {
        let layout = self.robot.joint_layout();
        let len = if is_q {
            self.robot.nq()
        } else {
            self.robot.nv()
        };
        let entry = |k: usize, x: &Value, joint: &str| -> Result<Option<f64>, LineError> {
            if x.is_null() && nullable {
                return Ok(None);
            }
            if x.is_null() {
                return Err(LineError::Input(format!(
                    "{what}[{k}] (\"{joint}\") is null; {what} is required for every joint"
                )));
            }
            number(&format!("{what}[{k}] (\"{joint}\")"), x).map(Some)
        };
        let slot_of = |k: usize| {
            layout
                .iter()
                .rfind(|s| (if is_q { s.idx_q } else { s.idx_v }) <= k)
                .expect("slot")
        };
        match v {
            Value::Array(items) => {
                if items.len() != len {
                    return Err(LineError::Input(format!(
                        "{what} has {} entries, expected {len} ({}: {} for the root joint \"{}\" \
                         then one per joint: {})",
                        items.len(),
                        if is_q { "nq" } else { "nv" },
                        if is_q { ROOT_NQ } else { ROOT_NV },
                        self.names[0],
                        self.names[1..].join(", ")
                    )));
                }
                items
                    .iter()
                    .enumerate()
                    .map(|(k, x)| entry(k, x, &slot_of(k).name))
                    .collect()
            }
            Value::Object(map) => {
                let mut out = vec![None; len];
                for (name, x) in map {
                    let Some(slot) = layout.iter().find(|s| &s.name == name) else {
                        return Err(LineError::Input(format!(
                            "{what}: robot \"{}\" has no joint named \"{name}\" (joints: {})",
                            self.robot.name,
                            self.names.join(", ")
                        )));
                    };
                    let (at, n) = if is_q {
                        (slot.idx_q, slot.nq)
                    } else {
                        (slot.idx_v, slot.nv)
                    };
                    match (n, x) {
                        (1, x) => out[at] = entry(at, x, name)?,
                        (_, Value::Null) if nullable => {}
                        (_, Value::Array(items)) if items.len() == n => {
                            for (k, x) in items.iter().enumerate() {
                                out[at + k] = entry(at + k, x, name)?;
                            }
                        }
                        (_, other) => {
                            return Err(LineError::Input(format!(
                                "{what}.{name} must be an array of {n} numbers, got {}",
                                match other {
                                    Value::Array(a) => format!("{} entries", a.len()),
                                    o => type_name(o).to_string(),
                                }
                            )))
                        }
                    }
                }
                Ok(out)
            }
            other => Err(LineError::Input(format!(
                "{what} must be an array of {len} numbers or an object keyed by joint name, got {}",
                type_name(other)
            ))),
        }
    }

    /// Solves one case line; the output object or the error message.
    pub fn solve_line(&mut self, text: &str) -> Result<Value, LineError> {
        let value: Value = serde_json::from_str(text)
            .map_err(|e| LineError::Input(format!("not valid JSON: {e}")))?;
        let Value::Object(obj) = value else {
            return Err(LineError::Input(format!(
                "a case must be a JSON object {{\"q\": .., \"qd\": .., \"qdd\"|\"tau\": ..}}, got {}",
                type_name(&value)
            )));
        };
        self.solve_object(&obj)
    }

    fn solve_object(&mut self, obj: &Map<String, Value>) -> Result<Value, LineError> {
        let robot = self.robot;
        for key in obj.keys() {
            if !CASE_FIELDS.contains(&key.as_str()) && key != crate::contacts_cmd::FIELD {
                return Err(LineError::Input(format!(
                    "unknown field \"{key}\" (expected {}, {})",
                    CASE_FIELDS.join(", "),
                    crate::contacts_cmd::FIELD
                )));
            }
        }
        let get = |what: &str, nullable: bool, is_q: bool| -> Result<Partial, LineError> {
            match obj.get(what) {
                None | Some(Value::Null) if nullable => {
                    Ok(vec![None; if is_q { robot.nq() } else { robot.nv() }])
                }
                None | Some(Value::Null) => Err(LineError::Input(format!(
                    "missing field \"{what}\" ({what} is required for every joint)"
                ))),
                Some(v) => self.vector(what, v, nullable, is_q),
            }
        };
        let full = |p: Partial| -> Vec<f64> { p.into_iter().map(|x| x.unwrap_or(0.0)).collect() };
        let q = full(get("q", false, true)?);
        let qd = full(get("qd", false, false)?);
        let (qdd_in, tau_in) = (get("qdd", true, false)?, get("tau", true, false)?);
        let (mut known, mut qdd, mut tau) =
            (Vec::new(), vec![0.0; robot.nv()], vec![0.0; robot.nv()]);
        for slot in robot.joint_layout() {
            let r = slot.idx_v..slot.idx_v + slot.nv;
            let given = |p: &Partial| -> Result<bool, LineError> {
                let n = p[r.clone()].iter().filter(|x| x.is_some()).count();
                match n {
                    0 => Ok(false),
                    n if n == slot.nv => Ok(true),
                    n => Err(LineError::Input(format!(
                        "joint \"{}\": {n} of its {} entries given; give all or none",
                        slot.name, slot.nv
                    ))),
                }
            };
            let k = match (given(&qdd_in)?, given(&tau_in)?) {
                (true, false) => Known::Qdd,
                (false, true) => Known::Tau,
                (true, true) => {
                    return Err(LineError::Input(format!(
                        "joint \"{}\": both qdd and tau are given; give exactly one",
                        slot.name
                    )))
                }
                (false, false) => {
                    return Err(LineError::Input(format!(
                        "joint \"{}\": neither qdd nor tau is given; give exactly one",
                        slot.name
                    )))
                }
            };
            for i in r {
                qdd[i] = qdd_in[i].unwrap_or(0.0);
                tau[i] = tau_in[i].unwrap_or(0.0);
            }
            known.push(k);
        }
        let gravity = match obj.get("gravity") {
            None | Some(Value::Null) => self.gravity,
            Some(Value::Array(g)) if g.len() == 3 => {
                let mut v = [0.0; 3];
                for (k, x) in g.iter().enumerate() {
                    v[k] = number(&format!("gravity[{k}]"), x)?;
                }
                Gravity(Vec3::from(v))
            }
            Some(other) => {
                return Err(LineError::Input(format!(
                    "gravity must be an array [gx, gy, gz], got {}",
                    match other {
                        Value::Array(a) => format!("{} entries", a.len()),
                        o => type_name(o).to_string(),
                    }
                )))
            }
        };
        let (world_T_base, qj) = robot.split_q(&q).map_err(LineError::from)?;
        let ext = match obj.get("external_wrenches") {
            None | Some(Value::Null) => None,
            Some(Value::Array(items)) => {
                let bodies = robot.forward_kinematics(qj).map_err(LineError::from)?;
                let mut ext = vec![Wrench::zeros(); robot.dof() + 1];
                for (k, w) in items.iter().enumerate() {
                    let w = json_wrench(robot, k, w).map_err(LineError::from)?;
                    let (b, f) =
                        body_wrench(robot, &world_T_base, &bodies, &w.link, w.frame, &w.wrench)?;
                    ext[b] += f;
                }
                Some(ext)
            }
            Some(other) => {
                return Err(LineError::Input(format!(
                    "external_wrenches must be an array, got {}",
                    type_name(other)
                )))
            }
        };
        if let Some(contacts) =
            crate::contacts_cmd::case_contacts(robot, obj, &self.default_contacts)?
        {
            let mut derivatives = None;
            let (qdd, tau, wrenches) = match &self.graph {
                Some(ordering) => {
                    let (s, d) = self.contacts.solve(
                        robot,
                        ordering.as_ref(),
                        &known,
                        (&q, &qd),
                        (&qdd, &tau),
                        &contacts,
                        &gravity,
                        ext.as_deref(),
                        self.derivatives,
                    )?;
                    derivatives = d.as_ref().map(crate::output::derivatives_json);
                    s
                }
                None => classic::hybrid_contacts(
                    robot,
                    &mut self.data,
                    &q,
                    &qd,
                    &known,
                    &qdd,
                    &tau,
                    &contacts,
                    &gravity,
                    ext.as_deref(),
                )
                .map(|s| (s.qdd, s.tau, s.wrenches))
                .map_err(LineError::from)?,
            };
            let line = self.line((&q, &qd), (&qdd, &tau), derivatives);
            return Ok(with_contact_wrenches(line, json!(wrenches)));
        }
        let derivatives = match self.graph.clone() {
            Some(ordering) => self.solve_graph(
                ordering,
                &known,
                (&q, &qd),
                (&mut qdd, &mut tau),
                &gravity,
                ext.as_deref(),
            )?,
            None => classic::hybrid_ff_into(
                robot,
                &mut self.data,
                &q,
                &qd,
                &known,
                &gravity,
                ext.as_deref(),
                &mut qdd,
                &mut tau,
            )
            .map(|()| None)
            .map_err(LineError::from)?,
        };
        Ok(self.line((&q, &qd), (&qdd, &tau), derivatives))
    }

    /// One output line: the joints, q, q̇, q̈, τ, and the derivatives when asked for.
    fn line(
        &self,
        (q, qd): (&[f64], &[f64]),
        (qdd, tau): (&[f64], &[f64]),
        derivatives: Option<Value>,
    ) -> Value {
        let mut v = json!({
            "joints": self.names,
            "q": q,
            "qd": qd,
            "qdd": qdd,
            "tau": tau,
        });
        if let Some(d) = derivatives {
            v["derivatives"] = d;
        }
        v
    }
}

/// `line` with the contacts' wrenches (`"contact_wrenches"`, CONTRACT.md).
fn with_contact_wrenches(mut line: Value, wrenches: Value) -> Value {
    line["contact_wrenches"] = wrenches;
    line
}

/// The wrench the environment applies to a link, on its body (index `dof()` = the base), about
/// the body origin in body axes. `bodies`: the body poses in the base frame.
fn body_wrench(
    robot: &Robot,
    world_T_base: &Pose,
    bodies: &[Pose],
    link: &str,
    frame: WrenchFrame,
    wrench: &Wrench,
) -> Result<(usize, Wrench), LineError> {
    let l = robot.link(link).map_err(LineError::from)?;
    let (b, world_T_body) = match l.body {
        Some(b) => (b, world_T_base.compose(&bodies[b])),
        None => (robot.dof(), *world_T_base),
    };
    let f = match frame {
        WrenchFrame::Link => l.body_T_link.act_wrench(wrench),
        WrenchFrame::World => world_T_body.transpose_act_wrench(wrench),
    };
    Ok((b, f))
}
