//! A tiny scene model (positioned nodes and edges) with our own SVG writer and a DOT writer
//! that pins the same positions (`layout=neato`, `pos="x,y!"`).

use std::fmt::Write;

mod route;

use route::quad;
pub(crate) use route::P;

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

impl Scene {
    pub(crate) fn add_node(&mut self, n: Node) -> usize {
        self.nodes.push(n);
        self.nodes.len() - 1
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
