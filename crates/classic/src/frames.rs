//! Joint transforms in factored form, for the passes that move inertias and wrenches from a
//! body to its parent (CRBA).
//!
//! `parent_T_body(q) = parent_T_joint · Rot(e_k, ±q)` for the common axis-aligned revolute
//! joint, and URDF placements are mostly a pure translation or a rotation about one coordinate
//! axis (an `rpy` with one non-zero angle). Applied factor by factor — a plane rotation by
//! `(c, s)`, then the placement's rotation (none, a plane rotation, or a general 3×3), then the
//! translation — a symmetric 3×3 rotates in 27 flops instead of ~75 and a 3-vector in 6
//! instead of 15, and the per-call cost of the transform itself is one `sin_cos`.
//! The factors are exact: a placement is classified as a plane rotation only when its matrix
//! is one entry for entry, so the result equals the product form up to rounding order.

use fgdyn_model::{JointMotion, Robot};
use fgdyn_spatial::{rotate_symmetric, Mat3, OriginInertia, Pose, Vec3, Wrench};

/// A rotation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Rot {
    /// No rotation.
    Identity,
    /// About `e_k` by the angle with cosine `c` and sine `s`.
    Axis { k: u8, c: f64, s: f64 },
    /// Any rotation matrix.
    General(Mat3),
}

impl Rot {
    /// Classifies a rotation matrix exactly (no tolerance).
    pub(crate) fn of(r: &Mat3) -> Rot {
        if *r == Mat3::identity() {
            return Rot::Identity;
        }
        for k in 0..3 {
            let (k1, k2) = ((k + 1) % 3, (k + 2) % 3);
            let axis_fixed = r[(k, k)] == 1.0
                && r[(k, k1)] == 0.0
                && r[(k, k2)] == 0.0
                && r[(k1, k)] == 0.0
                && r[(k2, k)] == 0.0;
            let (c, s) = (r[(k1, k1)], r[(k2, k1)]);
            if axis_fixed && r[(k2, k2)] == c && r[(k1, k2)] == -s {
                return Rot::Axis { k: k as u8, c, s };
            }
        }
        Rot::General(*r)
    }

    /// `R v`.
    #[inline(always)]
    pub(crate) fn apply(&self, v: &Vec3) -> Vec3 {
        match *self {
            Rot::Identity => *v,
            Rot::Axis { k: 0, c, s } => plane_vec::<1, 2>(c, s, v),
            Rot::Axis { k: 1, c, s } => plane_vec::<2, 0>(c, s, v),
            Rot::Axis { c, s, .. } => plane_vec::<0, 1>(c, s, v),
            Rot::General(r) => r * v,
        }
    }

    /// `R A Rᵀ` for a symmetric `A` (exactly symmetric result).
    #[inline(always)]
    pub(crate) fn apply_sym(&self, a: &Mat3) -> Mat3 {
        match *self {
            Rot::Identity => *a,
            Rot::Axis { k: 0, c, s } => plane_sym::<1, 2, 0>(c, s, a),
            Rot::Axis { k: 1, c, s } => plane_sym::<2, 0, 1>(c, s, a),
            Rot::Axis { c, s, .. } => plane_sym::<0, 1, 2>(c, s, a),
            Rot::General(r) => rotate_symmetric(&r, a),
        }
    }
}

/// Rotation in the `(K1, K2)` plane: `v'_{K1} = c v_{K1} − s v_{K2}`, `v'_{K2} = s v_{K1} + c v_{K2}`.
#[inline(always)]
fn plane_vec<const K1: usize, const K2: usize>(c: f64, s: f64, v: &Vec3) -> Vec3 {
    let mut out = *v;
    out[K1] = c * v[K1] - s * v[K2];
    out[K2] = s * v[K1] + c * v[K2];
    out
}

/// `R Q` for the plane rotation `Q` of [`plane_vec`]: columns `K1`, `K2` of `R` become
/// `c a + s b` and `c b − s a`.
#[inline(always)]
fn plane_cols<const K1: usize, const K2: usize>(r: &Mat3, c: f64, s: f64) -> Mat3 {
    let mut out = *r;
    for i in 0..3 {
        let (a, b) = (r[(i, K1)], r[(i, K2)]);
        out[(i, K1)] = c * a + s * b;
        out[(i, K2)] = c * b - s * a;
    }
    out
}

/// `Q A Qᵀ` for the plane rotation `Q` of [`plane_vec`] (axis `K` fixed), `A` symmetric:
/// the `(K1, K2)` block by `T = A Qᵀ`, `Q T`; the column `(A_{K1 K}, A_{K2 K})` as a vector.
#[inline(always)]
fn plane_sym<const K1: usize, const K2: usize, const K: usize>(c: f64, s: f64, a: &Mat3) -> Mat3 {
    let (a11, a12, a22) = (a[(K1, K1)], a[(K1, K2)], a[(K2, K2)]);
    let (e, f) = (a[(K1, K)], a[(K2, K)]);
    let (t00, t01) = (a11 * c - a12 * s, a11 * s + a12 * c);
    let (t10, t11) = (a12 * c - a22 * s, a12 * s + a22 * c);
    let b11 = c * t00 - s * t10;
    let b12 = c * t01 - s * t11;
    let b22 = s * t01 + c * t11;
    let e2 = c * e - s * f;
    let f2 = s * e + c * f;
    let mut out = *a;
    out[(K1, K1)] = b11;
    out[(K1, K2)] = b12;
    out[(K2, K1)] = b12;
    out[(K2, K2)] = b22;
    out[(K1, K)] = e2;
    out[(K, K1)] = e2;
    out[(K2, K)] = f2;
    out[(K, K2)] = f2;
    out
}

/// The constant part of a joint's transform, classified once per robot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum JointFrame {
    /// Axis-aligned revolute joint: `parent_T_body = (R0, p0) · Rot(e_k, sign q)`.
    Axis {
        k: u8,
        sign: f64,
        rot: Rot,
        trans: Option<Vec3>,
    },
    /// Any other joint: the full [`Robot::joint_transform`] per call.
    General,
}

impl JointFrame {
    pub(crate) fn of(robot: &Robot, j: usize) -> JointFrame {
        let joint = &robot.joints[j];
        match joint.motion() {
            JointMotion::RevoluteAxis { k, sign } => {
                let pj = &joint.parent_T_joint;
                JointFrame::Axis {
                    k: k as u8,
                    sign,
                    rot: Rot::of(&pj.rot),
                    trans: (pj.trans != Vec3::zeros()).then_some(pj.trans),
                }
            }
            _ => JointFrame::General,
        }
    }
}

/// One joint's `parent_T_body(q)` in factored form: `x_parent = t + R2 (R1 x_body)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Xform {
    r1: Rot,
    r2: Rot,
    t: Option<Vec3>,
    /// `R2 R1` as one matrix (cheaper than the factors for 3-vectors unless `R2 = 1`).
    rot: Mat3,
}

impl Default for Xform {
    fn default() -> Self {
        Xform {
            r1: Rot::Identity,
            r2: Rot::Identity,
            t: None,
            rot: Mat3::identity(),
        }
    }
}

impl Xform {
    /// The transform of joint `j` at `q`.
    #[inline(always)]
    pub(crate) fn new(robot: &Robot, frame: &JointFrame, j: usize, q: f64) -> Xform {
        match *frame {
            JointFrame::Axis {
                k,
                sign,
                rot,
                trans,
            } => {
                let (s, c) = fgdyn_spatial::sincos::sin_cos(sign * q);
                let r1 = Rot::Axis { k, c, s };
                // R0 R1: columns K1, K2 of R0 become c a + s b and c b − s a.
                let r0 = &robot.joints[j].parent_T_joint.rot;
                let full = match k {
                    0 => plane_cols::<1, 2>(r0, c, s),
                    1 => plane_cols::<2, 0>(r0, c, s),
                    _ => plane_cols::<0, 1>(r0, c, s),
                };
                Xform {
                    r1,
                    r2: rot,
                    t: trans,
                    rot: full,
                }
            }
            JointFrame::General => {
                let Pose { rot, trans } = robot.joint_transform(j, q);
                Xform {
                    r1: Rot::Identity,
                    r2: Rot::General(rot),
                    t: Some(trans),
                    rot,
                }
            }
        }
    }

    /// `Ad(T)⁻ᵀ F`: a wrench in the body frame expressed in the parent frame
    /// ([`Pose::act_wrench`]).
    #[cfg(test)]
    pub(crate) fn act_wrench(&self, w: &Wrench) -> Wrench {
        let mut ws = [*w];
        self.act_wrenches(&mut ws);
        ws[0]
    }

    /// [`Xform::act_wrench`] on every wrench of `ws`, the transform's kind decided once.
    #[inline(always)]
    pub(crate) fn act_wrenches(&self, ws: &mut [Wrench]) {
        #[inline(always)]
        fn each(ws: &mut [Wrench], rot: impl Fn(&Vec3) -> Vec3, t: Option<&Vec3>) {
            for w in ws {
                let f = rot(&Vec3::new(w[3], w[4], w[5]));
                let mut m = rot(&Vec3::new(w[0], w[1], w[2]));
                if let Some(t) = t {
                    m += t.cross(&f);
                }
                *w = Wrench::new(m.x, m.y, m.z, f.x, f.y, f.z);
            }
        }
        let t = self.t.as_ref();
        match (self.r1, self.r2) {
            (Rot::Axis { k: 0, c, s }, Rot::Identity) => {
                each(ws, |v| plane_vec::<1, 2>(c, s, v), t)
            }
            (Rot::Axis { k: 1, c, s }, Rot::Identity) => {
                each(ws, |v| plane_vec::<2, 0>(c, s, v), t)
            }
            (Rot::Axis { c, s, .. }, Rot::Identity) => each(ws, |v| plane_vec::<0, 1>(c, s, v), t),
            _ => {
                let r = self.rot;
                each(ws, |v| r * v, t)
            }
        }
    }

    /// The inertia expressed in the parent frame ([`OriginInertia::transformed`]): rotate
    /// `h` and `I_o`, then shift by `t`: with `s = h + m t / 2`,
    /// `I_o' = I_o − (t sᵀ + s tᵀ) + 2 (s·t) 1`, `h' = h + m t`.
    #[inline(always)]
    pub(crate) fn transform_inertia(&self, g: &OriginInertia) -> OriginInertia {
        let (h, mut io) = match self.r2 {
            Rot::General(_) => (self.rot * g.h, rotate_symmetric(&self.rot, &g.io)),
            _ => (
                self.r2.apply(&self.r1.apply(&g.h)),
                self.r2.apply_sym(&self.r1.apply_sym(&g.io)),
            ),
        };
        let m = g.mass;
        match &self.t {
            None => OriginInertia { mass: m, h, io },
            Some(t) => {
                let s = h + t * (0.5 * m);
                let d = 2.0 * s.dot(t);
                for c in 0..3 {
                    for r in 0..3 {
                        io[(r, c)] -= t[r] * s[c] + s[r] * t[c];
                    }
                    io[(c, c)] += d;
                }
                OriginInertia {
                    mass: m,
                    h: h + t * m,
                    io,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fgdyn_spatial::{rot_from_rpy, Inertia, Vec6};

    #[test]
    fn factored_transforms_match_the_pose_forms() {
        for rpy in [
            [0.0, 0.0, 0.0],
            [1.2, 0.0, 0.0],
            [0.0, -0.7, 0.0],
            [0.0, 0.0, 2.9],
            [0.3, -0.4, 0.5],
        ] {
            let r0 = rot_from_rpy(&Vec3::new(rpy[0], rpy[1], rpy[2]));
            let rot = Rot::of(&r0);
            let nonzero = rpy.iter().filter(|a| **a != 0.0).count();
            assert_eq!(
                matches!(rot, Rot::Identity | Rot::Axis { .. }),
                nonzero <= 1,
                "{rpy:?}: {rot:?}"
            );
            for k in 0..3u8 {
                for trans in [None, Some(Vec3::new(0.1, -0.3, 0.25))] {
                    let (q, sign): (f64, f64) = (0.83, if k == 1 { -1.0 } else { 1.0 });
                    let (s, c) = (sign * q).sin_cos();
                    let r1 = Rot::Axis { k, c, s };
                    let mut full = Mat3::identity();
                    for col in 0..3 {
                        let mut e = Vec3::zeros();
                        e[col] = 1.0;
                        full.set_column(col, &rot.apply(&r1.apply(&e)));
                    }
                    let xf = Xform {
                        r1,
                        r2: rot,
                        t: trans,
                        rot: full,
                    };
                    let mut axis = Vec3::zeros();
                    axis[k as usize] = sign;
                    let pose = Pose::new(
                        r0 * fgdyn_spatial::rot_about_axis(&axis, q),
                        trans.unwrap_or_default(),
                    );
                    let w = Vec6::new(0.3, -1.1, 0.7, 2.0, -0.4, 0.9);
                    assert!((xf.act_wrench(&w) - pose.act_wrench(&w)).amax() < 1e-14);
                    let g = OriginInertia::from_inertia(&Inertia::new(
                        2.5,
                        Vec3::new(0.1, -0.2, 0.3),
                        Mat3::new(0.3, 0.01, -0.02, 0.01, 0.2, 0.03, -0.02, 0.03, 0.25),
                    ));
                    let (a, b) = (xf.transform_inertia(&g), g.transformed(&pose));
                    assert!((a.h - b.h).amax() < 1e-14 && (a.io - b.io).amax() < 1e-14);
                    assert_eq!(a.io, a.io.transpose());
                }
            }
        }
    }
}
