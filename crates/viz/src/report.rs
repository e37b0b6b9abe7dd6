//! `explain_html`: one self-contained HTML page (inline SVG, CSS and JavaScript; no network,
//! no external assets) that explains the elimination of a dynamics factor graph under several
//! orderings: the factor graph, a step slider (remaining factor graph and the Bayes net so
//! far), the block matrix with its fill-in, the Bayes tree, the algorithm listing, and a table
//! of flops, fill-in and width per ordering.
//!
//! Stable ids for tests and readers: `#factor-graph-view`, `#ordering-select`, `#flops-table`
//! (one `tr.ordering-row[data-ordering=NAME]` per ordering), `#step-slider`, `#step-prev`,
//! `#step-next`, `#step-label`, `#graph-view`, `#dag-view`, `#order-list`, `#matrix-view`,
//! `#filled-view`, `#tree-view`, `#algorithm-view`, and the data in `#report-data`
//! (`application/json`).
//!
//! Steps are encoded as differences: per ordering one picture of the whole elimination
//! (`graph`: every factor of the plan with `data-born`/`data-died`, every variable with
//! `data-elim`) and of the whole Bayes net (`dag`: edges with `data-step`), from which the
//! page draws step `k` by removing what is not there yet (or any more) and hollowing
//! variables; `steps` holds the labels only. Whole pictures per step made the report
//! quadratic in the graph (66 MB for a 32-DoF robot). Beside the selected ordering, the
//! report embeds the others' pictures within [`PICTURE_BUDGET`]; an ordering past it (CRBA's
//! dense mass matrix on a long chain) keeps its table row, order and step labels, and its
//! pictures are replaced by a note (`omitted`).

use crate::scene::esc;
use crate::FactorGraphOptions;
use fgdyn_dynamics::{DynamicsPlan, Known, Ordering, OrderingMethod, TreeJoint};
use std::fmt::Write;

/// The orderings an explain report compares for a problem with `known`: the classic one(s)
/// that apply (`rnea` for inverse dynamics; `crba` and `aba` for forward and hybrid dynamics),
/// then the generic `colamd`, `amd`, `nd`, `md` and `natural`.
pub fn explain_orderings(known: &[Known]) -> Vec<Ordering> {
    let mut v = if known.iter().all(|k| *k == Known::Qdd) {
        vec![Ordering::Rnea]
    } else {
        vec![Ordering::Crba, Ordering::Aba]
    };
    v.extend([
        Ordering::Generic(OrderingMethod::Colamd),
        Ordering::Generic(OrderingMethod::Amd),
        Ordering::Generic(OrderingMethod::NestedDissection),
        Ordering::Generic(OrderingMethod::MinDegree),
        Ordering::Generic(OrderingMethod::Natural),
    ]);
    v
}

/// Bytes of pictures (SVG and listing text) a report embeds beside the selected ordering's,
/// which are always there: the other orderings' are embedded in table order while their total
/// stays within it, the rest replaced by a note (CRBA's dense mass matrix alone is 16 MB on a
/// 100-link chain; every other ordering about 1 MB).
pub const PICTURE_BUDGET: usize = 4_000_000;

/// A JSON string literal that is also safe inside an HTML `<script>` element.
fn js(s: &str) -> String {
    let mut o = String::with_capacity(s.len() + 2);
    o.push('"');
    let mut prev = '\0';
    for c in s.chars() {
        match c {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            '\n' => o.push_str("\\n"),
            '\r' => o.push_str("\\r"),
            '\t' => o.push_str("\\t"),
            '/' if prev == '<' => o.push_str("\\/"),
            '!' if prev == '<' => o.push_str("\\u0021"),
            '\u{2028}' => o.push_str("\\u2028"),
            '\u{2029}' => o.push_str("\\u2029"),
            c if (c as u32) < 0x20 => {
                let _ = write!(o, "\\u{:04x}", c as u32);
            }
            c => o.push(c),
        }
        prev = c;
    }
    o.push('"');
    o
}

/// An SVG document made fit to inline into HTML: no XML declaration, and its ids (arrow-head
/// markers) prefixed with `slot` so that pictures shown side by side never share one.
fn inline_svg(svg: &str, slot: &str) -> String {
    let body = match svg.find("<svg") {
        Some(k) => &svg[k..],
        None => svg,
    };
    body.replace("id=\"", &format!("id=\"{slot}-"))
        .replace("url(#", &format!("url(#{slot}-"))
}

/// One self-contained HTML page explaining the elimination of one dynamics factor graph under
/// every plan of `plans` (all of the same graph, e.g. one per [`explain_orderings`] entry);
/// `selected` is the index of the plan shown first. Panics when `plans` is empty.
pub fn explain_html(plans: &[DynamicsPlan], selected: usize) -> String {
    assert!(!plans.is_empty(), "explain_html needs at least one plan");
    let selected = selected.min(plans.len() - 1);
    let g = plans[0].dynamics_graph();
    let robot = g.robot();
    let title = format!(
        "Explain the dynamics: \"{}\", {}",
        robot.name,
        g.problem_name()
    );
    let given = |t: TreeJoint| match (t.qdd_known(), t.tau_known()) {
        (true, false) => "q\u{308}",
        (false, true) => "τ",
        (true, true) => "q\u{308} and τ",
        (false, false) => "neither q\u{308} nor τ",
    };
    let problem = g.problem();
    // A floating base's root joint first (info order).
    let root = robot
        .floating_base
        .as_ref()
        .map(|f| (&f.joint_name, problem.root));
    let known: Vec<String> = (root.into_iter())
        .chain((robot.joints.iter().map(|j| &j.name)).zip(problem.joints.iter().copied()))
        .map(|(name, t)| format!("{name}: {} known", given(t)))
        // Loop joints; rigid contacts are closures to the world, nothing given.
        .chain(g.loop_specs().enumerate().filter_map(|(k, l)| {
            match (l.is_world_fixed(), problem.loops.get(k)) {
                (true, _) => Some(format!("{}: rigid, to the world", l.name)),
                (false, Some(&t)) => Some(format!("{}: {} known", l.name, given(t))),
                (false, None) => None,
            }
        }))
        .collect();

    // ---- data: per ordering, per step ------------------------------------------------------
    let mut data = String::new();
    let _ = write!(data, "{{\"selected\":{selected},\"orderings\":[");
    let mut spent = 0;
    for (oi, p) in plans.iter().enumerate() {
        if oi > 0 {
            data.push(',');
        }
        let plan = p.plan();
        let order = plan.ordering().as_slice();
        let _ = write!(
            data,
            "{{\"name\":{},\"flops\":{},\"fill_in\":{},\"width\":{},\"order\":[",
            js(p.ordering_name()),
            plan.flops(),
            plan.fill_in(),
            plan.bayes_tree().width()
        );
        for (k, &v) in order.iter().enumerate() {
            if k > 0 {
                data.push(',');
            }
            data.push_str(&js(&crate::style::var_label(g, v)));
        }
        // Every step from one picture of each view (the page removes what is not live at the
        // step and hollows variables): size linear in the graph, not quadratic.
        let (graph_view, dag_view) = match g.num_loops() {
            0 => (
                crate::factor_graph::elimination_scene(p),
                crate::dag::net_scene(p),
            ),
            _ => (
                crate::loops::elimination_scene(p),
                crate::loops::net_scene(p),
            ),
        };
        let pictures = [
            ("graph", inline_svg(&graph_view.to_svg(), "graph")),
            ("dag", inline_svg(&dag_view.to_svg(), "dag")),
            ("matrix", inline_svg(&crate::matrix_svg(p, false), "matrix")),
            ("filled", inline_svg(&crate::matrix_svg(p, true), "filled")),
            ("tree", inline_svg(&crate::bayes_tree_svg(p), "tree")),
            ("algorithm", crate::algorithm_listing(p)),
        ];
        let size: usize = pictures.iter().map(|(_, x)| x.len()).sum();
        let omitted = oi != selected && spent + size > PICTURE_BUDGET;
        if oi != selected && !omitted {
            spent += size;
        }
        if omitted {
            let _ = write!(
                data,
                "],\"omitted\":{}",
                js(&format!(
                    "The pictures of ordering {name} ({:.1} MB) are left out to keep this report \
                     small: `fgdyn explain` with the same arguments and `--ordering {name}` \
                     shows them.",
                    size as f64 / 1e6,
                    name = p.ordering_name()
                ))
            );
        } else {
            data.push(']');
        }
        for (key, x) in &pictures {
            let x = if omitted { "" } else { x.as_str() };
            let _ = write!(data, ",\"{key}\":{}", js(x));
        }
        data.push_str(",\"steps\":[");
        for k in 0..=order.len() {
            if k > 0 {
                data.push(',');
            }
            let _ = write!(data, "{{\"label\":{}}}", js(&step_label(p, k)));
        }
        data.push_str("]}");
    }
    data.push_str("]}");

    // ---- page ------------------------------------------------------------------------------
    let sel = &plans[selected];
    let n_sel = sel.plan().ordering().as_slice().len();
    let best = plans.iter().map(|p| p.plan().flops()).min().unwrap_or(0);
    let mut h = String::new();
    let _ = write!(
        h,
        r##"<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta name="generator" content="fgdyn-viz">
<title>{title}</title>
<style>{CSS}</style>
</head>
<body>
<header>
<h1 id="report-title">{title}</h1>
<p class="meta">{n} joints{base} ({known}); {vars} variables, {factors} factors. Everything below is drawn from the real factor graph and its symbolic elimination (Xie &amp; Dellaert, <i>A Unified Method for Solving Inverse, Forward, and Hybrid Manipulator Dynamics using Factor Graphs</i>).</p>
</header>
<section id="factor-graph">
<h2>1. The factor graph</h2>
<p>Variables are circles (τ torques, F wrenches, V̇ twist accelerations, q̈ joint accelerations); factors are black dots — (5) twist acceleration, (6) wrench balance, (7) torque. The known quantities are squares.</p>
<div class="view" id="factor-graph-view">{fg}</div>
</section>
<section id="orderings">
<h2>2. Orderings</h2>
<p><label for="ordering-select">Elimination ordering:</label>
<select id="ordering-select">"##,
        title = esc(&title),
        n = robot.dof(),
        base = match &robot.floating_base {
            Some(_) => " and a floating base (link 0)",
            None => "",
        },
        known = esc(&known.join(", ")),
        vars = g.graph().num_variables(),
        factors = g.graph().num_factors(),
        fg = inline_svg(
            &crate::factor_graph_svg(g, FactorGraphOptions { show_known: true }),
            "fg"
        ),
    );
    for (oi, p) in plans.iter().enumerate() {
        let _ = write!(
            h,
            r##"<option value="{}"{}>{}</option>"##,
            esc(p.ordering_name()),
            if oi == selected { " selected" } else { "" },
            esc(p.ordering_name())
        );
    }
    h.push_str(
        r##"</select> <span class="hint">(or click a row of the table)</span></p>
<table id="flops-table">
<thead><tr><th>ordering</th><th>flops</th><th>× best</th><th>fill-in</th><th>width</th><th>scalar width</th><th>cliques</th></tr></thead>
<tbody>
"##,
    );
    for (oi, p) in plans.iter().enumerate() {
        let plan = p.plan();
        let tree = plan.bayes_tree();
        let flops = plan.flops();
        let mut class = String::from("ordering-row");
        if oi == selected {
            class.push_str(" selected");
        }
        if flops == best {
            class.push_str(" best");
        }
        let _ = writeln!(
            h,
            r##"<tr class="{class}" data-ordering="{name}" data-index="{oi}"><td class="name">{name}</td><td class="flops">{flops}</td><td class="ratio">{ratio:.2}</td><td class="fill">{fill}</td><td class="width">{width}</td><td class="swidth">{swidth}</td><td class="cliques">{cliques}</td></tr>"##,
            name = esc(p.ordering_name()),
            ratio = flops as f64 / best.max(1) as f64,
            fill = plan.fill_in(),
            width = tree.width(),
            swidth = tree.scalar_width(),
            cliques = tree.cliques.len(),
        );
    }
    let first = step_label(sel, 0);
    let _ = write!(
        h,
        r##"</tbody>
</table>
<p class="hint">flops: multiply-adds of one numeric solve (elimination and back-substitution); fill-in: blocks of R whose variables share no factor of the graph; width: the largest clique of the Bayes tree, in variables (scalar width: in scalars). The lowest flops are in bold.</p>
</section>
<section id="elimination">
<h2>3. Elimination, one variable at a time</h2>
<div class="controls">
<button id="step-prev" type="button" aria-label="previous step">◀</button>
<input id="step-slider" type="range" min="0" max="{n_sel}" value="0" step="1" aria-label="elimination step">
<button id="step-next" type="button" aria-label="next step">▶</button>
<span id="step-label">{first}</span>
</div>
<ol id="order-list" class="order"></ol>
<div class="pair">
<figure><figcaption>Factor graph still to eliminate (eliminated variables hollow, new factors grey)</figcaption><div class="view" id="graph-view"></div></figure>
<figure><figcaption>Bayes net so far (the DAG; variables not yet eliminated hollow)</figcaption><div class="view" id="dag-view"></div></figure>
</div>
</section>
<section id="matrix">
<h2>4. The matrix and its fill-in</h2>
<div class="pair">
<figure><figcaption>A: rows = factors, columns = variables in elimination order</figcaption><div class="view" id="matrix-view"></div></figure>
<figure><figcaption>R: the eliminated system, fill-in in red</figcaption><div class="view" id="filled-view"></div></figure>
</div>
</section>
<section id="tree">
<h2>5. The Bayes tree</h2>
<div class="view" id="tree-view"></div>
</section>
<section id="algorithm">
<h2>6. The algorithm</h2>
<p>The back-substitution program the ordering implies (for rnea: the paper's Algorithm 1), one line per conditional.</p>
<pre id="algorithm-view"></pre>
</section>
<footer>Generated by fgdyn explain. Self-contained: no network access, no external files.</footer>
<script type="application/json" id="report-data">{data}</script>
<script>{JS}</script>
</body>
</html>
"##,
        first = esc(&first),
    );
    h
}

/// The label of step `k` (0: before elimination).
fn step_label(p: &DynamicsPlan, k: usize) -> String {
    let g = p.dynamics_graph();
    let plan = p.plan();
    let n = plan.conditionals().len();
    if k == 0 {
        return format!(
            "Step 0 of {n} ({}): before elimination — the whole factor graph, no conditional yet",
            p.ordering_name()
        );
    }
    let c = &plan.conditionals()[k - 1];
    let frontal = crate::style::var_label(g, c.frontal);
    let cond = if c.parents.is_empty() {
        format!("p({frontal})")
    } else {
        let parents: Vec<String> = c
            .parents
            .iter()
            .map(|&v| crate::style::var_label(g, v))
            .collect();
        format!("p({frontal} | {})", parents.join(", "))
    };
    format!(
        "Step {k} of {n} ({}): eliminate {frontal} by {} → conditional {cond}",
        p.ordering_name(),
        plan.steps()[k - 1].method.name()
    )
}

const CSS: &str = r##"
body{font-family:"DejaVu Sans",Arial,sans-serif;margin:0 auto;max-width:1500px;padding:0 18px 30px;color:#222;background:#fafafa}
h1{font-size:1.5em;margin:18px 0 4px}h2{font-size:1.15em;margin:26px 0 8px;border-bottom:1px solid #ccc;padding-bottom:3px}
.meta,.hint{color:#555;font-size:.9em}
section{background:#fff;border:1px solid #e2e2e2;border-radius:6px;padding:4px 16px 14px;margin-top:14px}
.view{overflow:auto}.view svg{max-width:100%;height:auto;display:block;margin:0 auto}
.pair{display:flex;flex-wrap:wrap;gap:14px}.pair figure{flex:1 1 560px;margin:0;min-width:0}
#graph-view g.eliminated{opacity:.3}#graph-view g.eliminated circle{stroke-dasharray:4 3}#dag-view g.eliminated{opacity:.4}
figcaption{font-size:.85em;color:#444;margin:4px 0}
.controls{display:flex;align-items:center;gap:8px;flex-wrap:wrap;margin:6px 0}
#step-slider{flex:1 1 320px}#step-label{flex:1 1 100%;font-weight:bold}
button{font-size:1em;padding:2px 10px}
table{border-collapse:collapse;font-size:.92em}th,td{border:1px solid #ccc;padding:3px 10px;text-align:right}
td.name,th:first-child{text-align:left}tr.ordering-row{cursor:pointer}tr.ordering-row:hover{background:#f0f4fa}
tr.selected{background:#dce8f7}tr.best td.flops{font-weight:bold}
ol.order{display:flex;flex-wrap:wrap;gap:4px;list-style:none;padding:0;margin:6px 0;font-size:.9em}
ol.order li{border:1px solid #bbb;border-radius:4px;padding:1px 6px;background:#fff;cursor:pointer}
ol.order li.done{background:#e6e6e6;color:#777}ol.order li.current{background:#2b6cb0;color:#fff;border-color:#2b6cb0}
p.omitted{color:#8a5a00;background:#fff8e6;border:1px solid #f0d9a8;padding:8px}
pre{background:#f6f6f6;padding:10px;overflow:auto;font-size:.88em;line-height:1.35}
footer{color:#777;font-size:.8em;margin-top:18px}
"##;

const JS: &str = r##"
(function(){
"use strict";
var D=JSON.parse(document.getElementById("report-data").textContent);
var sel=document.getElementById("ordering-select"),slider=document.getElementById("step-slider");
var label=document.getElementById("step-label"),list=document.getElementById("order-list");
var $=function(id){return document.getElementById(id);};
var cur=D.selected;
function showStep(k){
  var o=D.orderings[cur];k=Math.max(0,Math.min(o.steps.length-1,k|0));
  slider.value=String(k);
  var s=o.steps[k];
  label.textContent=s.label;
  // Graph: factors live after step k (born <= k < died), eliminated variables hollow.
  draw("graph-view",o.graph,k,function(e){return e<=k;});
  // Bayes net: conditionals of steps <= k, variables not eliminated yet hollow.
  draw("dag-view",o.dag,k,function(e){return e>k;});
  var items=list.children;
  for(var i=0;i<items.length;i++){
    items[i].className=i<k-1?"done":(i===k-1?"current":"");
  }
}
// A picture, or the report's note where its ordering's pictures were left out.
function show(id,svg){
  var v=$(id),o=D.orderings[cur];
  if(o.omitted){v.textContent="";var p=document.createElement("p");p.className="omitted";p.textContent=o.omitted;v.appendChild(p);}
  else{v.innerHTML=svg;}
  return v;
}
function draw(id,svg,k,hollow){
  var v=show(id,svg);
  var els=v.querySelectorAll("[data-born],[data-step]"),i,e;
  for(i=0;i<els.length;i++){
    e=els[i];
    var gone=e.hasAttribute("data-step")?Number(e.getAttribute("data-step"))>k:
      !(Number(e.getAttribute("data-born"))<=k&&k<Number(e.getAttribute("data-died")));
    if(gone){e.parentNode.removeChild(e);}
  }
  els=v.querySelectorAll("g[data-elim]");
  for(i=0;i<els.length;i++){
    e=els[i];
    if(hollow(Number(e.getAttribute("data-elim")))){
      e.setAttribute("class","var eliminated");
      var c=e.querySelector("circle");if(c){c.setAttribute("fill","#ffffff");}
    }
  }
}
function showOrdering(i){
  cur=i;var o=D.orderings[i];
  sel.value=o.name;
  slider.max=String(o.steps.length-1);
  list.innerHTML="";
  o.order.forEach(function(v,j){
    var li=document.createElement("li");li.textContent=(j+1)+". "+v;li.title="go to step "+(j+1);
    li.addEventListener("click",function(){showStep(j+1);});
    list.appendChild(li);
  });
  ["matrix","filled","tree"].forEach(function(k){show(k+"-view",o[k]);});
  $("algorithm-view").textContent=o.omitted||o.algorithm;
  var rows=document.querySelectorAll("#flops-table tr.ordering-row");
  for(var r=0;r<rows.length;r++){rows[r].classList.toggle("selected",r===i);}
  showStep(Number(slider.value));
}
sel.addEventListener("change",function(){
  for(var i=0;i<D.orderings.length;i++){if(D.orderings[i].name===sel.value){showOrdering(i);return;}}
});
slider.addEventListener("input",function(){showStep(Number(slider.value));});
$("step-prev").addEventListener("click",function(){showStep(Number(slider.value)-1);});
$("step-next").addEventListener("click",function(){showStep(Number(slider.value)+1);});
var rows=document.querySelectorAll("#flops-table tr.ordering-row");
for(var r=0;r<rows.length;r++){(function(i){rows[i].addEventListener("click",function(){showOrdering(i);});})(r);}
showOrdering(cur);
})();
"##;
