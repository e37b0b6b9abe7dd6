//! A tiny scene model (positioned nodes and edges) with our own SVG writer and a DOT writer
//! that pins the same positions (`layout=neato`, `pos="x,y!"`).

use std::fmt::Write;

/// How a node is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Shape {
    /// A variable (circle).
    Circle,
    /// A known quantity (square).
    Square,
    /// A factor (small black dot).
    Dot,
    /// A rounded box with the given width (Bayes-tree cliques).
    Box(f64),
}

pub(crate) const R_CIRCLE: f64 = 19.0;
pub(crate) const H_SQUARE: f64 = 17.0;
pub(crate) const R_DOT: f64 = 4.5;
pub(crate) const H_BOX: f64 = 15.0;
pub(crate) const FONT: &str = "DejaVu Sans, Arial, sans-serif";

#[derive(Clone, Debug)]
pub(crate) struct Node {
    /// DOT id (ASCII).
    pub id: String,
    pub x: f64,
    pub y: f64,
    pub shape: Shape,
    pub label: String,
    pub fill: &'static str,
    pub stroke: &'static str,
    /// CSS class (`var`, `known`, `factor`, `clique`), used by tests and styling.
    pub class: &'static str,
    /// Tooltip (`<title>`).
    pub title: String,
}

#[derive(Clone, Debug)]
pub(crate) struct Edge {
    pub from: usize,
    pub to: usize,
    pub directed: bool,
    pub color: &'static str,
    pub class: &'static str,
    pub dashed: bool,
}

#[derive(Clone, Debug, Default)]
pub(crate) struct Scene {
    pub title: String,
    pub subtitle: String,
    pub nodes: Vec<Node>,
    pub edges: Vec<Edge>,
    /// (label, colour, shape) entries of the legend.
    pub legend: Vec<(String, &'static str, LegendKind)>,
    /// Extra SVG attributes of some nodes (node index, e.g. ` data-elim="3"`): the step
    /// bookkeeping of the explain report, which draws every step from one picture.
    pub node_data: Vec<(usize, String)>,
    /// Extra SVG attributes of some edges (edge index, attributes), as `node_data`.
    pub edge_data: Vec<(usize, String)>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum LegendKind {
    Circle,
    Square,
    Dot,
    Arrow,
}

/// XML-escapes text.
pub(crate) fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c => o.push(c),
        }
    }
    o
}

/// Escapes a DOT double-quoted string.
pub(crate) fn dot_esc(s: &str) -> String {
    s.replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}

/// Approximate width of `s` in pixels at font size `size` (combining marks take no space).
pub(crate) fn text_width(s: &str, size: f64) -> f64 {
    let mut w = 0.0;
    for c in s.chars() {
        let cu = c as u32;
        w += if (0x300..0x370).contains(&cu) {
            0.0
        } else if (0x2080..0x2090).contains(&cu) || (0x2070..0x2080).contains(&cu) {
            0.42
        } else if c == ' ' || c == ',' || c == '.' || c == ':' || c == '|' || c == 'i' {
            0.33
        } else if c.is_ascii_uppercase() || c == 'm' || c == 'w' {
            0.72
        } else {
            0.6
        };
    }
    w * size
}

pub(crate) fn fmt(x: f64) -> String {
    let r = (x * 10.0).round() / 10.0;
    if r == r.trunc() {
        format!("{}", r as i64)
    } else {
        format!("{r:.1}")
    }
}

pub(crate) type P = (f64, f64);

fn quad(p0: P, c: P, p1: P, t: f64) -> P {
    let u = 1.0 - t;
    (
        u * u * p0.0 + 2.0 * u * t * c.0 + t * t * p1.0,
        u * u * p0.1 + 2.0 * u * t * c.1 + t * t * p1.1,
    )
}

impl Node {
    /// Half width and half height of the node's outline.
    fn half_size(&self) -> (f64, f64) {
        match self.shape {
            Shape::Circle => (R_CIRCLE, R_CIRCLE),
            Shape::Square => (H_SQUARE, H_SQUARE),
            Shape::Dot => (R_DOT, R_DOT),
            Shape::Box(w) => (w / 2.0, H_BOX),
        }
    }

    /// Whether point `p` is within the node's outline grown by `margin`.
    fn contains(&self, p: P, margin: f64) -> bool {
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
fn route_margin(node: &Node) -> f64 {
    if node.shape == Shape::Dot {
        4.0
    } else {
        8.0
    }
}

/// A uniform grid over the nodes' outlines grown by [`route_margin`]: every cell lists the
/// nodes whose grown bounding box meets it, so the nodes that can contain a point are those of
/// its cell (a point outside every grown box finds none, or only nodes that reject it).
struct NodeGrid {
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
struct Obstacle {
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
    fn of(k: usize, n: &Node) -> Obstacle {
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

    fn contains(&self, p: P) -> bool {
        let (dx, dy) = ((p.0 - self.x).abs(), (p.1 - self.y).abs());
        if self.round {
            dx * dx + dy * dy < self.r2
        } else {
            dx < self.hw && dy < self.hh
        }
    }
}

impl NodeGrid {
    fn new(nodes: &[Node]) -> NodeGrid {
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
    fn at(&self, p: P) -> &[Obstacle] {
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
struct Seen {
    marks: Vec<u32>,
    stamp: u32,
    /// Outline tests so far.
    tests: u64,
}

impl Seen {
    fn next(&mut self) -> u32 {
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.marks.iter_mut().for_each(|m| *m = 0);
            self.stamp = 1;
        }
        self.stamp
    }
}

impl Scene {
    pub(crate) fn add_node(&mut self, n: Node) -> usize {
        self.nodes.push(n);
        self.nodes.len() - 1
    }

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

    /// The SVG picture.
    pub(crate) fn to_svg(&self) -> String {
        let margin = 24.0;
        let mut x0 = f64::INFINITY;
        let mut y0 = f64::INFINITY;
        let mut x1 = f64::NEG_INFINITY;
        let mut y1 = f64::NEG_INFINITY;
        for n in &self.nodes {
            let (hw, hh) = n.half_size();
            x0 = x0.min(n.x - hw);
            x1 = x1.max(n.x + hw);
            y0 = y0.min(n.y - hh);
            y1 = y1.max(n.y + hh);
        }
        if self.nodes.is_empty() {
            (x0, y0, x1, y1) = (0.0, 0.0, 200.0, 40.0);
        }
        let (routes, _) = self.routes();
        for &(a, c, b) in &routes {
            for k in 0..=24 {
                let p = quad(a, c, b, k as f64 / 24.0);
                x0 = x0.min(p.0 - 2.0);
                x1 = x1.max(p.0 + 2.0);
                y0 = y0.min(p.1 - 2.0);
                y1 = y1.max(p.1 + 2.0);
            }
        }
        let head = 18.0 + if self.subtitle.is_empty() { 0.0 } else { 18.0 } + 12.0;
        let legend_h = if self.legend.is_empty() { 0.0 } else { 34.0 };
        let title_w = text_width(&self.title, 15.0).max(text_width(&self.subtitle, 12.0));
        let legend_w: f64 = self
            .legend
            .iter()
            .map(|(l, _, _)| 34.0 + text_width(l, 12.0) + 18.0)
            .sum();
        let content_w = x1 - x0;
        let width = content_w.max(title_w).max(legend_w) + 2.0 * margin;
        let dx = margin - x0 + (width - 2.0 * margin - content_w) / 2.0;
        let dy = margin + head - y0;
        let height = (y1 - y0) + 2.0 * margin + head + legend_h;
        let mut s = String::new();
        let _ = writeln!(
            s,
            r#"<?xml version="1.0" encoding="UTF-8"?>
<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="{FONT}">"#,
            w = fmt(width),
            h = fmt(height)
        );
        let _ = writeln!(s, "<title>{}</title>", esc(&self.title));
        // Arrow heads, one per colour used.
        let mut colours: Vec<&str> = self
            .edges
            .iter()
            .filter(|e| e.directed)
            .map(|e| e.color)
            .collect();
        colours.extend(
            self.legend
                .iter()
                .filter(|l| l.2 == LegendKind::Arrow)
                .map(|l| l.1),
        );
        colours.sort_unstable();
        colours.dedup();
        if !colours.is_empty() {
            s.push_str("<defs>\n");
            for c in &colours {
                let _ = writeln!(
                    s,
                    r#"<marker id="{}" viewBox="0 0 10 10" refX="10" refY="5" markerWidth="9" markerHeight="9" markerUnits="userSpaceOnUse" orient="auto"><path d="M0,0 L10,5 L0,10 z" fill="{c}"/></marker>"#,
                    marker_id(c)
                );
            }
            s.push_str("</defs>\n");
        }
        let _ = writeln!(
            s,
            r#"<rect x="0" y="0" width="{}" height="{}" fill="white"/>"#,
            fmt(width),
            fmt(height)
        );
        let _ = writeln!(
            s,
            r#"<text class="title" x="{}" y="{}" font-size="15" font-weight="bold" text-anchor="middle">{}</text>"#,
            fmt(width / 2.0),
            fmt(margin + 6.0),
            esc(&self.title)
        );
        if !self.subtitle.is_empty() {
            let _ = writeln!(
                s,
                r##"<text class="subtitle" x="{}" y="{}" font-size="12" fill="#444" text-anchor="middle">{}</text>"##,
                fmt(width / 2.0),
                fmt(margin + 24.0),
                esc(&self.subtitle)
            );
        }
        fn data_of(n: usize, data: &[(usize, String)]) -> Vec<&str> {
            let mut v: Vec<&str> = vec![""; n];
            for (i, d) in data {
                v[*i] = d;
            }
            v
        }
        let edge_data = data_of(self.edges.len(), &self.edge_data);
        let node_data = data_of(self.nodes.len(), &self.node_data);
        // The most common stroke goes on the group, so that edges (tens of thousands in a
        // dense elimination picture) carry only what differs.
        let width_of = |e: &Edge| if e.directed { "1.8" } else { "1.3" };
        let mut strokes: std::collections::HashMap<(&str, &str), usize> = Default::default();
        for e in &self.edges {
            *strokes.entry((e.color, width_of(e))).or_default() += 1;
        }
        let common = (strokes.into_iter())
            .max_by(|a, b| a.1.cmp(&b.1).then(b.0.cmp(&a.0)))
            .map(|(k, _)| k);
        match common {
            Some((color, width)) => {
                let _ = writeln!(
                    s,
                    r#"<g class="edges" fill="none" stroke="{color}" stroke-width="{width}">"#
                );
            }
            None => s.push_str("<g class=\"edges\" fill=\"none\">\n"),
        }
        for (ei, (e, &(a, c, b))) in self.edges.iter().zip(&routes).enumerate() {
            // Within a twentieth of a pixel of the chord's midpoint: drawn as a line.
            let straight =
                ((a.0 + b.0) / 2.0 - c.0).abs() < 0.05 && ((a.1 + b.1) / 2.0 - c.1).abs() < 0.05;
            let _ = write!(
                s,
                r#"<path class="{}"{} d="M{},{}"#,
                e.class,
                edge_data[ei],
                fmt(a.0 + dx),
                fmt(a.1 + dy)
            );
            if straight {
                s.push_str(" L");
            } else {
                let _ = write!(s, " Q{},{} ", fmt(c.0 + dx), fmt(c.1 + dy));
            }
            let _ = write!(s, r#"{},{}""#, fmt(b.0 + dx), fmt(b.1 + dy));
            if common != Some((e.color, width_of(e))) {
                let _ = write!(s, r#" stroke="{}" stroke-width="{}""#, e.color, width_of(e));
            }
            if e.dashed {
                s.push_str(r#" stroke-dasharray="5,3""#);
            }
            if e.directed {
                let _ = write!(s, r#" marker-end="url(#{})""#, marker_id(e.color));
            }
            s.push_str("/>\n");
        }
        s.push_str("</g>\n<g class=\"nodes\">\n");
        for (ni, n) in self.nodes.iter().enumerate() {
            let (x, y) = (n.x + dx, n.y + dy);
            let _ = write!(s, r#"<g class="{}"{}>"#, n.class, node_data[ni]);
            if !n.title.is_empty() {
                let _ = write!(s, "<title>{}</title>", esc(&n.title));
            }
            match n.shape {
                Shape::Circle => {
                    let _ = write!(
                        s,
                        r#"<circle cx="{}" cy="{}" r="{}" fill="{}" stroke="{}" stroke-width="2"/>"#,
                        fmt(x),
                        fmt(y),
                        fmt(R_CIRCLE),
                        n.fill,
                        n.stroke
                    );
                }
                Shape::Square => {
                    let _ = write!(
                        s,
                        r#"<rect x="{}" y="{}" width="{}" height="{}" fill="{}" stroke="{}" stroke-width="2"/>"#,
                        fmt(x - H_SQUARE),
                        fmt(y - H_SQUARE),
                        fmt(2.0 * H_SQUARE),
                        fmt(2.0 * H_SQUARE),
                        n.fill,
                        n.stroke
                    );
                }
                Shape::Dot if n.fill == "#ffffff" => {
                    // A hollow factor (the planar wrench factor of a loop).
                    let _ = write!(
                        s,
                        r#"<circle cx="{}" cy="{}" r="{}" fill="{}" stroke="{}" stroke-width="2"/>"#,
                        fmt(x),
                        fmt(y),
                        fmt(R_DOT + 1.0),
                        n.fill,
                        n.stroke
                    );
                }
                Shape::Dot => {
                    let _ = write!(
                        s,
                        r#"<circle cx="{}" cy="{}" r="{}" fill="{}"/>"#,
                        fmt(x),
                        fmt(y),
                        fmt(R_DOT),
                        n.fill
                    );
                }
                Shape::Box(w) => {
                    let _ = write!(
                        s,
                        r#"<rect x="{}" y="{}" width="{}" height="{}" rx="6" fill="{}" stroke="{}" stroke-width="1.5"/>"#,
                        fmt(x - w / 2.0),
                        fmt(y - H_BOX),
                        fmt(w),
                        fmt(2.0 * H_BOX),
                        n.fill,
                        n.stroke
                    );
                }
            }
            if !n.label.is_empty() && n.shape == Shape::Dot {
                // A labelled factor: small text beside the dot.
                let _ = write!(
                    s,
                    r#"<text x="{}" y="{}" font-size="11" fill="{}" text-anchor="start">{}</text>"#,
                    fmt(x + 7.0),
                    fmt(y - 7.0),
                    n.stroke,
                    esc(&n.label)
                );
            } else if !n.label.is_empty() {
                let size = if matches!(n.shape, Shape::Box(_)) {
                    13
                } else {
                    15
                };
                let _ = write!(
                    s,
                    r#"<text x="{}" y="{}" font-size="{size}" text-anchor="middle">{}</text>"#,
                    fmt(x),
                    fmt(y + 0.36 * size as f64),
                    esc(&n.label)
                );
            }
            s.push_str("</g>\n");
        }
        s.push_str("</g>\n");
        if !self.legend.is_empty() {
            let ly = height - margin - 6.0;
            let mut lx = (width - legend_w) / 2.0;
            s.push_str("<g class=\"legend\">\n");
            for (label, colour, kind) in &self.legend {
                let cx = lx + 12.0;
                match kind {
                    LegendKind::Circle => {
                        let _ = write!(
                            s,
                            r#"<circle cx="{}" cy="{}" r="8" fill="{}" stroke="{}" stroke-width="1.5"/>"#,
                            fmt(cx),
                            fmt(ly),
                            lighten(colour),
                            colour
                        );
                    }
                    LegendKind::Square => {
                        let _ = write!(
                            s,
                            r#"<rect x="{}" y="{}" width="16" height="16" fill="{}" stroke="{}" stroke-width="1.5"/>"#,
                            fmt(cx - 8.0),
                            fmt(ly - 8.0),
                            lighten(colour),
                            colour
                        );
                    }
                    LegendKind::Dot => {
                        let _ = write!(
                            s,
                            r#"<circle cx="{}" cy="{}" r="{}" fill="{}"/>"#,
                            fmt(cx),
                            fmt(ly),
                            fmt(R_DOT),
                            colour
                        );
                    }
                    LegendKind::Arrow => {
                        let _ = write!(
                            s,
                            r#"<path d="M{},{} L{},{}" stroke="{}" stroke-width="1.8" fill="none" marker-end="url(#{})"/>"#,
                            fmt(cx - 12.0),
                            fmt(ly),
                            fmt(cx + 12.0),
                            fmt(ly),
                            colour,
                            marker_id(colour)
                        );
                    }
                }
                let _ = writeln!(
                    s,
                    r#"<text x="{}" y="{}" font-size="12">{}</text>"#,
                    fmt(cx + 18.0),
                    fmt(ly + 4.0),
                    esc(label)
                );
                lx += 34.0 + text_width(label, 12.0) + 18.0;
            }
            s.push_str("</g>\n");
        }
        s.push_str("</svg>\n");
        s
    }

    /// The DOT text: `graph` (or `digraph` when `directed`) with every node pinned where the
    /// SVG draws it, so `neato` (named in the file) reproduces the layout.
    pub(crate) fn to_dot(&self, name: &str, directed: bool) -> String {
        let (kw, op) = if directed {
            ("digraph", "->")
        } else {
            ("graph", "--")
        };
        let ymax = self.nodes.iter().map(|n| n.y).fold(0.0, f64::max);
        let mut s = String::new();
        let _ = writeln!(s, "{kw} {name} {{");
        let mut label = self.title.clone();
        if !self.subtitle.is_empty() {
            label.push('\n');
            label.push_str(&self.subtitle);
        }
        let _ = writeln!(
            s,
            "  graph [layout=neato, inputscale=72, splines=true, outputorder=edgesfirst, labelloc=t, label=\"{}\", fontname=\"DejaVu Sans\"];",
            dot_esc(&label)
        );
        let _ = writeln!(
            s,
            "  node [fontname=\"DejaVu Sans\", fontsize=14, fixedsize=true];"
        );
        for n in &self.nodes {
            let pos = format!("{},{}!", fmt(n.x), fmt(ymax - n.y));
            let attrs = match n.shape {
                Shape::Circle => format!(
                    "shape=circle, width=0.53, style=filled, fillcolor=\"{}\", color=\"{}\", penwidth=2",
                    n.fill, n.stroke
                ),
                Shape::Square => format!(
                    "shape=square, width=0.47, style=filled, fillcolor=\"{}\", color=\"{}\", penwidth=2",
                    n.fill, n.stroke
                ),
                Shape::Dot if n.fill == "#ffffff" => format!(
                    "shape=circle, width=0.12, fixedsize=true, color=\"{}\"",
                    n.stroke
                ),
                Shape::Dot => format!("shape=point, width=0.12, color=\"{}\"", n.fill),
                Shape::Box(w) => format!(
                    "shape=box, style=\"rounded,filled\", width={:.2}, height=0.42, fillcolor=\"{}\", color=\"{}\"",
                    w / 72.0,
                    n.fill,
                    n.stroke
                ),
            };
            let _ = writeln!(
                s,
                "  {} [label=\"{}\", tooltip=\"{}\", class=\"{}\", pos=\"{pos}\", {attrs}];",
                n.id,
                dot_esc(if n.shape == Shape::Dot { "" } else { &n.label }),
                dot_esc(&n.title),
                n.class
            );
        }
        for e in &self.edges {
            let mut attrs = format!("color=\"{}\", class=\"{}\"", e.color, e.class);
            if e.dashed {
                attrs.push_str(", style=dashed");
            }
            let _ = writeln!(
                s,
                "  {} {op} {} [{attrs}];",
                self.nodes[e.from].id, self.nodes[e.to].id
            );
        }
        s.push_str("}\n");
        s
    }
}

fn marker_id(colour: &str) -> String {
    format!("arrow-{}", colour.trim_start_matches('#'))
}

/// A light tint of a `#rrggbb` colour (node fills).
pub(crate) fn lighten(colour: &str) -> &'static str {
    crate::style::tint(colour)
}
