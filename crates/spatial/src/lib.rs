//! Spatial algebra for rigid-body dynamics in the convention of Lynch & Park,
//! *Modern Robotics*, ch. 3 and 8, which is also the convention of Xie & Dellaert's paper.
//!
//! * Twists `V = [ω; v]` and wrenches `F = [m; f]` are 6-vectors ordered **[angular; linear]**.
//!   A body twist holds the angular velocity and the velocity of the frame origin, both in the
//!   frame's own axes; a wrench holds the moment about the frame origin and the force.
//! * A pose `a_T_b` ([`Pose`]) maps coordinates in frame `b` to frame `a`.
//! * `Ad(a_T_b)` maps a twist from `b` to `a`; wrenches transform with the transpose,
//!   `F_b = Ad(a_T_b)ᵀ F_a`, so that the power `Fᵀ V` is frame independent.
//! * `ad(V)` is the small adjoint (the Lie bracket `[V, ·]`); `ad(V)ᵀ` acts on wrenches.
//!
//! Every operation has a structured form (`act_twist`, `transpose_act_wrench`, [`ad_mul`], ...)
//! that never builds a 6×6 matrix; the matrix forms ([`Pose::adjoint`], [`ad`]) exist for the
//! factor graphs and for tests.
//!
//! ```
//! use fgdyn_spatial::{Pose, Vec3, Vec6};
//! let a_T_b = Pose::from_xyz_rpy(Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 0.5));
//! let twist_b = Vec6::new(0.0, 0.0, 1.0, 0.0, 0.0, 0.0);
//! let twist_a = a_T_b.act_twist(&twist_b);
//! assert!((twist_a - a_T_b.adjoint() * twist_b).norm() < 1e-15);
//! ```
#![allow(non_snake_case)]

use nalgebra::{Matrix3, Matrix4, Matrix6, Vector3, Vector6};

/// 3-vector.
pub type Vec3 = Vector3<f64>;
pub mod sincos;

/// 3×3 matrix.
pub type Mat3 = Matrix3<f64>;
/// 6-vector: a twist `[ω; v]` or a wrench `[m; f]`.
pub type Vec6 = Vector6<f64>;
/// 6×6 matrix.
pub type Mat6 = Matrix6<f64>;
/// A twist `[ω; v]` (angular first).
pub type Twist = Vec6;
/// A wrench `[m; f]` (moment first).
pub type Wrench = Vec6;

/// Skew-symmetric matrix `[v]` with `[v] x = v × x`.
#[inline]
pub fn skew(v: &Vec3) -> Mat3 {
    Mat3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

#[inline]
fn ang(v: &Vec6) -> Vec3 {
    Vec3::new(v[0], v[1], v[2])
}
#[inline]
fn lin(v: &Vec6) -> Vec3 {
    Vec3::new(v[3], v[4], v[5])
}
#[inline]
fn join(a: &Vec3, l: &Vec3) -> Vec6 {
    Vec6::new(a.x, a.y, a.z, l.x, l.y, l.z)
}

/// Angular part (first three entries) of a twist or wrench.
#[inline]
pub fn angular(v: &Vec6) -> Vec3 {
    ang(v)
}
/// Linear part (last three entries) of a twist or wrench.
#[inline]
pub fn linear(v: &Vec6) -> Vec3 {
    lin(v)
}
/// Builds a 6-vector from its angular and linear parts.
#[inline]
pub fn vec6(angular: &Vec3, linear: &Vec3) -> Vec6 {
    join(angular, linear)
}

/// Rotation matrix from URDF roll-pitch-yaw: `R = Rz(yaw) Ry(pitch) Rx(roll)`.
pub fn rot_from_rpy(rpy: &Vec3) -> Mat3 {
    let (sr, cr) = rpy.x.sin_cos();
    let (sp, cp) = rpy.y.sin_cos();
    let (sy, cy) = rpy.z.sin_cos();
    Mat3::new(
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    )
}

/// Rotation by `angle` about the unit vector `axis` (Rodrigues' formula, the exponential of `[ω]θ`).
pub fn rot_about_axis(axis: &Vec3, angle: f64) -> Mat3 {
    let (s, c) = angle.sin_cos();
    let k = skew(axis);
    Mat3::identity() + k * s + k * k * (1.0 - c)
}

/// A rigid transform `a_T_b`: rotation `rot` (= `a_R_b`) and translation `trans`
/// (origin of `b` in `a`), mapping points in `b` to `a`: `p_a = rot p_b + trans`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Rotation `a_R_b`.
    pub rot: Mat3,
    /// Position of `b`'s origin in `a`.
    pub trans: Vec3,
}

impl Default for Pose {
    fn default() -> Self {
        Self::identity()
    }
}

impl Pose {
    /// The identity transform.
    pub fn identity() -> Self {
        Self {
            rot: Mat3::identity(),
            trans: Vec3::zeros(),
        }
    }
    /// A transform from rotation and translation.
    pub fn new(rot: Mat3, trans: Vec3) -> Self {
        Self { rot, trans }
    }
    /// A transform from a URDF `<origin xyz rpy>`.
    pub fn from_xyz_rpy(xyz: Vec3, rpy: Vec3) -> Self {
        Self {
            rot: rot_from_rpy(&rpy),
            trans: xyz,
        }
    }
    /// A pure translation.
    pub fn from_translation(trans: Vec3) -> Self {
        Self {
            rot: Mat3::identity(),
            trans,
        }
    }
    /// Composition `a_T_c = a_T_b * b_T_c`.
    #[inline]
    pub fn compose(&self, b_T_c: &Pose) -> Pose {
        Pose {
            rot: self.rot * b_T_c.rot,
            trans: self.rot * b_T_c.trans + self.trans,
        }
    }
    /// The inverse `b_T_a`.
    #[inline]
    pub fn inverse(&self) -> Pose {
        let rt = self.rot.transpose();
        Pose {
            rot: rt,
            trans: -(rt * self.trans),
        }
    }
    /// `b_T_a * a_T_c` without forming the inverse: `self⁻¹ * a_T_c`.
    #[inline]
    pub fn inv_compose(&self, a_T_c: &Pose) -> Pose {
        let rt = self.rot.transpose();
        Pose {
            rot: rt * a_T_c.rot,
            trans: rt * (a_T_c.trans - self.trans),
        }
    }
    /// Maps a point of `b` to `a`.
    #[inline]
    pub fn transform_point(&self, p: &Vec3) -> Vec3 {
        self.rot * p + self.trans
    }
    /// The homogeneous 4×4 matrix.
    pub fn to_matrix4(&self) -> Matrix4<f64> {
        let mut m = Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.rot);
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.trans);
        m
    }
    /// The adjoint `Ad(a_T_b) = [R 0; [p]R R]` mapping twists from `b` to `a`.
    pub fn adjoint(&self) -> Mat6 {
        let mut m = Mat6::zeros();
        let pr = skew(&self.trans) * self.rot;
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.rot);
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.rot);
        m.fixed_view_mut::<3, 3>(3, 0).copy_from(&pr);
        m
    }
    /// `Ad(a_T_b) V_b`: a twist in `b` expressed in `a`.
    #[inline]
    pub fn act_twist(&self, v: &Twist) -> Twist {
        let w = self.rot * ang(v);
        let l = self.rot * lin(v) + self.trans.cross(&w);
        join(&w, &l)
    }
    /// `Ad(a_T_b)⁻¹ V_a = Ad(b_T_a) V_a`: a twist in `a` expressed in `b`.
    #[inline]
    pub fn inv_act_twist(&self, v: &Twist) -> Twist {
        let wa = ang(v);
        let la = lin(v) - self.trans.cross(&wa);
        let rt = self.rot.transpose();
        join(&(rt * wa), &(rt * la))
    }
    /// `Ad(a_T_b)ᵀ F_a`: a wrench in `a` expressed in `b` (`F_b`).
    #[inline]
    pub fn transpose_act_wrench(&self, f: &Wrench) -> Wrench {
        let fa = lin(f);
        let ma = ang(f) - self.trans.cross(&fa);
        let rt = self.rot.transpose();
        join(&(rt * ma), &(rt * fa))
    }
    /// `Ad(a_T_b)⁻ᵀ F_b = Ad(b_T_a)ᵀ F_b`: a wrench in `b` expressed in `a` (`F_a`).
    #[inline]
    pub fn act_wrench(&self, f: &Wrench) -> Wrench {
        let fa = self.rot * lin(f);
        let ma = self.rot * ang(f) + self.trans.cross(&fa);
        join(&ma, &fa)
    }
    /// True if every entry is finite.
    pub fn is_finite(&self) -> bool {
        self.rot
            .iter()
            .chain(self.trans.iter())
            .all(|x| x.is_finite())
    }
}

impl std::ops::Mul for Pose {
    type Output = Pose;
    fn mul(self, rhs: Pose) -> Pose {
        self.compose(&rhs)
    }
}
impl std::ops::Mul<&Pose> for &Pose {
    type Output = Pose;
    fn mul(self, rhs: &Pose) -> Pose {
        self.compose(rhs)
    }
}

/// The small adjoint `ad(V) = [[ω] 0; [v] [ω]]`.
pub fn ad(v: &Twist) -> Mat6 {
    let w = skew(&ang(v));
    let l = skew(&lin(v));
    let mut m = Mat6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&w);
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&w);
    m.fixed_view_mut::<3, 3>(3, 0).copy_from(&l);
    m
}

/// `ad(V) X = [ω × ω_x; v × ω_x + ω × v_x]` (the motion cross product).
#[inline]
pub fn ad_mul(v: &Twist, x: &Twist) -> Twist {
    let (w, l) = (ang(v), lin(v));
    let (wx, lx) = (ang(x), lin(x));
    join(&w.cross(&wx), &(l.cross(&wx) + w.cross(&lx)))
}

/// `ad(V)ᵀ F = [-(ω × m) - v × f; -(ω × f)]` (minus the force cross product).
#[inline]
pub fn ad_transpose_mul(v: &Twist, f: &Wrench) -> Wrench {
    let (w, l) = (ang(v), lin(v));
    let (m, fl) = (ang(f), lin(f));
    join(&(-w.cross(&m) - l.cross(&fl)), &(-w.cross(&fl)))
}

/// Spatial inertia of a rigid body, stored compactly: mass, centre of mass `com` in the frame,
/// and the rotational inertia `inertia_com` about the centre of mass in the frame's axes.
/// [`Inertia::matrix`] gives the 6×6 `G` about the frame origin,
/// `G = [I_c − m[c][c], m[c]; −m[c], m·1]` (Lynch & Park eq. 8.42 shifted by `Ad`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertia {
    /// Mass.
    pub mass: f64,
    /// Centre of mass in this frame.
    pub com: Vec3,
    /// Rotational inertia about the centre of mass, in this frame's axes.
    pub inertia_com: Mat3,
}

impl Default for Inertia {
    fn default() -> Self {
        Self::zero()
    }
}

impl Inertia {
    /// A body with no mass and no rotational inertia.
    pub fn zero() -> Self {
        Self {
            mass: 0.0,
            com: Vec3::zeros(),
            inertia_com: Mat3::zeros(),
        }
    }
    /// From mass, centre of mass and rotational inertia about the centre of mass.
    pub fn new(mass: f64, com: Vec3, inertia_com: Mat3) -> Self {
        Self {
            mass,
            com,
            inertia_com,
        }
    }
    /// From a URDF `<inertial>`: the inertia tensor is given in a frame `link_T_inertial`
    /// whose origin is the centre of mass.
    pub fn from_inertial_frame(mass: f64, link_T_inertial: &Pose, inertia: &Mat3) -> Self {
        let r = link_T_inertial.rot;
        Self {
            mass,
            com: link_T_inertial.trans,
            inertia_com: r * inertia * r.transpose(),
        }
    }
    /// Rotational inertia about the frame origin: `I_c − m [c][c]`.
    pub fn inertia_origin(&self) -> Mat3 {
        let c = skew(&self.com);
        self.inertia_com - c * c * self.mass
    }
    /// The 6×6 spatial inertia `G` about the frame origin, [angular; linear].
    pub fn matrix(&self) -> Mat6 {
        let c = skew(&self.com) * self.mass;
        let mut g = Mat6::zeros();
        g.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&self.inertia_origin());
        g.fixed_view_mut::<3, 3>(0, 3).copy_from(&c);
        g.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-c));
        g.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(Mat3::identity() * self.mass));
        g
    }
    /// `G V`: the momentum wrench of a body moving with twist `V`.
    #[inline]
    pub fn mul_twist(&self, v: &Twist) -> Wrench {
        let (w, l) = (ang(v), lin(v));
        // linear momentum p = m (v + ω × c), angular momentum about the origin I_c ω + c × p
        let p = (l + w.cross(&self.com)) * self.mass;
        let m = self.inertia_com * w + self.com.cross(&p);
        join(&m, &p)
    }
    /// The same body with its inertia expressed in frame `a`, given `a_T_b` (self is in `b`):
    /// `G_a = Ad(b_T_a)ᵀ G_b Ad(b_T_a)`.
    pub fn transformed(&self, a_T_b: &Pose) -> Inertia {
        Inertia {
            mass: self.mass,
            com: a_T_b.transform_point(&self.com),
            inertia_com: a_T_b.rot * self.inertia_com * a_T_b.rot.transpose(),
        }
    }
    /// The composite body of `self` and `other` (both in the same frame).
    pub fn add(&self, other: &Inertia) -> Inertia {
        let m = self.mass + other.mass;
        if m <= 0.0 {
            // Massless: only rotational (rotor) inertia, which does not depend on the point.
            return Inertia {
                mass: 0.0,
                com: Vec3::zeros(),
                inertia_com: self.inertia_origin() + other.inertia_origin(),
            };
        }
        let com = (self.com * self.mass + other.com * other.mass) / m;
        let shift = |b: &Inertia| {
            let d = skew(&(b.com - com));
            b.inertia_com - d * d * b.mass
        };
        Inertia {
            mass: m,
            com,
            inertia_com: shift(self) + shift(other),
        }
    }
}

/// `[p] X`: the cross product of `p` with every column of `X`.
#[inline(always)]
fn cross_columns(p: &Vec3, x: &Mat3) -> Mat3 {
    let c0 = p.cross(&x.column(0).into_owned());
    let c1 = p.cross(&x.column(1).into_owned());
    let c2 = p.cross(&x.column(2).into_owned());
    Mat3::from_columns(&[c0, c1, c2])
}

/// The rotation of a unit quaternion `x i + y j + z k + w` (the caller normalises it).
pub fn rot_from_unit_quat(x: f64, y: f64, z: f64, w: f64) -> Mat3 {
    Mat3::new(
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y - z * w),
        2.0 * (x * z + y * w),
        2.0 * (x * y + z * w),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z - x * w),
        2.0 * (x * z - y * w),
        2.0 * (y * z + x * w),
        1.0 - 2.0 * (x * x + y * y),
    )
}

/// The unit quaternion `[x, y, z, w]` of a rotation, the inverse of [`rot_from_unit_quat`]
/// (Shepperd's method: the largest of `w`, `x`, `y`, `z` from the diagonal, the others from
/// the off-diagonal sums and differences; normalised).
pub fn unit_quat_from_rot(r: &Mat3) -> [f64; 4] {
    let t = r.trace();
    let q = if t > 0.0 {
        let s = 2.0 * (1.0 + t).sqrt();
        [
            (r[(2, 1)] - r[(1, 2)]) / s,
            (r[(0, 2)] - r[(2, 0)]) / s,
            (r[(1, 0)] - r[(0, 1)]) / s,
            s / 4.0,
        ]
    } else {
        let k = (0..3)
            .max_by(|&a, &b| r[(a, a)].total_cmp(&r[(b, b)]))
            .unwrap_or(0);
        let (i, j) = ((k + 1) % 3, (k + 2) % 3);
        let s = 2.0 * (1.0 + r[(k, k)] - r[(i, i)] - r[(j, j)]).sqrt();
        let mut v = [0.0; 4];
        v[k] = s / 4.0;
        v[i] = (r[(i, k)] + r[(k, i)]) / s;
        v[j] = (r[(j, k)] + r[(k, j)]) / s;
        v[3] = (r[(j, i)] - r[(i, j)]) / s;
        v
    };
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    q.map(|x| x / n)
}

/// `R A Rᵀ` for a symmetric `A`: the upper triangle of `R (A Rᵀ)`, mirrored (exactly symmetric).
#[inline(always)]
pub fn rotate_symmetric(r: &Mat3, a: &Mat3) -> Mat3 {
    let t = a * r.transpose();
    let e =
        |i: usize, j: usize| r[(i, 0)] * t[(0, j)] + r[(i, 1)] * t[(1, j)] + r[(i, 2)] * t[(2, j)];
    let (e00, e01, e02, e11, e12, e22) = (e(0, 0), e(0, 1), e(0, 2), e(1, 1), e(1, 2), e(2, 2));
    Mat3::new(e00, e01, e02, e01, e11, e12, e02, e12, e22)
}

/// A symmetric 6×6 spatial matrix `[aa al; alᵀ ll]` ([angular; linear]) kept as its 3×3 blocks,
/// such as the articulated-body inertia of ABA: every operation works on the blocks and never
/// forms a 6×6 product.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArticulatedInertia {
    /// Angular–angular block.
    pub aa: Mat3,
    /// Angular–linear block (upper right).
    pub al: Mat3,
    /// Linear–linear block.
    pub ll: Mat3,
}

impl Default for ArticulatedInertia {
    fn default() -> Self {
        Self::zero()
    }
}

impl ArticulatedInertia {
    /// The zero matrix.
    pub fn zero() -> Self {
        Self {
            aa: Mat3::zeros(),
            al: Mat3::zeros(),
            ll: Mat3::zeros(),
        }
    }
    /// The spatial inertia `G` of a rigid body ([`Inertia::matrix`]).
    pub fn from_inertia(g: &Inertia) -> Self {
        Self {
            aa: g.inertia_origin(),
            al: skew(&g.com) * g.mass,
            ll: Mat3::identity() * g.mass,
        }
    }
    /// The full 6×6 matrix.
    pub fn matrix(&self) -> Mat6 {
        let mut m = Mat6::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.aa);
        m.fixed_view_mut::<3, 3>(0, 3).copy_from(&self.al);
        m.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&self.al.transpose());
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.ll);
        m
    }
    /// `I V`.
    #[inline]
    pub fn mul_twist(&self, v: &Twist) -> Wrench {
        let (w, l) = (ang(v), lin(v));
        join(
            &(self.aa * w + self.al * l),
            &(self.al.tr_mul(&w) + self.ll * l),
        )
    }
    /// `self −= s u uᵀ`.
    #[inline]
    pub fn sub_outer(&mut self, u: &Vec6, s: f64) {
        let (ua, ul) = (ang(u), lin(u));
        let (sa, sl) = (ua * s, ul * s);
        self.aa -= sa * ua.transpose();
        self.al -= sa * ul.transpose();
        self.ll -= sl * ul.transpose();
    }
    /// Largest absolute entry.
    #[inline]
    pub fn max_abs(&self) -> f64 {
        let blocks: [&[f64; 9]; 3] = [
            self.aa.as_slice().try_into().unwrap(),
            self.al.as_slice().try_into().unwrap(),
            self.ll.as_slice().try_into().unwrap(),
        ];
        let mut m = [0.0f64; 9];
        for b in blocks {
            for k in 0..9 {
                let a = b[k].abs();
                // (NaN entries are not reported: callers test the pivot for finiteness.)
                m[k] = if a > m[k] { a } else { m[k] };
            }
        }
        m.iter().fold(0.0, |acc, &a| if a > acc { a } else { acc })
    }
    /// The matrix expressed in frame `a`, given `a_T_b` (self is in `b`):
    /// `I_a = Ad(b_T_a)ᵀ I_b Ad(b_T_a)`, by the 3×3 block formula (rotate each block, then
    /// shift by the translation `p`: `al' = al + [p] ll`, `aa' = aa + [p] alᵀ − al' [p]`).
    #[inline]
    pub fn transformed(&self, a_T_b: &Pose) -> ArticulatedInertia {
        let r = &a_T_b.rot;
        let p = &a_T_b.trans;
        let aa = rotate_symmetric(r, &self.aa);
        let al = r * self.al * r.transpose();
        let ll = rotate_symmetric(r, &self.ll);
        let al2 = al + cross_columns(p, &ll);
        let aa2 =
            aa + cross_columns(p, &al.transpose()) + cross_columns(p, &al2.transpose()).transpose();
        ArticulatedInertia {
            aa: aa2,
            al: al2,
            ll,
        }
    }
}

impl std::ops::AddAssign<&ArticulatedInertia> for ArticulatedInertia {
    #[inline]
    fn add_assign(&mut self, o: &ArticulatedInertia) {
        self.aa += o.aa;
        self.al += o.al;
        self.ll += o.ll;
    }
}

/// A rigid body's spatial inertia about the frame origin in the form that composes cheaply:
/// mass `m`, first moment `h = m c` and rotational inertia about the origin `I_o = I_c − m [c][c]`,
/// so that `G = [I_o [h]; −[h] m·1]`. Sums of bodies are sums of the fields (CRBA's composite
/// inertias); moving to another frame needs two 3×3 products and rank-2 updates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OriginInertia {
    /// Mass.
    pub mass: f64,
    /// First moment of mass `m c`.
    pub h: Vec3,
    /// Rotational inertia about the frame origin.
    pub io: Mat3,
}

impl Default for OriginInertia {
    fn default() -> Self {
        Self::zero()
    }
}

impl OriginInertia {
    /// No mass, no inertia.
    pub fn zero() -> Self {
        Self {
            mass: 0.0,
            h: Vec3::zeros(),
            io: Mat3::zeros(),
        }
    }
    /// From an [`Inertia`].
    pub fn from_inertia(g: &Inertia) -> Self {
        Self {
            mass: g.mass,
            h: g.com * g.mass,
            io: g.inertia_origin(),
        }
    }
    /// `G V = [I_o ω + h × v; m v − h × ω]`.
    #[inline]
    pub fn mul_twist(&self, v: &Twist) -> Wrench {
        let (w, l) = (ang(v), lin(v));
        join(
            &(self.io * w + self.h.cross(&l)),
            &(l * self.mass - self.h.cross(&w)),
        )
    }
    /// The same body expressed in frame `a`, given `a_T_b` (self is in `b`):
    /// with `h_r = R h` and `s = h_r + m p / 2`,
    /// `h' = h_r + m p`, `I_o' = R I_o Rᵀ − (p sᵀ + s pᵀ) + 2 (s·p) 1`.
    #[inline]
    pub fn transformed(&self, a_T_b: &Pose) -> OriginInertia {
        let r = &a_T_b.rot;
        let p = &a_T_b.trans;
        let hr = r * self.h;
        let s = hr + p * (0.5 * self.mass);
        let mut io = rotate_symmetric(r, &self.io) - (p * s.transpose() + s * p.transpose());
        let d = 2.0 * s.dot(p);
        io[(0, 0)] += d;
        io[(1, 1)] += d;
        io[(2, 2)] += d;
        OriginInertia {
            mass: self.mass,
            h: hr + p * self.mass,
            io,
        }
    }
}

impl std::ops::AddAssign<&OriginInertia> for OriginInertia {
    #[inline]
    fn add_assign(&mut self, o: &OriginInertia) {
        self.mass += o.mass;
        self.h += o.h;
        self.io += o.io;
    }
}

#[cfg(test)]
mod articulated_tests {
    use super::*;

    #[test]
    fn block_forms_match_the_6x6_matrix() {
        let g = Inertia::new(
            2.5,
            Vec3::new(0.1, -0.2, 0.3),
            Mat3::new(0.3, 0.01, -0.02, 0.01, 0.2, 0.03, -0.02, 0.03, 0.25),
        );
        let mut a = ArticulatedInertia::from_inertia(&g);
        assert!((a.matrix() - g.matrix()).norm() < 1e-15);
        let u = Vec6::new(0.3, -0.1, 0.2, 0.5, 0.4, -0.6);
        let v = Vec6::new(-0.7, 0.2, 0.9, 0.1, -0.3, 0.8);
        assert!((a.mul_twist(&v) - g.matrix() * v).norm() < 1e-14);
        let full = a.matrix() - u * u.transpose() * 0.7;
        a.sub_outer(&u, 0.7);
        assert!((a.matrix() - full).norm() < 1e-14);
        let t = Pose::from_xyz_rpy(Vec3::new(0.4, -1.2, 0.7), Vec3::new(0.3, -0.8, 1.9));
        let x = t.inverse().adjoint();
        let want = x.transpose() * a.matrix() * x;
        assert!((a.transformed(&t).matrix() - want).norm() < 1e-13);
        let rigid = ArticulatedInertia::from_inertia(&g.transformed(&t));
        let moved = ArticulatedInertia::from_inertia(&g).transformed(&t);
        assert!((rigid.matrix() - moved.matrix()).norm() < 1e-13);
        let o = OriginInertia::from_inertia(&g);
        assert!((o.mul_twist(&v) - g.matrix() * v).norm() < 1e-14);
        let mut sum = o.transformed(&t);
        assert!((sum.mul_twist(&v) - g.transformed(&t).matrix() * v).norm() < 1e-13);
        sum += &o;
        let want = g.transformed(&t).add(&g).matrix() * v;
        assert!((sum.mul_twist(&v) - want).norm() < 1e-13);
    }
}

/// The screw axis of a joint, in the child frame: `[axis; 0]` for a revolute joint whose axis
/// passes through the child frame's origin, `[0; axis]` for a prismatic joint.
pub fn screw_axis(revolute: bool, axis: &Vec3) -> Vec6 {
    if revolute {
        join(axis, &Vec3::zeros())
    } else {
        join(&Vec3::zeros(), axis)
    }
}

/// The exponential `exp([S] θ)` of a screw axis `S = [ω; v]` (Lynch & Park Prop. 3.25),
/// for `‖ω‖ = 1` (revolute-like) or `ω = 0, ‖v‖ = 1` (prismatic).
pub fn screw_exp(s: &Vec6, theta: f64) -> Pose {
    let w = ang(s);
    let v = lin(s);
    if w.norm_squared() < 1e-24 {
        return Pose::from_translation(v * theta);
    }
    let k = skew(&w);
    let (st, ct) = theta.sin_cos();
    let rot = Mat3::identity() + k * st + k * k * (1.0 - ct);
    let g = Mat3::identity() * theta + k * (1.0 - ct) + k * k * (theta - st);
    Pose::new(rot, g * v)
}

/// `exp` of a pure revolute joint about a unit `axis` through the origin.
#[inline]
pub fn exp_revolute(axis: &Vec3, q: f64) -> Pose {
    Pose::new(rot_about_axis(axis, q), Vec3::zeros())
}

/// `exp` of a prismatic joint along a unit `axis`.
#[inline]
pub fn exp_prismatic(axis: &Vec3, q: f64) -> Pose {
    Pose::from_translation(axis * q)
}

#[cfg(test)]
mod tests;
