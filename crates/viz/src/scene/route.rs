//! Edge routing of a [`Scene`]: each edge a quadratic Bézier bent away from the nodes it would
//! cross and clipped to its end nodes' outlines, against a uniform grid of node boxes (each
//! curve sample tests the nodes of its cell only, so routing is linear in the edges).

use super::{Edge, Node, Scene, Shape, H_BOX, H_SQUARE, R_CIRCLE, R_DOT};

pub(crate) type P = (f64, f64);

pub(super) fn quad(p0: P, c: P, p1: P, t: f64) -> P {
    let u = 1.0 - t;
    (
        u * u * p0.0 + 2.0 * u * t * c.0 + t * t * p1.0,
        u * u * p0.1 + 2.0 * u * t * c.1 + t * t * p1.1,
    )
}

impl Node {
    /// Half width and half height of the node's outline.
    pub(super) fn half_size(&self) -> (f64, f64) {
        match self.shape {
            Shape::Circle => (R_CIRCLE, R_CIRCLE),
            Shape::Square => (H_SQUARE, H_SQUARE),
            Shape::Dot => (R_DOT, R_DOT),
            Shape::Box(w) => (w / 2.0, H_BOX),
        }
    }

    /// Whether point `p` is within the node's outline grown by `margin`.
    pub(super) fn contains(&self, p: P, margin: f64) -> bool {
        let (dx, dy) = ((p.0 - self.x).abs(), (p.1 - self.y).abs());
        match self.shape {
            // Squared distances (`hypot` was two thirds of `fgdyn explain`'s time).
            Shape::Circle => dx * dx + dy * dy < (R_CIRCLE + margin) * (R_CIRCLE + margin),
            Shape::Dot => dx * dx + dy * dy < (R_DOT + margin) * (R_DOT + margin),
            Shape::Square => dx.max(dy) < H_SQUARE + margin,
            Shape::Box(w) => dx < w / 2.0 + margin && dy < H_BOX + margin,
        }
    }
}

/// The margin by which an edge keeps clear of a node it is not attached to.
pub(super) fn route_margin(node: &Node) -> f64 {
    if node.shape == Shape::Dot {
        4.0
    } else {
        8.0
    }
}

/// A uniform grid over the nodes' outlines grown by [`route_margin`]: every cell lists the
/// nodes whose grown bounding box meets it, so the nodes that can contain a point are those of
/// its cell (a point outside every grown box finds none, or only nodes that reject it).
pub(super) struct NodeGrid {
    x0: f64,
    y0: f64,
    cell: f64,
    nx: usize,
    ny: usize,
    /// Nodes of cell `(i, j)`: `nodes[start[j * nx + i]..start[j * nx + i + 1]]`.
    start: Vec<u32>,
    nodes: Vec<Obstacle>,
}

/// A node as the router sees it, its outline grown by [`route_margin`], stored in the grid
/// cells so that testing a sample touches no `Node`.
#[derive(Clone, Copy, Default)]
pub(super) struct Obstacle {
    /// Index in `Scene::nodes`.
    k: u32,
    x: f64,
    y: f64,
    /// Round outlines: the squared grown radius; boxes: the grown half width and height.
    round: bool,
    r2: f64,
    hw: f64,
    hh: f64,
}

impl Obstacle {
    pub(super) fn of(k: usize, n: &Node) -> Obstacle {
        let m = route_margin(n);
        let mut o = Obstacle {
            k: k as u32,
            x: n.x,
            y: n.y,
            ..Obstacle::default()
        };
        // The same arithmetic as `Node::contains(p, m)`.
        match n.shape {
            Shape::Circle => (o.round, o.r2) = (true, (R_CIRCLE + m) * (R_CIRCLE + m)),
            Shape::Dot => (o.round, o.r2) = (true, (R_DOT + m) * (R_DOT + m)),
            Shape::Square => (o.hw, o.hh) = (H_SQUARE + m, H_SQUARE + m),
            Shape::Box(w) => (o.hw, o.hh) = (w / 2.0 + m, H_BOX + m),
        }
        o
    }

    pub(super) fn contains(&self, p: P) -> bool {
        let (dx, dy) = ((p.0 - self.x).abs(), (p.1 - self.y).abs());
        if self.round {
            dx * dx + dy * dy < self.r2
        } else {
            dx < self.hw && dy < self.hh
        }
    }
}

impl NodeGrid {
    pub(super) fn new(nodes: &[Node]) -> NodeGrid {
        // Nodes drawn on top of an earlier one of the same shape (one factor at several steps
        // of the explain report's picture of all steps) are one obstacle.
        let mut drawn = std::collections::HashSet::new();
        let boxes: Vec<(usize, (f64, f64, f64, f64))> = (nodes.iter().enumerate())
            .filter(|(_, n)| {
                let shape = match n.shape {
                    Shape::Circle => 0,
                    Shape::Square => 1,
                    Shape::Dot => 2,
                    Shape::Box(w) => w.to_bits(),
                };
                drawn.insert((n.x.to_bits(), n.y.to_bits(), shape))
            })
            .map(|(k, n)| {
                let (hw, hh) = n.half_size();
                let m = route_margin(n);
                (k, (n.x - hw - m, n.y - hh - m, n.x + hw + m, n.y + hh + m))
            })
            .collect();
        let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for (_, b) in &boxes {
            (x0, y0, x1, y1) = (x0.min(b.0), y0.min(b.1), x1.max(b.2), y1.max(b.3));
        }
        if boxes.is_empty() || !(x1 - x0).is_finite() || !(y1 - y0).is_finite() {
            (x0, y0, x1, y1) = (0.0, 0.0, 1.0, 1.0);
        }
        // Cells about the size of a variable's grown outline, but no more cells than four per
        // node (a sparse picture of a few nodes far apart gets coarser cells).
        let mut cell = 2.0 * (R_CIRCLE + 8.0);
        let cap = 4 * boxes.len().max(1);
        while ((x1 - x0) / cell + 1.0) * ((y1 - y0) / cell + 1.0) > cap as f64 {
            cell *= 2.0;
        }
        let nx = ((x1 - x0) / cell) as usize + 1;
        let ny = ((y1 - y0) / cell) as usize + 1;
        let span = |lo: f64, hi: f64, o: f64, n: usize| {
            let i0 = (((lo - o) / cell).floor().max(0.0) as usize).min(n - 1);
            let i1 = (((hi - o) / cell).floor().max(0.0) as usize).min(n - 1);
            i0..=i1
        };
        // Counting sort of (cell, node) pairs: one pass to count, one to place.
        let mut start = vec![0u32; nx * ny + 1];
        for (_, b) in &boxes {
            for j in span(b.1, b.3, y0, ny) {
                for i in span(b.0, b.2, x0, nx) {
                    start[j * nx + i + 1] += 1;
                }
            }
        }
        for c in 0..nx * ny {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut list = vec![Obstacle::default(); start[nx * ny] as usize];
        for &(k, b) in &boxes {
            for j in span(b.1, b.3, y0, ny) {
                for i in span(b.0, b.2, x0, nx) {
                    list[fill[j * nx + i] as usize] = Obstacle::of(k, &nodes[k]);
                    fill[j * nx + i] += 1;
                }
            }
        }
        NodeGrid {
            x0,
            y0,
            cell,
            nx,
            ny,
            start,
            nodes: list,
        }
    }

    /// The nodes whose grown bounding box may contain `p`.
    pub(super) fn at(&self, p: P) -> &[Obstacle] {
        let (fx, fy) = ((p.0 - self.x0) / self.cell, (p.1 - self.y0) / self.cell);
        // Not `as usize` first: that saturates a negative (or NaN) coordinate to cell 0.
        if !(fx >= 0.0 && fy >= 0.0) {
            return &[];
        }
        let (i, j) = (fx as usize, fy as usize);
        if i >= self.nx || j >= self.ny {
            return &[];
        }
        let c = j * self.nx + i;
        &self.nodes[self.start[c] as usize..self.start[c + 1] as usize]
    }
}

/// Which nodes one candidate route has counted already (`marks[k] == stamp`).
pub(super) struct Seen {
    marks: Vec<u32>,
    stamp: u32,
    /// Outline tests so far.
    tests: u64,
}

impl Seen {
    pub(super) fn next(&mut self) -> u32 {
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.marks.iter_mut().for_each(|m| *m = 0);
            self.stamp = 1;
        }
        self.stamp
    }
}

impl Scene {
    /// The route of an edge: start, control point, end (a quadratic Bézier), bent away from
    /// every node it would otherwise cross, and clipped to the outlines of its end nodes.
    /// `grid` is [`NodeGrid::new`] of this scene, `seen` its scratch.
    fn route(&self, e: &Edge, grid: &NodeGrid, seen: &mut Seen) -> (P, P, P) {
        let a = &self.nodes[e.from];
        let b = &self.nodes[e.to];
        let (p0, p1) = ((a.x, a.y), (b.x, b.y));
        if let (Shape::Box(_), Shape::Box(_)) = (a.shape, b.shape) {
            // Tree levels: straight from the bottom of the parent to the top of the child.
            let (s, t) = ((a.x, a.y + H_BOX), (b.x, b.y - H_BOX - 1.0));
            return (s, ((s.0 + t.0) / 2.0, (s.1 + t.1) / 2.0), t);
        }
        let (dx, dy) = (p1.0 - p0.0, p1.1 - p0.1);
        let len = dx.hypot(dy).max(1e-9);
        let normal = (-dy / len, dx / len);
        let mid = ((p0.0 + p1.0) / 2.0, (p0.1 + p1.1) / 2.0);
        // The number of nodes the curve through `c` crosses (a node contains one of 39
        // samples within its outline grown by a margin), counted up to `limit` (a candidate
        // with `limit` crossings loses to the best so far anyway). Only the nodes of the grid
        // cell of each sample are tested: testing every node, even behind a bounding-box
        // reject, made routing O(edges × nodes) (a 100-link chain took over 300 s).
        let mut hits = |c: P, limit: usize| -> usize {
            let stamp = seen.next();
            let mut n = 0;
            for s in 1..40 {
                let p = quad(p0, c, p1, s as f64 / 40.0);
                for o in grid.at(p) {
                    let k = o.k as usize;
                    if k == e.from || k == e.to || seen.marks[k] == stamp {
                        continue;
                    }
                    // A node drawn where an end node is (the same factor at another step of
                    // the explain report's one picture of all steps) is no obstacle.
                    if (o.x, o.y) == p0 || (o.x, o.y) == p1 {
                        continue;
                    }
                    seen.tests += 1;
                    if o.contains(p) {
                        seen.marks[k] = stamp;
                        n += 1;
                        if n >= limit {
                            return n;
                        }
                    }
                }
            }
            n
        };
        let mut best = (usize::MAX, mid);
        for k in [0i32, 1, -1, 2, -2, 3, -3, 4, -4, 6, -6, 8, -8] {
            let off = k as f64 * 0.22 * len.min(260.0) + k.signum() as f64 * 8.0;
            let c = (mid.0 + normal.0 * off, mid.1 + normal.1 * off);
            let h = hits(c, best.0);
            if h < best.0 {
                best = (h, c);
            }
            if h == 0 {
                break;
            }
        }
        let c = best.1;
        // Clip to the outlines.
        let mut t0 = 0.0;
        while t0 < 0.5 && a.contains(quad(p0, c, p1, t0), 0.0) {
            t0 += 0.005;
        }
        let gap = if e.directed { 1.0 } else { 0.0 };
        let mut t1 = 1.0;
        while t1 > 0.5 && b.contains(quad(p0, c, p1, t1), gap) {
            t1 -= 0.005;
        }
        // The sub-curve on [t0, t1] by blossoming.
        let blossom = |s: f64, t: f64| -> P {
            let w0 = (1.0 - s) * (1.0 - t);
            let w1 = (1.0 - s) * t + s * (1.0 - t);
            let w2 = s * t;
            (
                w0 * p0.0 + w1 * c.0 + w2 * p1.0,
                w0 * p0.1 + w1 * c.1 + w2 * p1.1,
            )
        };
        (blossom(t0, t0), blossom(t0, t1), blossom(t1, t1))
    }

    /// The route of every edge ([`Scene::route`]) and the work it took: the number of node
    /// outlines tested against a sample (linear in the edges: each sample meets the few nodes
    /// of its grid cell).
    pub(crate) fn routes(&self) -> (Vec<(P, P, P)>, u64) {
        let grid = NodeGrid::new(&self.nodes);
        let mut seen = Seen {
            marks: vec![0; self.nodes.len()],
            stamp: 0,
            tests: 0,
        };
        let routes = (self.edges.iter())
            .map(|e| self.route(e, &grid, &mut seen))
            .collect();
        (routes, seen.tests)
    }
}
