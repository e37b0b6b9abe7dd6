//! The benchmark states, drawn as Pinocchio's timing harness (`tools/pinocchio/bench_pin.cpp`)
//! draws them, so timings compare side by side: a seeded LCG, q uniform within the joint limits
//! clipped to ±[`CLIP`], q̇ ∈ ±2, q̈ ∈ ±5, τ ∈ ±20. Shared by the classic and dynamics benches
//! and `fgdyn bench`.

/// bench_pin clips the sampled joint range to ±3.14 (not π).
#[allow(clippy::approx_constant)]
pub const CLIP: f64 = 3.14;

/// Seeded 64-bit LCG (Knuth's MMIX constants); `uniform` gives [-1, 1).
pub struct Lcg(pub u64);

impl Lcg {
    /// The next value, uniform in [-1, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    /// `n` values uniform in [-scale, scale).
    pub fn values(&mut self, n: usize, scale: f64) -> Vec<f64> {
        (0..n).map(|_| scale * self.uniform()).collect()
    }
}

/// Benchmark states, flattened: state `k` of a vector is `[k * n..(k + 1) * n]`.
#[derive(Clone, Debug, Default)]
pub struct JointStates {
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub qdd: Vec<f64>,
    pub tau: Vec<f64>,
}

impl JointStates {
    /// Appends one joint's values, drawn from `rng`; `limits` the joint's `(lower, upper)`
    /// (clipped to ±[`CLIP`]; an empty range becomes [-1, 1]).
    pub fn push_joint(&mut self, rng: &mut Lcg, limits: Option<(f64, f64)>) {
        let (mut lo, mut hi) = limits.map_or((-CLIP, CLIP), |(l, u)| (l.max(-CLIP), u.min(CLIP)));
        if hi <= lo {
            (lo, hi) = (-1.0, 1.0);
        }
        self.q.push(lo + (hi - lo) * 0.5 * (rng.uniform() + 1.0));
        self.qd.push(2.0 * rng.uniform());
        self.qdd.push(5.0 * rng.uniform());
        self.tau.push(20.0 * rng.uniform());
    }

    /// `count` states of joints with these limits, from the seed 42 of the harness.
    pub fn new(limits: &[Option<(f64, f64)>], count: usize) -> JointStates {
        let mut rng = Lcg(42);
        let mut s = JointStates::default();
        for _ in 0..count {
            for &l in limits {
                s.push_joint(&mut rng, l);
            }
        }
        s
    }
}
