//! Elimination orderings of the dynamics graph: the paper's named ones (generalised from chains
//! to trees) and every generic one of `fgdyn-elim` — their names; the variable order each
//! gives a graph is `graph/orderings.rs`'.

use crate::DynamicsError;
use fgdyn_elim::OrderingMethod;

/// An elimination ordering for a dynamics graph.
///
/// Named orderings follow the paper; "n…1" means reverse joint order (tips before their
/// parents, so in a tree every child comes before its parent) and "1…n" joint order (parents
/// first, Pinocchio's depth-first order). Variables that are known in a problem are skipped.
///
/// * [`Ordering::Rnea`] (Fig. 5, inverse dynamics): `τ_n…τ_1`, then `F_1…F_n`, then `V̇_n…V̇_1`
///   (then any unknown `q̈_n…q̈_1`). Back-substitution runs `V̇_1…V̇_n` (RNEA's forward pass),
///   `F_n…F_1` (its backward pass), then `τ`.
/// * [`Ordering::Crba`] (Fig. 7a, forward dynamics): unknown `τ_n…τ_1`, all wrenches `F_n…F_1`
///   (each `F_i` becomes a sum over its subtree: the composite rigid body), all twist
///   accelerations `V̇_1…V̇_n` (each `V̇_i` becomes `Σ_{j ≤ i} J_ij q̈_j` + bias: the Jacobian),
///   then all `q̈_n…q̈_1`: what is left is the dense system `M q̈ = τ − h`, as in CRBA.
/// * [`Ordering::Aba`] (Fig. 7b, forward dynamics): for `i = n…1` the group `τ_i` (if unknown),
///   `F_i`, `V̇_i`, `q̈_i` (if unknown): each step forms body `i`'s articulated inertia.
///
/// A floating base's unknowns are the root joint's: its wrench `F_0` comes where `τ_0` would
/// and its acceleration `V̇_0` where `q̈_0` would (last).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Ordering {
    /// The RNEA ordering (paper Fig. 5).
    Rnea,
    /// The CRBA ordering (paper Fig. 7a).
    Crba,
    /// The ABA ordering (paper Fig. 7b).
    Aba,
    /// A generic ordering of `fgdyn-elim` (natural, colamd, amd, nd, md).
    Generic(OrderingMethod),
    /// A user-given list of variable names (`Vdot[2]`, `F[link2]`, `qdd[joint1]`, ...).
    Custom(Vec<String>),
}

impl Ordering {
    /// Every named and generic ordering (not custom).
    pub fn all() -> Vec<Ordering> {
        vec![
            Ordering::Rnea,
            Ordering::Crba,
            Ordering::Aba,
            Ordering::Generic(OrderingMethod::Natural),
            Ordering::Generic(OrderingMethod::Colamd),
            Ordering::Generic(OrderingMethod::Amd),
            Ordering::Generic(OrderingMethod::NestedDissection),
            Ordering::Generic(OrderingMethod::MinDegree),
        ]
    }

    /// Its name: `rnea`, `crba`, `aba`, `natural`, `colamd`, `amd`, `nd`, `md` or `custom`.
    pub fn name(&self) -> &'static str {
        match self {
            Ordering::Rnea => "rnea",
            Ordering::Crba => "crba",
            Ordering::Aba => "aba",
            Ordering::Generic(m) => m.name(),
            Ordering::Custom(_) => "custom",
        }
    }
}

/// What [`crate::DynamicsGraph::plan`] takes: an [`Ordering`], or a generic
/// [`OrderingMethod`] of `fgdyn-elim` (the same as [`Ordering::Generic`]).
pub trait ToOrdering {
    /// The ordering.
    fn to_ordering(&self) -> std::borrow::Cow<'_, Ordering>;
}

impl ToOrdering for Ordering {
    fn to_ordering(&self) -> std::borrow::Cow<'_, Ordering> {
        std::borrow::Cow::Borrowed(self)
    }
}

impl ToOrdering for OrderingMethod {
    fn to_ordering(&self) -> std::borrow::Cow<'_, Ordering> {
        std::borrow::Cow::Owned(match self {
            OrderingMethod::Custom(names) => Ordering::Custom(names.clone()),
            m => Ordering::Generic(m.clone()),
        })
    }
}

impl std::str::FromStr for Ordering {
    type Err = DynamicsError;
    /// Parses a name; `custom` needs the list, so build [`Ordering::Custom`] directly.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "rnea" => Ok(Ordering::Rnea),
            "crba" => Ok(Ordering::Crba),
            "aba" => Ok(Ordering::Aba),
            "custom" => Err(DynamicsError::Ordering(
                "the custom ordering needs a list of variable names (--ordering-file)".into(),
            )),
            other => match other.parse::<OrderingMethod>() {
                Ok(OrderingMethod::Custom(_)) | Err(_) => Err(DynamicsError::Ordering(format!(
                    "unknown ordering \"{s}\" (expected rnea, crba, aba, natural, colamd, amd, nd, md or custom)"
                ))),
                Ok(m) => Ok(Ordering::Generic(m)),
            },
        }
    }
}
