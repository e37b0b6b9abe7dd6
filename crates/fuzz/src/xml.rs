//! Grammar-aware mutation of URDF and SDFormat: the seed is parsed into a tree, the tree is
//! changed where the readers look (numbers, joint types, link references, elements), and
//! written back as XML.

use crate::rng::{Rng, INTERESTING};

/// An element: tag, attributes, children (elements or text).
#[derive(Clone, Debug)]
pub struct Elem {
    pub tag: String,
    pub attrs: Vec<(String, String)>,
    pub children: Vec<Item>,
}

/// A child of an element.
#[derive(Clone, Debug)]
pub enum Item {
    Elem(Elem),
    Text(String),
}

/// Parses a seed (a file of the repository, so well-formed) into a tree.
pub fn parse(text: &str) -> Elem {
    let doc = roxmltree::Document::parse(text).expect("seed files are well-formed XML");
    fn conv(n: roxmltree::Node) -> Elem {
        Elem {
            tag: n.tag_name().name().to_string(),
            attrs: n
                .attributes()
                .map(|a| (a.name().to_string(), a.value().to_string()))
                .collect(),
            children: n
                .children()
                .filter_map(|c| {
                    if c.is_element() {
                        Some(Item::Elem(conv(c)))
                    } else if c.is_text() {
                        let t = c.text().unwrap_or("");
                        (!t.trim().is_empty()).then(|| Item::Text(t.to_string()))
                    } else {
                        None
                    }
                })
                .collect(),
        }
    }
    conv(doc.root_element())
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Writes the tree as XML text.
pub fn write(e: &Elem, out: &mut String) {
    out.push('<');
    out.push_str(&e.tag);
    for (k, v) in &e.attrs {
        out.push_str(&format!(" {k}=\"{}\"", escape(v)));
    }
    if e.children.is_empty() {
        out.push_str("/>\n");
        return;
    }
    out.push('>');
    for c in &e.children {
        match c {
            Item::Elem(c) => write(c, out),
            Item::Text(t) => out.push_str(&escape(t)),
        }
    }
    out.push_str(&format!("</{}>\n", e.tag));
}

/// Every element, depth-first, as index paths from the root.
fn paths(e: &Elem, prefix: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
    out.push(prefix.clone());
    for (k, c) in e.children.iter().enumerate() {
        if let Item::Elem(c) = c {
            prefix.push(k);
            paths(c, prefix, out);
            prefix.pop();
        }
    }
}

fn at<'a>(e: &'a mut Elem, path: &[usize]) -> &'a mut Elem {
    match path.split_first() {
        None => e,
        Some((k, rest)) => match &mut e.children[*k] {
            Item::Elem(c) => at(c, rest),
            Item::Text(_) => unreachable!("paths lead to elements"),
        },
    }
}

/// Names of the `name` attributes of elements with `tag` (links, joints).
fn names(e: &Elem, tag: &str, out: &mut Vec<String>) {
    if e.tag == tag {
        if let Some((_, v)) = e.attrs.iter().find(|(k, _)| k == "name") {
            out.push(v.clone());
        }
    }
    for c in &e.children {
        if let Item::Elem(c) = c {
            names(c, tag, out);
        }
    }
}

/// A mutated number text: an interesting value, a scaled value or a perturbed digit string.
pub fn number(rng: &mut Rng, old: &str) -> String {
    match rng.below(4) {
        0 | 1 => rng.pick(&INTERESTING).to_string(),
        2 => match old.trim().parse::<f64>() {
            Ok(x) => format!(
                "{:e}",
                x * rng.pick(&[-1.0, 1e-9, 1e9, 1e150, 1e-150, 0.0, 2.0])
            ),
            Err(_) => "1".into(),
        },
        _ => format!("{:e}", rng.range(-10.0, 10.0)),
    }
}

/// Replaces one whitespace-separated token of a number list (`xyz`, `<pose>` text).
fn mutate_list(rng: &mut Rng, text: &str) -> String {
    let mut parts: Vec<String> = text.split_whitespace().map(str::to_string).collect();
    match rng.below(6) {
        0 => {
            parts.pop();
        }
        1 => parts.push(number(rng, "1")),
        _ if !parts.is_empty() => {
            let k = rng.below(parts.len());
            parts[k] = number(rng, &parts[k]);
        }
        _ => parts.push("1".into()),
    }
    parts.join(" ")
}

const JOINT_TYPES: [&str; 10] = [
    "revolute",
    "continuous",
    "prismatic",
    "fixed",
    "floating",
    "planar",
    "ball",
    "screw",
    "universal",
    "hinge",
];

/// One mutation of the tree.
fn mutate_once(rng: &mut Rng, root: &mut Elem) {
    let mut all = Vec::new();
    paths(root, &mut Vec::new(), &mut all);
    let path = rng.pick(&all).clone();
    let (mut links, mut joints) = (Vec::new(), Vec::new());
    names(root, "link", &mut links);
    names(root, "joint", &mut joints);
    match rng.below(12) {
        // A numeric attribute (every attribute parsed as numbers, or a list of them).
        0..=3 => {
            let e = at(root, &path);
            if !e.attrs.is_empty() {
                let k = rng.below(e.attrs.len());
                let v = e.attrs[k].1.clone();
                e.attrs[k].1 = if v.split_whitespace().count() > 1 {
                    mutate_list(rng, &v)
                } else {
                    number(rng, &v)
                };
            } else if let Some(Item::Text(t)) = e.children.first_mut() {
                *t = mutate_list(rng, t);
            }
        }
        // A joint type.
        4 => {
            let e = at(root, &path);
            if let Some(a) = e.attrs.iter_mut().find(|(k, _)| k == "type") {
                a.1 = rng.pick(&JOINT_TYPES).to_string();
            }
        }
        // A link reference (URDF `link=`, SDF <parent>/<child> text), maybe to a missing link.
        5 => {
            let e = at(root, &path);
            let target = if links.is_empty() || rng.chance(0.2) {
                "nowhere".to_string()
            } else {
                rng.pick(&links).clone()
            };
            if let Some(a) = e.attrs.iter_mut().find(|(k, _)| k == "link" || k == "name") {
                a.1 = target;
            } else if matches!(e.tag.as_str(), "parent" | "child") {
                e.children = vec![Item::Text(target)];
            }
        }
        // Delete an element.
        6 if !path.is_empty() => {
            let (k, parent) = path.split_last().unwrap();
            at(root, parent).children.remove(*k);
        }
        // Duplicate an element next to itself.
        7 if !path.is_empty() => {
            let (k, parent) = path.split_last().unwrap();
            let p = at(root, parent);
            let copy = p.children[*k].clone();
            p.children.insert(*k, copy);
        }
        // Move an element into another one.
        8 if path.len() > 1 => {
            let (k, parent) = path.split_last().unwrap();
            let item = at(root, parent).children.remove(*k);
            let mut all = Vec::new();
            paths(root, &mut Vec::new(), &mut all);
            let to = rng.pick(&all).clone();
            at(root, &to).children.push(item);
        }
        // Drop an attribute, or add a stray one.
        9 => {
            let e = at(root, &path);
            if !e.attrs.is_empty() && rng.chance(0.7) {
                let k = rng.below(e.attrs.len());
                e.attrs.remove(k);
            } else {
                e.attrs.push(("xyz".into(), mutate_list(rng, "0 0 1")));
            }
        }
        // An inertia: rounding noise, not positive semi-definite, huge.
        10 => {
            let e = at(root, &path);
            let value = rng
                .pick(&["2.4e-35", "-1e-3", "5", "1e308", "1.7e308", "0", "-0"])
                .to_string();
            let key = rng
                .pick(&["ixx", "ixy", "ixz", "iyy", "iyz", "izz", "value"])
                .to_string();
            match e.attrs.iter_mut().find(|(k, _)| *k == key) {
                Some(a) => a.1 = value,
                None if e.tag == "inertia" || e.tag == "mass" => e.attrs.push((key, value)),
                None => {}
            }
        }
        // Rename a link or joint to another's name.
        _ => {
            let e = at(root, &path);
            let pool = if rng.chance(0.5) { &links } else { &joints };
            if let (Some(a), false) = (
                e.attrs.iter_mut().find(|(k, _)| k == "name"),
                pool.is_empty(),
            ) {
                a.1 = rng.pick(pool).clone();
            }
        }
    }
}

/// A mutated model text and whether it belongs to the process-crashing class (deep nesting:
/// run through the CLI binary, not in-process).
pub fn mutate(rng: &mut Rng, seed: &Elem) -> (String, bool) {
    let mut tree = seed.clone();
    for _ in 0..1 + rng.below(3) {
        mutate_once(rng, &mut tree);
    }
    let mut text = String::new();
    if rng.chance(0.02) {
        text.push('\u{feff}');
    }
    write(&tree, &mut text);
    let mut deep = false;
    if rng.chance(0.002) {
        // Deep nesting inside the root element.
        let depth = *rng.pick(&[999, 1000, 1001, 5000, 12_400, 50_000]);
        if let Some(end) = text.rfind("</") {
            let nest = format!("{}{}", "<n>".repeat(depth), "</n>".repeat(depth));
            text.insert_str(end, &nest);
            deep = depth > 1000;
        }
    }
    if rng.chance(0.01) {
        // Raw damage: truncate, or a stray character.
        let mut cut = rng.below(text.len().max(1));
        while !text.is_char_boundary(cut) {
            cut -= 1;
        }
        if rng.chance(0.5) {
            text.truncate(cut);
        } else {
            text.insert(cut, *rng.pick(&['<', '>', '&', '"', '\0', 'é']));
        }
    }
    if rng.chance(0.001) {
        // A huge attribute value.
        if let Some(k) = text.find("name=\"") {
            text.insert_str(k + 6, &"x".repeat(1 << 20));
        }
    }
    (text, deep)
}
