//! [`ClassicError`], the errors of every algorithm of the crate (each names the joint, contact
//! or vector at fault).

use fgdyn_model::QueryError;

/// Errors of the classical algorithms.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ClassicError {
    /// Bad input vector.
    #[error(transparent)]
    Input(#[from] QueryError),
    /// External wrenches must be given for every body (or not at all).
    #[error("external wrenches: {got} given but the robot has {expected} bodies")]
    WrenchCount {
        /// Number given.
        got: usize,
        /// Number of bodies.
        expected: usize,
    },
    /// Forward dynamics cannot determine q̈ of a joint whose subtree has no inertia about its axis.
    #[error("joint \"{joint}\" moves a subtree with no inertia along its axis (articulated inertia {inertia:.3e}): its acceleration is undetermined")]
    MasslessSubtree {
        /// The joint.
        joint: String,
        /// The articulated inertia seen by the joint.
        inertia: f64,
    },
    /// The joint-space inertia matrix is not positive definite.
    #[error("the joint-space inertia matrix is singular at joint \"{joint}\" (pivot {pivot:.3e}): the joint moves a subtree with no inertia along its axis")]
    SingularInertia {
        /// The joint whose pivot failed.
        joint: String,
        /// The pivot.
        pivot: f64,
    },
    /// A free-flyer algorithm (`*_ff`) was called for a fixed-base robot.
    #[error("robot \"{robot}\" has no floating base (use Robot::with_floating_base) for the free-flyer algorithms")]
    NoFloatingBase {
        /// The robot.
        robot: String,
    },
    /// A fixed-base algorithm was called for a floating-base robot.
    #[error("robot \"{robot}\" has a floating base: use the free-flyer algorithms (rnea_ff, aba_ff, hybrid_ff, ...)")]
    FloatingBase {
        /// The robot.
        robot: String,
    },
    /// Contacts whose rows of the contact Jacobian are linearly dependent (they constrain the
    /// same motion), so the contact wrenches are not determined.
    #[error("rank-deficient contacts: {contacts} constrain dependent motions (contact Jacobian of rank {rank} for {rows} rows, over the joints whose qdd is solved): the contact wrenches are undetermined; remove a redundant contact, use point contacts, or solve more joints' qdd")]
    RankDeficientContacts {
        /// The contacts, up to the first dependent one, with their kinds.
        contacts: String,
        /// The rank of the stacked contact Jacobian.
        rank: usize,
        /// Its rows.
        rows: usize,
    },
    /// The given q̈ of inverse dynamics with contacts moves a contact (`J q̈ + γ ≠ 0`).
    #[error("qdd is not consistent with contact \"{link}\": its acceleration J qdd + J̇ qd is {violation:.3e}, not 0 (the contacts hold the links: give a qdd with zero contact acceleration)")]
    ContactAccel {
        /// The contact link with the largest violation.
        link: String,
        /// Its largest component of `J q̈ + γ`.
        violation: f64,
    },
    /// Inverse dynamics with contacts: the contact wrenches cannot supply the wrench the
    /// unactuated base needs for the given q̈.
    #[error("the unactuated base needs a wrench the contacts ({contacts}) cannot apply for this qdd (residual {residual:.3e} of the 6 base rows): too few or degenerate contacts for this motion")]
    UnsupportedBase {
        /// The contacts.
        contacts: String,
        /// The largest residual of the base rows.
        residual: f64,
    },
    /// Hybrid dynamics with contacts and a q̈-known floating base: the accelerations of the
    /// joints with known τ are not determined.
    #[error("hybrid dynamics with contacts ({contacts}) and a base whose qdd is given: the qdd of the joints with known tau are not determined; give tau of the root (0) instead, or more qdd")]
    UndeterminedHybrid {
        /// The contacts.
        contacts: String,
    },
    /// A contact resolved on another robot (its body index does not exist here).
    #[error("contact on link \"{link}\" was not resolved on robot \"{robot}\" (Robot::contact)")]
    ForeignContact {
        /// The link.
        link: String,
        /// The robot.
        robot: String,
    },
    /// The joint-space inertia matrix is not positive definite (a joint moves a subtree with no
    /// inertia), in the dense solves with contacts.
    #[error("the joint-space inertia matrix is not positive definite: a joint moves a subtree with no inertia along its axis, so the accelerations are undetermined")]
    NotPositiveDefinite,
    /// A contact wrench is not finite (overflow).
    #[error("the wrench of contact \"{link}\" is not finite ({value}): the input overflows")]
    ContactOverflow {
        /// The contact link.
        link: String,
        /// The value.
        value: f64,
    },
    /// A result is not finite (overflow).
    #[error("{what} of joint \"{joint}\" is not finite ({value}): the input overflows")]
    Overflow {
        /// Which quantity.
        what: &'static str,
        /// The joint.
        joint: String,
        /// The value.
        value: f64,
    },
}
