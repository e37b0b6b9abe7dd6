//! Test helpers: a small structural DOT parser and model loading.
#![allow(dead_code)]

use std::collections::BTreeMap;

pub type Attrs = BTreeMap<String, String>;

/// The structure of a DOT file.
#[derive(Debug, Default)]
pub struct Dot {
    pub directed: bool,
    pub name: String,
    pub graph_attrs: Attrs,
    pub nodes: BTreeMap<String, Attrs>,
    pub edges: Vec<(String, String, Attrs)>,
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Id(String),
    Str(String),
    Punct(char),
    EdgeOp(&'static str),
}

fn lex(s: &str) -> Result<Vec<Tok>, String> {
    let cs: Vec<char> = s.chars().collect();
    let mut i = 0;
    let mut out = Vec::new();
    while i < cs.len() {
        let c = cs[i];
        if c.is_whitespace() {
            i += 1;
        } else if c == '/' && cs.get(i + 1) == Some(&'/') {
            while i < cs.len() && cs[i] != '\n' {
                i += 1;
            }
        } else if c == '"' {
            let mut t = String::new();
            i += 1;
            loop {
                match cs.get(i) {
                    None => return Err("unterminated string".into()),
                    Some('\\') => {
                        let n = *cs.get(i + 1).ok_or("dangling escape")?;
                        t.push(if n == 'n' { '\n' } else { n });
                        i += 2;
                    }
                    Some('"') => {
                        i += 1;
                        break;
                    }
                    Some(&ch) => {
                        t.push(ch);
                        i += 1;
                    }
                }
            }
            out.push(Tok::Str(t));
        } else if c == '<' {
            // An HTML string: balanced angle brackets; its markup must be well-formed XML.
            let mut depth = 0usize;
            let mut t = String::new();
            loop {
                match cs.get(i) {
                    None => return Err("unterminated HTML string".into()),
                    Some('<') => depth += 1,
                    Some('>') => depth -= 1,
                    _ => {}
                }
                t.push(cs[i]);
                i += 1;
                if depth == 0 {
                    break;
                }
            }
            let inner = &t[1..t.len() - 1];
            roxmltree::Document::parse(&format!("<html>{inner}</html>"))
                .map_err(|e| format!("HTML label is not well-formed: {e}"))?;
            out.push(Tok::Str(inner.to_string()));
        } else if c == '-' && cs.get(i + 1) == Some(&'-') {
            out.push(Tok::EdgeOp("--"));
            i += 2;
        } else if c == '-' && cs.get(i + 1) == Some(&'>') {
            out.push(Tok::EdgeOp("->"));
            i += 2;
        } else if "{}[]=,;".contains(c) {
            out.push(Tok::Punct(c));
            i += 1;
        } else if c.is_ascii_alphanumeric() || c == '_' || c == '.' || c == '-' {
            let mut t = String::new();
            while i < cs.len() && (cs[i].is_ascii_alphanumeric() || cs[i] == '_' || cs[i] == '.')
                || (i < cs.len() && cs[i] == '-' && t.is_empty())
            {
                t.push(cs[i]);
                i += 1;
            }
            out.push(Tok::Id(t));
        } else {
            return Err(format!("unexpected character {c:?}"));
        }
    }
    Ok(out)
}

struct P {
    t: Vec<Tok>,
    i: usize,
}

impl P {
    fn peek(&self) -> Option<&Tok> {
        self.t.get(self.i)
    }
    fn next(&mut self) -> Result<Tok, String> {
        let t = self.t.get(self.i).cloned().ok_or("unexpected end")?;
        self.i += 1;
        Ok(t)
    }
    fn id(&mut self) -> Result<String, String> {
        match self.next()? {
            Tok::Id(s) | Tok::Str(s) => Ok(s),
            t => Err(format!("expected an id, got {t:?}")),
        }
    }
    fn punct(&mut self, c: char) -> Result<(), String> {
        match self.next()? {
            Tok::Punct(d) if d == c => Ok(()),
            t => Err(format!("expected {c:?}, got {t:?}")),
        }
    }
    fn attrs(&mut self) -> Result<Attrs, String> {
        let mut a = Attrs::new();
        if self.peek() != Some(&Tok::Punct('[')) {
            return Ok(a);
        }
        self.next()?;
        loop {
            if self.peek() == Some(&Tok::Punct(']')) {
                self.next()?;
                return Ok(a);
            }
            let k = self.id()?;
            self.punct('=')?;
            let v = self.id()?;
            if a.insert(k.clone(), v).is_some() {
                return Err(format!("attribute {k} given twice"));
            }
            if matches!(self.peek(), Some(Tok::Punct(',')) | Some(Tok::Punct(';'))) {
                self.next()?;
            }
        }
    }
}

/// Parses the DOT subset we write, checking its structure: header, balanced braces, attribute
/// lists, `;`-terminated statements, edge operators matching the graph kind, and edges between
/// declared nodes only.
pub fn parse_dot(s: &str) -> Result<Dot, String> {
    let mut p = P { t: lex(s)?, i: 0 };
    let mut d = Dot::default();
    match p.id()?.as_str() {
        "graph" => d.directed = false,
        "digraph" => d.directed = true,
        other => return Err(format!("expected graph or digraph, got {other}")),
    }
    d.name = p.id()?;
    p.punct('{')?;
    loop {
        match p.peek().cloned() {
            None => return Err("missing closing brace".into()),
            Some(Tok::Punct('}')) => {
                p.next()?;
                break;
            }
            Some(Tok::Id(k)) if k == "graph" || k == "node" || k == "edge" => {
                p.next()?;
                let a = p.attrs()?;
                if k == "graph" {
                    d.graph_attrs.extend(a);
                }
            }
            Some(_) => {
                let a = p.id()?;
                if let Some(Tok::EdgeOp(op)) = p.peek().cloned() {
                    let want = if d.directed { "->" } else { "--" };
                    if op != want {
                        return Err(format!(
                            "edge operator {op} in a {}",
                            if d.directed { "digraph" } else { "graph" }
                        ));
                    }
                    let mut chain = vec![a];
                    while let Some(Tok::EdgeOp(_)) = p.peek() {
                        p.next()?;
                        chain.push(p.id()?);
                    }
                    let attrs = p.attrs()?;
                    for w in chain.windows(2) {
                        for n in w {
                            if !d.nodes.contains_key(n) {
                                return Err(format!("edge to undeclared node {n}"));
                            }
                        }
                        d.edges.push((w[0].clone(), w[1].clone(), attrs.clone()));
                    }
                } else if p.peek() == Some(&Tok::Punct('=')) {
                    p.next()?;
                    let v = p.id()?;
                    d.graph_attrs.insert(a, v);
                } else {
                    let attrs = p.attrs()?;
                    if d.nodes.insert(a.clone(), attrs).is_some() {
                        return Err(format!("node {a} declared twice"));
                    }
                }
            }
        }
        p.punct(';')?;
    }
    if p.i != p.t.len() {
        return Err("text after the closing brace".into());
    }
    Ok(d)
}

/// `x,y` of a node's `pos="x,y!"`.
pub fn pos(attrs: &Attrs) -> (f64, f64) {
    let p = attrs["pos"].trim_end_matches('!');
    let (x, y) = p.split_once(',').unwrap();
    (x.parse().unwrap(), y.parse().unwrap())
}

/// Runs Graphviz on the text if it is installed (`None` when it is not).
pub fn graphviz_accepts(text: &str) -> Option<Result<(), String>> {
    use std::io::Write;
    use std::process::{Command, Stdio};
    let mut child = match Command::new("dot")
        .arg("-Tsvg")
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
    {
        Ok(c) => c,
        Err(_) => return None,
    };
    child
        .stdin
        .take()
        .unwrap()
        .write_all(text.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    Some(if out.status.success() {
        Ok(())
    } else {
        Err(String::from_utf8_lossy(&out.stderr).into_owned())
    })
}

pub fn model(name: &str) -> fgdyn_model::Robot {
    fgdyn_model::Robot::from_urdf_file(format!(
        "{}/../../models/{name}",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap()
}
