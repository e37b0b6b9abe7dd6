//! The expression tape: scalar straight-line code built by running the fill and the
//! elimination on symbolic values.
//!
//! An [`E`] is a constant or a node of the [`Tape`]. Every operation folds constants
//! (`0·x = 0`, `1·x = x`, `x + 0 = x`, constant arithmetic done at generation time), so work on
//! the structural zeros of screw axes, inertias and fixed transforms never reaches the tape,
//! and identical operations are shared (hash-consing). Each node also carries its values at two
//! sample states: the first chooses pivot rows at generation time and checks the generator,
//! both together find entries that are equal as functions of the state (a probabilistic
//! identity test, [`Tape::same_function`]).

use std::collections::HashMap;

/// A symbolic scalar: a constant folded at generation time, or a node of the tape.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum E {
    /// A constant.
    C(f64),
    /// Node index.
    N(u32),
}

/// An input array of the generated function.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Input {
    /// `q[j]`.
    Q,
    /// `qd[j]`.
    Qd,
    /// `known[j]`.
    Known,
}

/// A tape node. Constants appear only as `MulC` factors (bit patterns, for hashing).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Node {
    /// An input entry.
    In(Input, u32),
    /// `sin(q[j])`.
    Sin(u32),
    /// `cos(q[j])`.
    Cos(u32),
    /// `a + b` (a ≤ b).
    Add(u32, u32),
    /// `a − b`.
    Sub(u32, u32),
    /// `a · b` (a ≤ b).
    Mul(u32, u32),
    /// `c · a`.
    MulC(u32, u64),
    /// `a + c`.
    AddC(u32, u64),
    /// `−a`.
    Neg(u32),
    /// `1 / a`.
    Recip(u32),
}

/// The tape: nodes in creation (topological) order, with their sample values.
#[derive(Default, Debug)]
pub struct Tape {
    pub(crate) nodes: Vec<Node>,
    pub(crate) sample: Vec<f64>,
    /// Values at the second sample state.
    sample2: Vec<f64>,
    memo: HashMap<Node, u32>,
    sample_in: [[Vec<f64>; 3]; 2],
}

impl Tape {
    /// A tape whose sample values come from the states `(q, qd, known)` (the first, for
    /// pivoting and checks) and `second`.
    pub fn new(q: Vec<f64>, qd: Vec<f64>, known: Vec<f64>, second: [Vec<f64>; 3]) -> Tape {
        Tape {
            sample_in: [[q, qd, known], second],
            ..Tape::default()
        }
    }

    /// The value of node `n` at sample state `k` (0 or 1), its operands' values taken from
    /// `vals`.
    fn eval(&self, n: Node, k: usize, vals: &[f64]) -> f64 {
        let s = |i: u32| vals[i as usize];
        let inp = &self.sample_in[k];
        match n {
            Node::In(which, j) => {
                let a = match which {
                    Input::Q => 0,
                    Input::Qd => 1,
                    Input::Known => 2,
                };
                inp[a][j as usize]
            }
            Node::Sin(j) => inp[0][j as usize].sin(),
            Node::Cos(j) => inp[0][j as usize].cos(),
            Node::Add(a, b) => s(a) + s(b),
            Node::Sub(a, b) => s(a) - s(b),
            Node::Mul(a, b) => s(a) * s(b),
            Node::MulC(a, c) => f64::from_bits(c) * s(a),
            Node::AddC(a, c) => s(a) + f64::from_bits(c),
            Node::Neg(a) => -s(a),
            Node::Recip(a) => 1.0 / s(a),
        }
    }

    /// Whether `a` and `b` agree at both sample states to 1e-13 relative (of their size and
    /// `scale`): taken as the same function of the state, so one may stand for the other
    /// (symmetric blocks: the lower triangle reuses the upper one). Two rational functions of
    /// the state that differ are equal at two pseudo-random states only by accident; the
    /// compiled tests check every generated solver against the executor.
    pub fn same_function(&self, a: E, b: E, scale: [f64; 2]) -> bool {
        if a == b {
            return true;
        }
        let val = |e: E, k: usize| match e {
            E::C(c) => c,
            E::N(i) => [&self.sample, &self.sample2][k][i as usize],
        };
        (0..2).all(|k| {
            let (x, y) = (val(a, k), val(b, k));
            let size = x.abs().max(y.abs()).max(scale[k]);
            (x - y).abs() <= 1e-13 * size && size > 0.0
        })
    }

    /// The largest magnitude among `es` at each sample state.
    pub fn magnitude(&self, es: &[E]) -> [f64; 2] {
        let mut m = [0.0f64; 2];
        for &e in es {
            for (k, mk) in m.iter_mut().enumerate() {
                let v = match e {
                    E::C(c) => c,
                    E::N(i) => [&self.sample, &self.sample2][k][i as usize],
                };
                *mk = mk.max(v.abs());
            }
        }
        m
    }

    fn push(&mut self, n: Node) -> E {
        if let Some(&i) = self.memo.get(&n) {
            return E::N(i);
        }
        let v = self.eval(n, 0, &self.sample);
        let v2 = self.eval(n, 1, &self.sample2);
        let i = self.nodes.len() as u32;
        self.nodes.push(n);
        self.sample.push(v);
        self.sample2.push(v2);
        self.memo.insert(n, i);
        E::N(i)
    }

    /// The sample value of `e`.
    pub fn value(&self, e: E) -> f64 {
        match e {
            E::C(c) => c,
            E::N(i) => self.sample[i as usize],
        }
    }

    /// An input entry.
    pub fn input(&mut self, inp: Input, j: usize) -> E {
        self.push(Node::In(inp, j as u32))
    }
    /// `(sin q_j, cos q_j)`.
    pub fn sin_cos(&mut self, j: usize) -> (E, E) {
        (
            self.push(Node::Sin(j as u32)),
            self.push(Node::Cos(j as u32)),
        )
    }

    /// `a + b`.
    pub fn add(&mut self, a: E, b: E) -> E {
        match (a, b) {
            (E::C(x), E::C(y)) => E::C(x + y),
            (E::C(c), e) | (e, E::C(c)) if c == 0.0 => e,
            (E::C(c), E::N(i)) | (E::N(i), E::C(c)) => self.push(Node::AddC(i, c.to_bits())),
            (E::N(i), E::N(k)) => {
                if let Node::Neg(m) = self.nodes[k as usize] {
                    return self.push(Node::Sub(i, m));
                }
                if let Node::Neg(m) = self.nodes[i as usize] {
                    return self.push(Node::Sub(k, m));
                }
                self.push(Node::Add(i.min(k), i.max(k)))
            }
        }
    }

    /// `a − b`.
    pub fn sub(&mut self, a: E, b: E) -> E {
        match (a, b) {
            (E::C(x), E::C(y)) => E::C(x - y),
            (e, E::C(0.0)) => e,
            (E::C(0.0), e) => self.neg(e),
            (E::N(i), E::C(c)) => self.push(Node::AddC(i, (-c).to_bits())),
            (E::C(_), E::N(_)) => {
                let nb = self.neg(b);
                self.add(a, nb)
            }
            (E::N(i), E::N(k)) => {
                if let Node::Neg(m) = self.nodes[k as usize] {
                    return self.add(E::N(i), E::N(m));
                }
                self.push(Node::Sub(i, k))
            }
        }
    }

    /// `−a`.
    pub fn neg(&mut self, a: E) -> E {
        match a {
            E::C(x) => E::C(-x),
            E::N(i) => match self.nodes[i as usize] {
                Node::Neg(m) => E::N(m),
                Node::MulC(m, c) => self.mul_c(E::N(m), -f64::from_bits(c)),
                Node::Sub(x, y) => self.push(Node::Sub(y, x)),
                _ => self.push(Node::Neg(i)),
            },
        }
    }

    fn mul_c(&mut self, a: E, c: f64) -> E {
        match a {
            E::C(x) => E::C(c * x),
            E::N(i) => {
                if c == 0.0 {
                    E::C(0.0)
                } else if c == 1.0 {
                    a
                } else if c == -1.0 {
                    self.neg(a)
                } else {
                    match self.nodes[i as usize] {
                        Node::MulC(m, d) => self.mul_c(E::N(m), c * f64::from_bits(d)),
                        Node::Neg(m) => self.mul_c(E::N(m), -c),
                        _ => self.push(Node::MulC(i, c.to_bits())),
                    }
                }
            }
        }
    }

    /// `a · b`.
    pub fn mul(&mut self, a: E, b: E) -> E {
        match (a, b) {
            (E::C(c), e) | (e, E::C(c)) => self.mul_c(e, c),
            (E::N(i), E::N(k)) => {
                // (−a) b = −(a b): the product is shared with the one of `a b`, and the sign
                // folds into the enclosing sum.
                if let Node::Neg(m) = self.nodes[i as usize] {
                    let p = self.mul(E::N(m), E::N(k));
                    return self.neg(p);
                }
                if let Node::Neg(m) = self.nodes[k as usize] {
                    let p = self.mul(E::N(i), E::N(m));
                    return self.neg(p);
                }
                self.push(Node::Mul(i.min(k), i.max(k)))
            }
        }
    }

    /// `1 / a`.
    pub fn recip(&mut self, a: E) -> E {
        match a {
            E::C(x) => E::C(1.0 / x),
            E::N(i) => self.push(Node::Recip(i)),
        }
    }

    /// `Σ_k a_k b_k`, skipping structural zeros.
    pub fn dot(&mut self, a: &[E], b: &[E]) -> E {
        let mut acc = E::C(0.0);
        for (&x, &y) in a.iter().zip(b) {
            let p = self.mul(x, y);
            acc = self.add(acc, p);
        }
        acc
    }

    /// Number of arithmetic nodes (multiplications, additions, ...; inputs and sin/cos not
    /// counted).
    pub fn count_ops(&self, live: &[bool]) -> usize {
        self.nodes
            .iter()
            .zip(live)
            .filter(|(n, &l)| l && !matches!(n, Node::In(..) | Node::Sin(_) | Node::Cos(_)))
            .count()
    }

    /// Marks the nodes the `roots` depend on.
    pub fn live(&self, roots: &[E]) -> Vec<bool> {
        let mut live = vec![false; self.nodes.len()];
        for r in roots {
            if let E::N(i) = r {
                live[*i as usize] = true;
            }
        }
        for i in (0..self.nodes.len()).rev() {
            if !live[i] {
                continue;
            }
            let mut mark = |k: u32| live[k as usize] = true;
            match self.nodes[i] {
                Node::In(..) | Node::Sin(_) | Node::Cos(_) => {}
                Node::Add(a, b) | Node::Sub(a, b) | Node::Mul(a, b) => {
                    mark(a);
                    mark(b);
                }
                Node::MulC(a, _) | Node::AddC(a, _) | Node::Neg(a) | Node::Recip(a) => mark(a),
            }
        }
        live
    }
}
