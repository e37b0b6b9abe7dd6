//! [`Data`]: the per-robot buffers every algorithm works in (Pinocchio's Model/Data split; a
//! floating base's in [`BaseData`]), and
//! the allocating forms of the `*_into` functions built on fresh buffers.

use crate::frames::{JointFrame, Xform};
use crate::{ClassicError, Gravity, Known};
use fgdyn_model::Robot;
use fgdyn_spatial::{ArticulatedInertia, Inertia, OriginInertia, Pose, Twist, Vec6, Wrench};
use nalgebra::DMatrix;

/// The signature the one-input `*_into` algorithms share (`rnea_into`, `aba_into`,
/// `forward_dynamics_crba_into` and the free-flyer `rnea_ff_into`, `aba_ff_into`):
/// `(robot, data, q, q̇, q̈ or τ, gravity, ext, out)`.
pub type SolveInto = fn(
    &Robot,
    &mut Data,
    &[f64],
    &[f64],
    &[f64],
    &Gravity,
    Option<&[Wrench]>,
    &mut [f64],
) -> Result<(), ClassicError>;

/// Per-robot buffers for every algorithm here. Make one per robot and thread, reuse it.
#[derive(Clone, Debug)]
pub struct Data {
    /// `parent_T_child(q_i)` of every joint, as of the last RNEA/ABA-type pass (`crba_into`
    /// moves its quantities by factored joint transforms and leaves this as it was).
    pub parent_T_body: Vec<Pose>,
    /// Body twists `V_i`.
    pub twist: Vec<Twist>,
    /// Body twist accelerations `V̇_i` (including the fictitious gravity acceleration in RNEA and ABA).
    pub twist_accel: Vec<Twist>,
    /// Wrenches `F_i` transmitted from the parent through joint `i`.
    pub wrench: Vec<Wrench>,
    /// Velocity-product accelerations `c_i = ad(V_i) A_i q̇_i`.
    pub(crate) bias_accel: Vec<Twist>,
    /// Articulated inertias `I^A_i`.
    pub(crate) art_inertia: Vec<ArticulatedInertia>,
    /// The rigid-body inertias `G_i` as 6×6 blocks (fixed per robot).
    pub(crate) rigid_inertia: Vec<ArticulatedInertia>,
    /// Articulated bias wrenches `p^A_i`.
    pub(crate) art_bias: Vec<Wrench>,
    /// `U_i = I^A_i A_i`.
    pub(crate) u_vec: Vec<Vec6>,
    /// `D_i = A_iᵀ U_i`.
    pub(crate) d_inv: Vec<f64>,
    /// `u_i = τ_i − A_iᵀ p^A_i`.
    pub(crate) u_scalar: Vec<f64>,
    /// Composite rigid-body inertias.
    pub(crate) composite: Vec<OriginInertia>,
    /// Scratch of the articulated pass's second pivot test (`hybrid::subtree_axis_inertia`).
    pub(crate) subtree_inertia: Vec<ArticulatedInertia>,
    /// The rigid-body inertias in composable form (fixed per robot).
    pub(crate) origin_inertia: Vec<OriginInertia>,
    /// The joint-space inertia matrix from the last [`crate::crba_into`].
    pub mass_matrix: DMatrix<f64>,
    /// Scratch vector of length n.
    pub(crate) scratch: Vec<f64>,
    /// n zeros (never written).
    pub(crate) zeros: Vec<f64>,
    /// `Known::Tau` n times (ABA as hybrid dynamics).
    pub(crate) all_tau: Vec<Known>,
    /// End (exclusive) of each joint's subtree `i..subtree_end[i]` (depth-first numbering).
    pub(crate) subtree_end: Vec<usize>,
    /// CRBA: column `j` of `M` as a wrench, in the frame of the joint it has been carried to.
    pub(crate) col_force: Vec<Wrench>,
    /// The constant factors of every joint's transform (fixed per robot).
    pub(crate) joint_frame: Vec<JointFrame>,
    /// CRBA: `parent_T_body(q_i)` in factored form.
    pub(crate) xform: Vec<Xform>,
    /// The floating base's quantities (unused for a fixed base).
    pub base: BaseData,
}

impl Data {
    /// Buffers sized for `robot`.
    pub fn new(robot: &Robot) -> Data {
        let n = robot.dof();
        Data {
            parent_T_body: vec![Pose::identity(); n],
            twist: vec![Twist::zeros(); n],
            twist_accel: vec![Twist::zeros(); n],
            wrench: vec![Wrench::zeros(); n],
            bias_accel: vec![Twist::zeros(); n],
            art_inertia: vec![ArticulatedInertia::zero(); n],
            rigid_inertia: robot
                .bodies
                .iter()
                .map(|b| ArticulatedInertia::from_inertia(&b.inertia))
                .collect(),
            art_bias: vec![Wrench::zeros(); n],
            u_vec: vec![Vec6::zeros(); n],
            d_inv: vec![0.0; n],
            u_scalar: vec![0.0; n],
            composite: vec![OriginInertia::zero(); n],
            subtree_inertia: vec![ArticulatedInertia::zero(); n],
            origin_inertia: robot
                .bodies
                .iter()
                .map(|b| OriginInertia::from_inertia(&b.inertia))
                .collect(),
            mass_matrix: DMatrix::zeros(n, n),
            scratch: vec![0.0; n],
            zeros: vec![0.0; n],
            all_tau: vec![Known::Tau; n],
            subtree_end: subtree_ends(robot),
            col_force: vec![Wrench::zeros(); n],
            joint_frame: (0..n).map(|j| JointFrame::of(robot, j)).collect(),
            xform: vec![Xform::default(); n],
            base: BaseData::new(robot),
        }
    }

    /// The allocating form of an `*_into` function: `f` run on fresh buffers and an output of
    /// `len` zeros, which it fills.
    pub(crate) fn fresh_output(
        robot: &Robot,
        len: usize,
        f: impl FnOnce(&mut Data, &mut [f64]) -> Result<(), ClassicError>,
    ) -> Result<Vec<f64>, ClassicError> {
        let mut data = Data::new(robot);
        let mut out = vec![0.0; len];
        f(&mut data, &mut out)?;
        Ok(out)
    }

    /// The allocating form of a hybrid-dynamics `*_into` function: copies of the known `qdd`
    /// and `tau`, completed by `f` on fresh buffers.
    pub(crate) fn fresh_pair(
        robot: &Robot,
        qdd: &[f64],
        tau: &[f64],
        f: impl FnOnce(&mut Data, &mut [f64], &mut [f64]) -> Result<(), ClassicError>,
    ) -> Result<(Vec<f64>, Vec<f64>), ClassicError> {
        let mut data = Data::new(robot);
        let (mut qdd, mut tau) = (qdd.to_vec(), tau.to_vec());
        f(&mut data, &mut qdd, &mut tau)?;
        Ok((qdd, tau))
    }
}

/// `subtree_end[i]`: joints are numbered depth-first, so body `i`'s subtree is `i..subtree_end[i]`.
fn subtree_ends(robot: &Robot) -> Vec<usize> {
    let n = robot.dof();
    let mut size = vec![1usize; n];
    for i in (0..n).rev() {
        if let Some(p) = robot.joints[i].parent {
            size[p] += size[i];
        }
    }
    let end: Vec<usize> = (0..n).map(|i| i + size[i]).collect();
    for (j, joint) in robot.joints.iter().enumerate() {
        if let Some(p) = joint.parent {
            assert!(
                p < j && j < end[p],
                "joints are not numbered depth-first ({} under {})",
                joint.name,
                robot.joints[p].name
            );
        }
    }
    end
}

/// The floating base's per-call quantities (in the base frame, `[ω; v]` / `[m; f]`).
#[derive(Clone, Debug)]
pub struct BaseData {
    /// `world_T_base` of the last call.
    pub world_T_base: Pose,
    /// The base twist `V_B`.
    pub twist: Twist,
    /// The base twist acceleration `V̇_B` (without gravity).
    pub twist_accel: Twist,
    /// The wrench applied to the base through the root joint.
    pub wrench: Wrench,
    /// The base's rigid-body inertia (fixed per robot).
    pub(crate) inertia: Inertia,
    /// The same as a 6×6 block.
    pub(crate) rigid: ArticulatedInertia,
    /// The base's articulated inertia `I^A_B`.
    pub(crate) art_inertia: ArticulatedInertia,
    /// The base's articulated bias wrench `p^A_B`.
    pub(crate) art_bias: Wrench,
}

impl BaseData {
    pub(crate) fn new(robot: &Robot) -> BaseData {
        let inertia = robot
            .floating_base
            .as_ref()
            .map_or_else(Inertia::zero, |f| f.body.inertia);
        BaseData {
            world_T_base: Pose::identity(),
            twist: Twist::zeros(),
            twist_accel: Twist::zeros(),
            wrench: Wrench::zeros(),
            inertia,
            rigid: ArticulatedInertia::from_inertia(&inertia),
            art_inertia: ArticulatedInertia::zero(),
            art_bias: Wrench::zeros(),
        }
    }
}
