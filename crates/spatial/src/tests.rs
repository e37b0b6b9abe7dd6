use super::*;
use approx::assert_relative_eq;
use proptest::prelude::*;

fn arb_vec3(r: f64) -> impl Strategy<Value = Vec3> {
    (-r..r, -r..r, -r..r).prop_map(|(a, b, c)| Vec3::new(a, b, c))
}
fn arb_vec6(r: f64) -> impl Strategy<Value = Vec6> {
    (arb_vec3(r), arb_vec3(r)).prop_map(|(a, b)| vec6(&a, &b))
}
fn arb_pose() -> impl Strategy<Value = Pose> {
    (arb_vec3(2.0), arb_vec3(3.2)).prop_map(|(t, rpy)| Pose::from_xyz_rpy(t, rpy))
}
fn arb_inertia() -> impl Strategy<Value = Inertia> {
    (
        0.01..10.0f64,
        arb_vec3(1.0),
        arb_vec3(1.0),
        0.01..1.0f64,
        0.01..1.0f64,
    )
        .prop_map(|(m, c, rpy, a, b)| {
            let d = Mat3::from_diagonal(&Vec3::new(a, b, a + b * 0.5));
            Inertia::from_inertial_frame(m, &Pose::from_xyz_rpy(c, rpy), &d)
        })
}

fn close6(a: &Mat6, b: &Mat6) {
    assert_relative_eq!(a, b, epsilon = 1e-10, max_relative = 1e-10);
}

proptest! {
    #[test]
    fn ad_of_product_is_product_of_ad(t1 in arb_pose(), t2 in arb_pose()) {
        close6(&(t1 * t2).adjoint(), &(t1.adjoint() * t2.adjoint()));
    }

    #[test]
    fn ad_of_inverse_is_inverse_of_ad(t in arb_pose()) {
        close6(&(t.inverse().adjoint() * t.adjoint()), &Mat6::identity());
        close6(&t.inverse().adjoint(), &t.adjoint().try_inverse().unwrap());
    }

    #[test]
    fn adjoint_conjugates_small_adjoint(t in arb_pose(), v in arb_vec6(2.0)) {
        let lhs = t.adjoint() * ad(&v) * t.inverse().adjoint();
        close6(&lhs, &ad(&t.act_twist(&v)));
    }

    #[test]
    fn structured_forms_match_matrices(t in arb_pose(), v in arb_vec6(2.0), f in arb_vec6(2.0), g in arb_inertia()) {
        let ad_t = t.adjoint();
        assert_relative_eq!(t.act_twist(&v), ad_t * v, epsilon = 1e-12);
        assert_relative_eq!(t.inv_act_twist(&v), t.inverse().adjoint() * v, epsilon = 1e-12);
        assert_relative_eq!(t.transpose_act_wrench(&f), ad_t.transpose() * f, epsilon = 1e-12);
        assert_relative_eq!(t.act_wrench(&f), t.inverse().adjoint().transpose() * f, epsilon = 1e-12);
        assert_relative_eq!(ad_mul(&v, &f), ad(&v) * f, epsilon = 1e-12);
        assert_relative_eq!(ad_transpose_mul(&v, &f), ad(&v).transpose() * f, epsilon = 1e-12);
        assert_relative_eq!(g.mul_twist(&v), g.matrix() * v, epsilon = 1e-10);
    }

    #[test]
    fn derivative_of_adjoint_along_twist_is_ad(t in arb_pose(), v in arb_vec6(1.0)) {
        // d/dt Ad(T exp([V] t)) at t = 0 equals Ad(T) ad(V).
        let h = 1e-6;
        let plus = (t * screw_exp_general(&v, h)).adjoint();
        let minus = (t * screw_exp_general(&v, -h)).adjoint();
        let numeric = (plus - minus) / (2.0 * h);
        let analytic = t.adjoint() * ad(&v);
        assert_relative_eq!(numeric, analytic, epsilon = 1e-6);
    }

    #[test]
    fn power_is_frame_invariant(t in arb_pose(), v in arb_vec6(2.0), f in arb_vec6(2.0)) {
        // V_a = Ad(a_T_b) V_b and F_b = Ad(a_T_b)ᵀ F_a give F_aᵀ V_a = F_bᵀ V_b.
        let va = t.act_twist(&v);
        let fb = t.transpose_act_wrench(&f);
        assert_relative_eq!(f.dot(&va), fb.dot(&v), epsilon = 1e-10, max_relative = 1e-10);
    }

    #[test]
    fn inertia_transform_matches_adjoint_form(t in arb_pose(), g in arb_inertia()) {
        // G_a = Ad(b_T_a)ᵀ G_b Ad(b_T_a)
        let ga = g.transformed(&t).matrix();
        let b_T_a = t.inverse();
        close6(&ga, &(b_T_a.adjoint().transpose() * g.matrix() * b_T_a.adjoint()));
    }

    #[test]
    fn inertia_sum_is_matrix_sum(g1 in arb_inertia(), g2 in arb_inertia()) {
        close6(&g1.add(&g2).matrix(), &(g1.matrix() + g2.matrix()));
    }

    #[test]
    fn screw_exp_of_revolute_and_prismatic(axis in arb_vec3(1.0), q in -3.0..3.0f64) {
        prop_assume!(axis.norm() > 0.1);
        let axis = axis.normalize();
        let r = screw_exp(&screw_axis(true, &axis), q);
        assert_relative_eq!(r.rot, exp_revolute(&axis, q).rot, epsilon = 1e-12);
        assert_relative_eq!(r.trans, Vec3::zeros(), epsilon = 1e-12);
        let p = screw_exp(&screw_axis(false, &axis), q);
        assert_relative_eq!(p.trans, axis * q, epsilon = 1e-12);
        // The rotation is orthonormal with determinant one.
        assert_relative_eq!(r.rot * r.rot.transpose(), Mat3::identity(), epsilon = 1e-12);
        assert_relative_eq!(r.rot.determinant(), 1.0, epsilon = 1e-12);
    }
}

/// Exponential of an arbitrary twist scaled by `h` (for the derivative test).
fn screw_exp_general(v: &Vec6, h: f64) -> Pose {
    let w = angular(v).norm();
    if w < 1e-12 {
        return Pose::from_translation(linear(v) * h);
    }
    screw_exp(&(v / w), w * h)
}

#[test]
fn rpy_matches_urdf_convention() {
    // yaw of 90° maps x to y; roll of 90° maps y to z.
    let r = rot_from_rpy(&Vec3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2));
    assert_relative_eq!(r * Vec3::x(), Vec3::y(), epsilon = 1e-15);
    let r = rot_from_rpy(&Vec3::new(std::f64::consts::FRAC_PI_2, 0.0, 0.0));
    assert_relative_eq!(r * Vec3::y(), Vec3::z(), epsilon = 1e-15);
    // composite: Rz(y) Ry(p) Rx(r)
    let (a, b, c) = (0.3, -0.7, 1.1);
    let expect = rot_about_axis(&Vec3::z(), c)
        * rot_about_axis(&Vec3::y(), b)
        * rot_about_axis(&Vec3::x(), a);
    assert_relative_eq!(rot_from_rpy(&Vec3::new(a, b, c)), expect, epsilon = 1e-14);
}

#[test]
fn point_mass_inertia_about_origin() {
    // A 2 kg point at (1, 0, 0): I_origin = diag(0, 2, 2).
    let g = Inertia::new(2.0, Vec3::new(1.0, 0.0, 0.0), Mat3::zeros());
    assert_relative_eq!(
        g.inertia_origin(),
        Mat3::from_diagonal(&Vec3::new(0.0, 2.0, 2.0)),
        epsilon = 1e-15
    );
}

proptest! {
    /// `unit_quat_from_rot` inverts `rot_from_unit_quat` (every branch of Shepperd's method:
    /// random rotations, and half turns about each axis, whose trace is −1).
    #[test]
    fn quaternion_of_a_rotation_round_trips(p in arb_pose()) {
        let half_turns = [
            Mat3::from_diagonal(&Vec3::new(1.0, -1.0, -1.0)),
            Mat3::from_diagonal(&Vec3::new(-1.0, 1.0, -1.0)),
            Mat3::from_diagonal(&Vec3::new(-1.0, -1.0, 1.0)),
        ];
        for r in std::iter::once(p.rot).chain(half_turns) {
            let [x, y, z, w] = unit_quat_from_rot(&r);
            prop_assert!((x * x + y * y + z * z + w * w - 1.0).abs() < 1e-12);
            prop_assert!((rot_from_unit_quat(x, y, z, w) - r).amax() < 1e-12);
        }
    }
}
