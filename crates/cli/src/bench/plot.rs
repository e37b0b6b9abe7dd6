//! The scaling plot: time per link against the number of links on generated chains.
use super::*;

/// A generated serial chain of `n` links: revolute joints about alternating x and y axes, each
/// link a unit rod (1 kg, 1 m along z, radius 5 cm) whose joint sits at the tip of the previous.
pub fn chain_robot(n: usize) -> Robot {
    let mut model = RawModel {
        name: format!("chain{n}"),
        file: format!("generated chain of {n} links"),
        ..Default::default()
    };
    model.links.push(RawLink {
        name: "base".into(),
        line: 0,
        inertia: None,
    });
    let (m, len, r) = (1.0, 1.0, 0.05);
    let side = m * (3.0 * r * r + len * len) / 12.0;
    let rod = Inertia::new(
        m,
        Vec3::new(0.0, 0.0, len / 2.0),
        Mat3::from_diagonal(&Vec3::new(side, side, m * r * r / 2.0)),
    );
    for k in 0..n {
        let name = format!("link{}", k + 1);
        model.links.push(RawLink {
            name: name.clone(),
            line: 0,
            inertia: Some(rod),
        });
        model.joints.push(RawJoint {
            name: format!("joint{}", k + 1),
            line: 0,
            kind: RawJointKind::Movable(JointKind::Revolute),
            parent: if k == 0 {
                "base".into()
            } else {
                format!("link{k}")
            },
            child: name,
            parent_T_joint: Pose::from_translation(Vec3::new(
                0.0,
                0.0,
                if k == 0 { 0.0 } else { len },
            )),
            axis: if k % 2 == 0 {
                Vec3::new(1.0, 0.0, 0.0)
            } else {
                Vec3::new(0.0, 1.0, 0.0)
            },
            limits: Some(Limits {
                lower: -CLIP,
                upper: CLIP,
                effort: 100.0,
                velocity: 10.0,
            }),
        });
    }
    model.build().expect("a generated chain is a valid robot")
}

/// One curve of the plot: (links, ns per link) points.
pub struct Series {
    pub label: &'static str,
    pub points: Vec<(usize, f64)>,
}

/// The chain lengths of the plot, up to `max`.
pub(super) fn plot_sizes(max: usize) -> Vec<usize> {
    let mut v: Vec<usize> = [1, 2, 3, 5, 7, 10, 15, 20, 30, 50, 70, 100, 150, 200]
        .into_iter()
        .filter(|&n| n <= max)
        .collect();
    if v.last() != Some(&max) && max >= 1 {
        v.push(max);
    }
    v
}

/// Times graph inverse (rnea) and forward (aba), classic RNEA and ABA on chains of 1..=max
/// links (64 states cycled per size).
pub(super) fn scaling_series(max: usize, reps: usize) -> Result<Vec<Series>, CliError> {
    if max == 0 {
        return Err(CliError::Other("--plot-links: give at least 1".into()));
    }
    let labels = [
        "graph inverse (rnea ordering)",
        "graph forward (aba ordering)",
        "classic RNEA",
        "classic ABA",
    ];
    let mut series: Vec<Series> = labels
        .iter()
        .map(|&label| Series {
            label,
            points: Vec::new(),
        })
        .collect();
    let sizes = plot_sizes(max);
    let mut progress = Progress::new(sizes.len());
    for &n in &sizes {
        progress.step(&format!("scaling plot, chain of {n} links"));
        let robot = chain_robot(n);
        let states = States::new(&robot, 64);
        let inputs = states.inputs();
        let err =
            |e: fgdyn_dynamics::DynamicsError| CliError::Other(format!("chain of {n} links: {e}"));
        for (s, (known, ordering)) in [(Known::Qdd, Ordering::Rnea), (Known::Tau, Ordering::Aba)]
            .into_iter()
            .enumerate()
        {
            let plan = DynamicsGraph::new(&robot, &vec![known; n])
                .and_then(|g| g.plan(&ordering))
                .map_err(err)?;
            let mut ws = plan.new_workspace();
            let mut out = Output::new(n);
            for input in &inputs {
                plan.solve_into(&mut ws, input, &mut out).map_err(err)?;
            }
            let t = time_plan(&plan, &inputs, reps);
            series[s].points.push((n, t.median / n as f64));
        }
        let known = vec![Known::Qdd; n];
        let t = time_classic(&robot, &states, &known, ClassicAlgo::Rnea, reps)?;
        series[2].points.push((n, t.median / n as f64));
        let known = vec![Known::Tau; n];
        let t = time_classic(&robot, &states, &known, ClassicAlgo::Aba, reps)?;
        series[3].points.push((n, t.median / n as f64));
    }
    progress.finish();
    Ok(series)
}

pub(super) fn series_json(series: &[Series]) -> Value {
    json!({
        "plot": series.iter().map(|s| json!({
            "label": s.label,
            "points": s.points.iter().map(|(n, ns)| json!({"links": n, "ns_per_link": ns})).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
    })
}

pub(super) fn series_table(series: &[Series]) -> String {
    let mut s =
        String::from("ns per link (median solve time / number of links), generated chains\n");
    let _ = write!(s, "{:>6}", "links");
    for c in series {
        let _ = write!(s, "  {:>30}", c.label);
    }
    s.push('\n');
    for (k, (n, _)) in series[0].points.iter().enumerate() {
        let _ = write!(s, "{n:>6}");
        for c in series {
            let _ = write!(s, "  {:>30.1}", c.points[k].1);
        }
        s.push('\n');
    }
    s
}

pub(super) fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A "nice" tick step (1, 2 or 5 × 10^k) for about `count` ticks over `0..max`.
pub(super) fn nice_step(max: f64, count: f64) -> f64 {
    let raw = (max / count).max(1e-12);
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    mag * if f <= 1.0 {
        1.0
    } else if f <= 2.0 {
        2.0
    } else if f <= 5.0 {
        5.0
    } else {
        10.0
    }
}

/// The scaling plot: log-scaled x (links), linear y (ns per link), one polyline with markers
/// per series, axes with ticks, a legend.
pub fn scaling_svg(series: &[Series]) -> String {
    const W: f64 = 760.0;
    const H: f64 = 480.0;
    let (left, right, top, bottom) = (80.0, 20.0, 40.0, 60.0);
    let (pw, ph) = (W - left - right, H - top - bottom);
    let colors = [
        "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b",
    ];
    let xmax = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .max()
        .unwrap_or(1)
        .max(2) as f64;
    let ymax_data = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .filter(|y| y.is_finite())
        .fold(0.0, f64::max)
        .max(1e-9);
    let step = nice_step(ymax_data, 6.0);
    let ymax = (ymax_data / step).ceil() * step;
    let x = |n: f64| left + pw * (n.max(1.0).ln() / xmax.ln());
    let y = |v: f64| top + ph * (1.0 - v / ymax);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="{W}" height="{H}" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{}" y="22" text-anchor="middle" font-size="15">Time per link vs number of links (generated chains)</text>"#,
        W / 2.0
    );
    // Grid and ticks.
    let mut v = 0.0;
    while v <= ymax + step * 1e-6 {
        let yy = y(v);
        let _ = writeln!(
            s,
            r##"<line x1="{left}" y1="{yy:.1}" x2="{:.1}" y2="{yy:.1}" stroke="#e0e0e0"/>"##,
            left + pw
        );
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"#,
            left - 6.0,
            yy + 4.0,
            trim_num(v)
        );
        v += step;
    }
    let mut ticks: Vec<f64> = Vec::new();
    let mut decade = 1.0;
    while decade <= xmax {
        for m in [1.0, 2.0, 5.0] {
            if m * decade <= xmax {
                ticks.push(m * decade);
            }
        }
        decade *= 10.0;
    }
    for t in ticks {
        let xx = x(t);
        let _ = writeln!(
            s,
            r##"<line x1="{xx:.1}" y1="{top}" x2="{xx:.1}" y2="{:.1}" stroke="#e0e0e0"/>"##,
            top + ph
        );
        let _ = writeln!(
            s,
            r#"<text x="{xx:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
            top + ph + 18.0,
            trim_num(t)
        );
    }
    // Axes.
    let _ = writeln!(
        s,
        r#"<path d="M{left},{top} V{:.1} H{:.1}" fill="none" stroke="black"/>"#,
        top + ph,
        left + pw
    );
    let _ = writeln!(
        s,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">number of links (log scale)</text>"#,
        left + pw / 2.0,
        H - 15.0
    );
    let _ = writeln!(
        s,
        r#"<text x="18" y="{:.1}" text-anchor="middle" transform="rotate(-90 18 {:.1})">ns per link (median solve / links)</text>"#,
        top + ph / 2.0,
        top + ph / 2.0
    );
    // Curves.
    for (k, c) in series.iter().enumerate() {
        let color = colors[k % colors.len()];
        let pts: Vec<String> = c
            .points
            .iter()
            .filter(|p| p.1.is_finite())
            .map(|&(n, v)| format!("{:.1},{:.1}", x(n as f64), y(v)))
            .collect();
        let _ = writeln!(
            s,
            r#"<polyline points="{}" fill="none" stroke="{color}" stroke-width="2"/>"#,
            pts.join(" ")
        );
        for p in &pts {
            let (px, py) = p.split_once(',').unwrap();
            let _ = writeln!(s, r#"<circle cx="{px}" cy="{py}" r="3" fill="{color}"/>"#);
        }
    }
    // Legend.
    let (lx, ly) = (left + pw - 250.0, top + 10.0);
    let _ = writeln!(
        s,
        r##"<rect x="{lx}" y="{ly}" width="240" height="{}" fill="white" stroke="#999"/>"##,
        10.0 + 18.0 * series.len() as f64
    );
    for (k, c) in series.iter().enumerate() {
        let color = colors[k % colors.len()];
        let yy = ly + 16.0 + 18.0 * k as f64;
        let _ = writeln!(
            s,
            r#"<line x1="{}" y1="{yy}" x2="{}" y2="{yy}" stroke="{color}" stroke-width="2"/>"#,
            lx + 8.0,
            lx + 32.0
        );
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}">{}</text>"#,
            lx + 40.0,
            yy + 4.0,
            xml_escape(c.label)
        );
    }
    s.push_str("</svg>\n");
    s
}

/// A tick label: no trailing zeros.
pub(super) fn trim_num(v: f64) -> String {
    let t = format!("{v:.3}");
    let t = t.trim_end_matches('0').trim_end_matches('.');
    if t.is_empty() || t == "-0" {
        "0".into()
    } else {
        t.into()
    }
}
