//! The generator's sample states: where the symbolic program is valued (`expr::Tape`), its
//! pivot rows chosen and its result checked against the plan executor. A closed mechanism's
//! samples close its loops (eq. 5 around each loop at position and velocity level), as the
//! states it will be run at.

use fgdyn_dynamics::{DynamicsGraph, LoopProblem, LoopSpec, PlaneMode};
use fgdyn_model::floating::{v_from_twist, ROOT_NQ, ROOT_NV};
use fgdyn_model::Robot;
use fgdyn_spatial::{screw_exp, unit_quat_from_rot, Twist, Vec6};

/// A deterministic pseudo-random state in [−1, 1] (the sample of the generation-time checks).
pub(crate) fn sample(n: usize, seed: u64) -> Vec<f64> {
    let mut s = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (0..n)
        .map(|_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        })
        .collect()
}

/// Tree `q`, `q̇` that close the loops of `g` with the base at rest at the world origin: the
/// first `m` joints' q and qd from the samples (scaled to ±0.4, near the assembled configuration
/// of the model), the others from the closures (`DynamicsGraph::assemble`); `m` the mobility
/// of the tree joints (without a floating base's 6). `None` if no draw assembles.
fn tree_assembled(g: &DynamicsGraph, seed: u64) -> Option<(Vec<f64>, Vec<f64>)> {
    let n = g.robot().dof();
    let root = if g.robot().floating_base.is_some() {
        ROOT_NV as i64
    } else {
        0
    };
    let m = (g.mobility() - root).clamp(0, n as i64) as usize;
    // A floating base's root given at rest at the world origin (a loop to the world needs the
    // root's entries); the tree's entries returned.
    let (oq, ov) = if root > 0 { (ROOT_NQ, ROOT_NV) } else { (0, 0) };
    let (root_q, root_qd) = (
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0].map(Some),
        [Some(0.0); ROOT_NV],
    );
    (0..8).find_map(|k| {
        let (q, qd) = (sample(n, seed + 100 * k), sample(n, seed + 100 * k + 50));
        let given = |root: &[Option<f64>], v: &[f64], s: f64| -> Vec<Option<f64>> {
            let tree = (0..n).map(|j| (j < m).then_some(s * v[j]));
            root.iter().copied().chain(tree).collect()
        };
        let (q, qd) = g
            .assemble(
                &given(&root_q[..oq], &q, 0.4),
                &given(&root_qd[..ov], &qd, 1.0),
            )
            .ok()?;
        Some((q[oq..].to_vec(), qd[ov..].to_vec()))
    })
}

/// A state of a closed mechanism that closes its loops, `(q, q̇)` of `nq`, `nv` entries
/// (`None` if no draw assembles). A fixed base: [`tree_assembled`]. A floating base: loops
/// between two bodies see relative poses and twists only, so the tree state is assembled
/// without the loops to the world and the root pose and twist are free — drawn, unless one
/// loop closes to the world: then they are those that close it (position: `P_T_C =
/// exp([A] θ)`, so `w_t_0 = w_T_P exp([A] θ) (0_T_C)⁻¹` for a world parent side and `w_t_0 =
/// w_T_C exp([A] θ)⁻¹ (0_T_P)⁻¹` for a world child side; velocity: the body side's twist gives
/// the relative twist `A θ̇` (a point closure: plus a drawn relative angular velocity), `θ`,
/// `θ̇` drawn). Several loops to the world: the root at rest at the world origin, the tree
/// assembled with every loop.
pub(crate) fn assembled(g: &DynamicsGraph, seed: u64) -> Option<(Vec<f64>, Vec<f64>)> {
    let robot = g.robot();
    if robot.floating_base.is_none() {
        return tree_assembled(g, seed);
    }
    let specs: Vec<&LoopSpec> = g.loop_specs().collect();
    let to_world = |s: &&LoopSpec| s.parent.is_none() || s.child.is_none();
    let world: Vec<&LoopSpec> = specs.iter().copied().filter(to_world).collect();
    let root = sample(ROOT_NQ + ROOT_NV + 5, seed + 77);
    let (q_root, v0, (qt, qdt)) = match world.as_slice() {
        [] => {
            let norm = root[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
            let mut q_root = root[..ROOT_NQ].to_vec();
            q_root[3..].iter_mut().for_each(|x| *x /= norm);
            let v0 = fgdyn_model::floating::twist_from_v(&root[ROOT_NQ..ROOT_NQ + ROOT_NV]);
            (q_root, v0, tree_assembled(g, seed)?)
        }
        [s] => {
            let others: Vec<LoopSpec> = (specs.iter())
                .filter(|s| !to_world(s))
                .map(|s| (*s).clone())
                .collect();
            let assembler =
                DynamicsGraph::with_loops(robot, &others, LoopProblem::forward(robot)).ok()?;
            let tree = tree_assembled(&assembler, seed)?;
            let extra = &root[ROOT_NQ + ROOT_NV..];
            let (q_root, v0) = closing_root(robot, s, &tree, extra)?;
            (q_root, v0, tree)
        }
        _ => {
            let q_root = vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0];
            (q_root, Twist::zeros(), tree_assembled(g, seed)?)
        }
    };
    let q = q_root.into_iter().chain(qt).collect();
    let qd = v_from_twist(&v0).into_iter().chain(qdt).collect();
    Some((q, qd))
}

/// The root pose `[x, y, z, qx, qy, qz, qw]` and twist that close the loop `s` to the world at
/// the tree state `(qt, qdt)`, with `θ = x[0]`, `θ̇ = x[1]` (a point closure: the relative
/// angular velocity `x[2..5]`); see [`assembled`].
fn closing_root(
    robot: &Robot,
    s: &LoopSpec,
    (qt, qdt): &(Vec<f64>, Vec<f64>),
    x: &[f64],
) -> Option<(Vec<f64>, Twist)> {
    let fk = robot.forward_kinematics(qt).ok()?;
    // Body twists with the base at rest (eq. 4).
    let mut tw: Vec<Twist> = Vec::with_capacity(robot.dof());
    for (i, joint) in robot.joints.iter().enumerate() {
        let parent = joint.parent.map_or(Twist::zeros(), |p| tw[p]);
        let v = robot.joint_transform(i, qt[i]).inverse().act_twist(&parent);
        tw.push(v + joint.screw_axis * qdt[i]);
    }
    let p_t_c = screw_exp(&s.screw_axis, x[0]);
    let mut rel = s.screw_axis * x[1];
    if s.plane == PlaneMode::Point {
        rel += Vec6::new(x[2], x[3], x[4], 0.0, 0.0, 0.0);
    }
    // The body side, its base-frame pose 0_T_side, the twist it must have, the root pose.
    let (side, want, w_t_0) = match (s.parent, s.child) {
        (None, Some(b)) => {
            let o_t_c = fk[b].compose(&s.child_T_joint);
            let w_t_0 = s.parent_T_joint.compose(&p_t_c).compose(&o_t_c.inverse());
            (b, s.child_T_joint.act_twist(&rel), w_t_0)
        }
        (Some(a), None) => {
            let o_t_p = fk[a].compose(&s.parent_T_joint);
            let w_t_0 = (s.child_T_joint.compose(&p_t_c.inverse())).compose(&o_t_p.inverse());
            (a, -s.parent_T_joint.compose(&p_t_c).act_twist(&rel), w_t_0)
        }
        _ => return None,
    };
    // V_side = Ad(side_T_0) V_0 + V_side(V_0 = 0).
    let v0 = fk[side].act_twist(&(want - tw[side]));
    let p = w_t_0.trans;
    let mut q_root = vec![p.x, p.y, p.z];
    q_root.extend(unit_quat_from_rot(&w_t_0.rot));
    Some((q_root, v0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use fgdyn_spatial::{Pose, Vec3};

    /// Several loops to the world on a floating base: the sample is the root at rest at the
    /// world origin and a tree that closes every loop there (the root's entries passed to
    /// `assemble`, which refuses tree entries alone for loops to the world on a floating base).
    #[test]
    fn several_world_loops_on_a_floating_base_assemble_at_the_origin() {
        const URDF: &str = r#"<robot name="two_arms">
          <link name="trunk"><inertial><mass value="4.0"/>
            <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.3"/></inertial></link>
          <link name="a"><inertial><origin xyz="0 0 0.2"/><mass value="1.0"/>
            <inertia ixx="0.03" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.01"/></inertial></link>
          <link name="b"><inertial><origin xyz="0.2 0 0"/><mass value="1.0"/>
            <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link>
          <joint name="ja" type="continuous"><parent link="trunk"/><child link="a"/>
            <origin xyz="0.1 0 0.1"/><axis xyz="0 1 0"/></joint>
          <joint name="jb" type="continuous"><parent link="trunk"/><child link="b"/>
            <origin xyz="-0.1 0 0.1"/><axis xyz="1 0 0"/></joint>
        </robot>"#;
        let robot = Robot::from_urdf_str(URDF, "two_arms.urdf")
            .unwrap()
            .with_floating_base();
        let fk = robot.forward_kinematics(&[0.0, 0.0]).unwrap();
        let tip = |name: &str, b: usize, p: Vec3| LoopSpec {
            name: name.into(),
            parent: None,
            parent_T_joint: Pose::from_translation(fk[b].transform_point(&p)),
            child: Some(b),
            child_T_joint: Pose::from_translation(p),
            screw_axis: Vec6::zeros(),
            plane: PlaneMode::Point,
        };
        let specs = [
            tip("ta", 0, Vec3::new(0.0, 0.0, 0.4)),
            tip("tb", 1, Vec3::new(0.0, 0.4, 0.0)),
        ];
        let g = DynamicsGraph::with_loops(&robot, &specs, LoopProblem::forward(&robot)).unwrap();
        let (q, qd) = assembled(&g, 3).expect("an assembled sample");
        assert_eq!(&q[..ROOT_NQ], &[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        assert_eq!(&qd[..ROOT_NV], &[0.0; ROOT_NV]);
        let v = g.closure_violation(&q).unwrap();
        assert!(v.iter().all(|&x| x < 1e-9), "{v:?}");
    }
}
