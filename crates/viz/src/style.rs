//! Colours, labels and the paper-like layout (one column per link, one row per kind).

use fgdyn_dynamics::{DynamicsGraph, FactorRole, Known, VarKind};
use fgdyn_elim::{FactorId, VarId};

/// Stroke colour of each kind of variable.
pub(crate) fn colour(kind: VarKind) -> &'static str {
    match kind {
        VarKind::Tau | VarKind::LoopTau => "#d95f02",
        VarKind::Wrench | VarKind::LoopWrench | VarKind::ContactMultiplier => "#1b9e77",
        VarKind::TwistAccel => "#2b6cb0",
        VarKind::Qdd | VarKind::LoopQdd => "#7570b3",
    }
}

/// Fill tint of a stroke colour.
pub(crate) fn tint(colour: &str) -> &'static str {
    match colour {
        "#d95f02" => "#fde0c5",
        "#1b9e77" => "#c8eedf",
        "#2b6cb0" => "#cfe0f5",
        "#7570b3" => "#e0def3",
        "#555555" => "#e6e6e6",
        _ => "#eeeeee",
    }
}

/// Forward-pass and backward-pass edge colours.
pub(crate) const FORWARD: &str = "#2b6cb0";
pub(crate) const BACKWARD: &str = "#c0392b";
/// Fill-in blocks of the matrix picture and fill-in edges.
pub(crate) const FILL: &str = "#e31a1c";
/// Known quantities that are no variable of the graph (V̇₀).
pub(crate) const KNOWN: &str = "#555555";

/// The digits of `n` as Unicode subscripts.
pub(crate) fn sub(n: usize) -> String {
    n.to_string()
        .chars()
        .map(|c| char::from_u32(0x2080 + c.to_digit(10).unwrap()).unwrap())
        .collect()
}

/// Two indices as a subscript pair: `₂₁`, or `₁₂,₁₁` when either has several digits.
pub(crate) fn sub2(a: usize, b: usize) -> String {
    if a < 10 && b < 10 {
        format!("{}{}", sub(a), sub(b))
    } else {
        format!("{},{}", sub(a), sub(b))
    }
}

/// The symbol of a kind: `τ`, `F`, `V̇`, `q̈`.
pub(crate) fn symbol(kind: VarKind) -> &'static str {
    match kind {
        VarKind::Tau | VarKind::LoopTau => "τ",
        VarKind::Wrench | VarKind::LoopWrench => "F",
        VarKind::ContactMultiplier => "μ",
        VarKind::TwistAccel => "V\u{307}",
        VarKind::Qdd | VarKind::LoopQdd => "q\u{308}",
    }
}

/// The label of variable (kind, 0-based index): `τ₁`, `F₁`, `V̇₁`, `q̈₁`.
pub(crate) fn label(kind: VarKind, i: usize) -> String {
    format!("{}{}", symbol(kind), sub(i + 1))
}

/// Whether (kind, index) of [`DynamicsGraph::var_info`] is the floating base, "link 0"
/// (`Vdot[0]`, `F[0]`: index `robot.dof()`).
pub(crate) fn is_base(g: &DynamicsGraph, kind: VarKind, i: usize) -> bool {
    matches!(kind, VarKind::TwistAccel | VarKind::Wrench) && i >= g.robot().dof()
}

/// The number a variable is shown with: the paper's 1-based link/joint/loop index, 0 for the
/// floating base (link 0) and for `μ₀`.
pub(crate) fn number(g: &DynamicsGraph, kind: VarKind, i: usize) -> usize {
    if is_base(g, kind, i) || kind == VarKind::ContactMultiplier {
        0
    } else {
        i + 1
    }
}

/// The label of variable (kind, index of [`DynamicsGraph::var_info`]) of `g`: `V̇₀`, `F₀` for
/// the floating base, `μ₀`, loop variables `Fₗ₁`, the others as [`label`].
pub(crate) fn label_of(g: &DynamicsGraph, kind: VarKind, i: usize) -> String {
    let loop_mark = if kind.is_loop() { "\u{2097}" } else { "" };
    format!("{}{loop_mark}{}", symbol(kind), sub(number(g, kind, i)))
}

/// The label of a graph variable.
pub(crate) fn var_label(g: &DynamicsGraph, v: VarId) -> String {
    let (k, i) = g.var_info(v);
    label_of(g, k, i)
}

/// An ASCII DOT id of a variable: `tau1`, `F1`, `Vdot1`, `qdd1`.
pub(crate) fn var_id(kind: VarKind, i: usize) -> String {
    format!("{}{}", kind.prefix(), i + 1)
}

/// [`var_id`] of a variable of `g`: `Vdot0`, `F0` for the floating base, `mu0`.
pub(crate) fn var_id_of(g: &DynamicsGraph, kind: VarKind, i: usize) -> String {
    format!("{}{}", kind.prefix(), number(g, kind, i))
}

/// What a variable belongs to, for titles: `link "name"`, `joint "name"`, `floating base
/// "name"`.
pub(crate) fn owner(g: &DynamicsGraph, kind: VarKind, i: usize) -> String {
    let robot = g.robot();
    if is_base(g, kind, i) {
        let name = robot
            .floating_base
            .as_ref()
            .map_or("", |f| f.body.name.as_str());
        return format!("floating base \"{name}\"");
    }
    match kind {
        VarKind::TwistAccel if i < robot.bodies.len() => {
            format!("link \"{}\"", robot.bodies[i].name)
        }
        _ if i < robot.joints.len() => format!("joint \"{}\"", robot.joints[i].name),
        _ => String::new(),
    }
}

/// Whether a variable kind is a motion quantity (V̇, q̈) as opposed to a force (F, τ).
pub(crate) fn is_motion(kind: VarKind) -> bool {
    matches!(kind, VarKind::TwistAccel | VarKind::Qdd)
}

/// Column spacing and row spacing in pixels.
pub(crate) const CW: f64 = 110.0;
pub(crate) const RH: f64 = 92.0;

/// The paper-like layout: one column per body/joint from a depth-first walk of the tree (a
/// branch gets the next free columns; column 0 is the base), one row per kind of variable, top
/// to bottom τ, F, V̇, q̈.
pub(crate) struct Layout {
    /// Column of every body/joint (1-based; 0 is the base).
    pub col: Vec<usize>,
}

impl Layout {
    pub(crate) fn new(g: &DynamicsGraph) -> Layout {
        Self::from_robot(g.robot())
    }

    /// The layout of a robot's (spanning) tree.
    pub(crate) fn from_robot(robot: &fgdyn_model::Robot) -> Layout {
        let n = robot.dof();
        let mut col = vec![0; n];
        let mut next = 1;
        let mut stack: Vec<usize> = robot.base_children.iter().rev().copied().collect();
        // Bodies unreachable from the base list (should not happen) still get a column.
        let mut seen = vec![false; n];
        while let Some(i) = stack.pop() {
            if seen[i] {
                continue;
            }
            seen[i] = true;
            col[i] = next;
            next += 1;
            stack.extend(robot.bodies[i].children.iter().rev().copied());
        }
        for i in 0..n {
            if !seen[i] {
                col[i] = next;
                next += 1;
            }
        }
        Layout { col }
    }

    pub(crate) fn row(kind: VarKind) -> f64 {
        match kind {
            VarKind::Tau | VarKind::LoopTau => 0.0,
            VarKind::Wrench | VarKind::LoopWrench | VarKind::ContactMultiplier => 1.0,
            VarKind::TwistAccel => 2.0,
            VarKind::Qdd | VarKind::LoopQdd => 3.0,
        }
    }

    /// Position of variable (kind, i).
    /// The floating base (index `robot.dof()`) is link 0, in column 0.
    pub(crate) fn pos(&self, kind: VarKind, i: usize) -> (f64, f64) {
        (self.column(i) as f64 * CW, Self::row(kind) * RH)
    }

    /// Column of body/joint `i`; 0 for the floating base (`i == robot.dof()`).
    pub(crate) fn column(&self, i: usize) -> usize {
        self.col.get(i).copied().unwrap_or(0)
    }

    /// Position of the base acceleration V̇₀ (known).
    pub(crate) fn base_pos(&self) -> (f64, f64) {
        (0.0, Self::row(VarKind::TwistAccel) * RH)
    }

    /// Positions of the three factors (5), (6), (7) of body/joint `i`: the acceleration
    /// factor on the V̇ row half a column towards the parent, the wrench factor on the F row
    /// half a column towards the children, the torque factor between τ and F.
    pub(crate) fn factor_pos(&self, i: usize) -> [(f64, f64); 3] {
        Self::factor_pos_at(self.column(i) as f64 * CW, -1.0)
    }

    /// [`Layout::factor_pos`] for a body/joint at `x` whose parent lies in direction `dir`
    /// (−1 left, +1 right): (5) half a column towards the parent, (6) half a column away.
    pub(crate) fn factor_pos_at(x: f64, dir: f64) -> [(f64, f64); 3] {
        [
            (x + dir * CW / 2.0, Self::row(VarKind::TwistAccel) * RH),
            (x - dir * CW / 2.0, Self::row(VarKind::Wrench) * RH),
            (x, (Self::row(VarKind::Tau) + 0.5) * RH),
        ]
    }
}

/// The floating base's wrench balance, eq. (6) of link 0 ([`FactorRole::Wrench`]`(dof)`).
pub(crate) fn base_factor(g: &DynamicsGraph) -> Option<FactorId> {
    let n = g.robot().dof();
    g.robot().floating_base.as_ref()?;
    (0..g.graph().num_factors())
        .map(FactorId)
        .find(|&f| g.factor_role(f) == FactorRole::Wrench(n))
}

/// The known joint quantity of joint `i` as (kind, label).
pub(crate) fn known_of(g: &DynamicsGraph, i: usize) -> VarKind {
    match g.known()[i] {
        Known::Qdd => VarKind::Qdd,
        Known::Tau => VarKind::Tau,
    }
}
