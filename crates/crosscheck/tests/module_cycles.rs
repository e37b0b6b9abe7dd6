//! No import cycle between the top-level modules of any crate (ARCHITECTURE.md, invariants).
//!
//! For every crate of `crates/`, a top-level module is `src/<m>.rs` (with `src/<m>/`) or
//! `src/<m>/mod.rs`, declared in the crate root (`lib.rs` / `main.rs`); `#[cfg(test)]` modules
//! and inline `#[cfg(test)] mod … { }` blocks are left out (tests may use any module). Module
//! `a` depends on `b` when a code line of `a` (comments and string literals skipped) names
//! `crate::b`, `super::b` reaching the root, or `crate::X` where the root re-exports `X` from
//! `b` (`pub use b::X`). The crate root itself is no module: it declares them all. Any cycle
//! in that graph fails the test, named module by module with the line of each import.
//! `the_checker_finds_a_cycle` runs the same check on a made-up crate with one, so this test
//! can fail. `the_crate_imports_are_those_of_architecture_md` holds ARCHITECTURE.md's table of
//! what each crate imports to the `Cargo.toml`s.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Source text with comments, string and character literals blanked out (newlines kept, so
/// line numbers stay right).
fn code_only(text: &str) -> String {
    let c: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let blank = |out: &mut String, ch: char| out.push(if ch == '\n' { '\n' } else { ' ' });
    let mut i = 0;
    while i < c.len() {
        if c[i] == '/' && c.get(i + 1).copied() == Some('/') {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if c[i] == '/' && c.get(i + 1).copied() == Some('*') {
            let mut depth = 0;
            loop {
                if i >= c.len() {
                    break;
                }
                if c[i] == '/' && c.get(i + 1).copied() == Some('*') {
                    depth += 1;
                    i += 2;
                } else if c[i] == '*' && c.get(i + 1).copied() == Some('/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    blank(&mut out, c[i]);
                    i += 1;
                }
            }
        } else if c[i] == 'r'
            && matches!(c.get(i + 1).copied(), Some('#') | Some('"'))
            && is_raw_start(&c, i)
        {
            let hashes = c[i + 1..].iter().take_while(|&&h| h == '#').count();
            i += 2 + hashes;
            while i < c.len() {
                if c[i] == '"'
                    && c[i + 1..]
                        .iter()
                        .take(hashes)
                        .filter(|&&h| h == '#')
                        .count()
                        == hashes
                {
                    i += 1 + hashes;
                    break;
                }
                blank(&mut out, c[i]);
                i += 1;
            }
        } else if c[i] == '"' {
            i += 1;
            while i < c.len() && c[i] != '"' {
                if c[i] == '\\' {
                    i += 1;
                }
                if let Some(&ch) = c.get(i) {
                    blank(&mut out, ch);
                }
                i += 1;
            }
            i += 1;
        } else if c[i] == '\''
            && (c.get(i + 2).copied() == Some('\'') || (c.get(i + 1).copied() == Some('\\')))
        {
            // A character literal ('x', '\n', '\u{..}'); a lifetime has no closing quote.
            i += 1;
            while i < c.len() && c[i] != '\'' {
                i += if c[i] == '\\' { 2 } else { 1 };
            }
            i += 1;
        } else {
            out.push(c[i]);
            i += 1;
        }
    }
    out
}

/// `r"` or `r#…#"` starting a raw string (not the end of an identifier such as `for`).
fn is_raw_start(c: &[char], i: usize) -> bool {
    let ident_before = ident_char(i.checked_sub(1).map(|k| c[k]));
    let after_hashes = c[i + 1..].iter().find(|&&h| h != '#');
    !ident_before && after_hashes == Some(&'"')
}

/// `code` with the braced body of every `#[cfg(test)] mod name { … }` blanked out.
fn without_test_blocks(code: &str) -> String {
    let mut out: Vec<char> = code.chars().collect();
    let mut from = 0;
    while let Some(k) = code[from..].find("#[cfg(test)]") {
        let at = from + k;
        from = at + 1;
        let after = code[at + "#[cfg(test)]".len()..].trim_start();
        let Some(body) = after.strip_prefix("mod ").map(|m| m.trim_start()) else {
            continue;
        };
        let Some(open) = body
            .find(['{', ';'])
            .filter(|&o| body.as_bytes()[o] == b'{')
        else {
            continue;
        };
        let start = code.len() - body.len() + open;
        let (mut depth, mut end) = (0, start);
        for (j, ch) in code[start..].char_indices() {
            depth += match ch {
                '{' => 1,
                '}' => -1,
                _ => 0,
            };
            if depth == 0 {
                end = start + j;
                break;
            }
        }
        let (a, b) = (code[..start].chars().count(), code[..=end].chars().count());
        for ch in &mut out[a..b] {
            if *ch != '\n' {
                *ch = ' ';
            }
        }
    }
    out.into_iter().collect()
}

/// The leaves of a use tree such as `a::{b::C, d as e, self}` as (first segment, name it
/// binds), the part after `crate::`.
fn use_leaves(tree: &str) -> Vec<(String, String)> {
    fn walk(tree: &str, first: Option<&str>, out: &mut Vec<(String, String)>) {
        let tree = tree.trim();
        if let Some(open) = tree.find('{') {
            let prefix = tree[..open].trim_end_matches("::").trim();
            let inner = &tree[open + 1..tree.rfind('}').unwrap_or(tree.len())];
            let head = first.or_else(|| prefix.split("::").next().filter(|s| !s.is_empty()));
            let (mut depth, mut last) = (0, 0);
            for (j, ch) in inner.char_indices() {
                match ch {
                    '{' => depth += 1,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        walk(&inner[last..j], head, out);
                        last = j + 1;
                    }
                    _ => {}
                }
            }
            walk(&inner[last..], head, out);
        } else if !tree.is_empty() {
            let name = tree.rsplit(" as ").next().unwrap_or(tree).trim();
            let name = name.rsplit("::").next().unwrap_or(name).to_string();
            let head = first.unwrap_or_else(|| tree.split("::").next().unwrap_or(tree));
            out.push((head.trim().to_string(), name));
        }
    }
    let mut out = Vec::new();
    walk(tree, None, &mut out);
    out
}

/// Whether `c` can stand in an identifier.
fn ident_char(c: Option<char>) -> bool {
    c.is_some_and(|c| c.is_alphanumeric() || c == '_')
}

/// The identifier at the start of `s`.
fn ident(s: &str) -> &str {
    let end = s
        .find(|c: char| !(c.is_alphanumeric() || c == '_'))
        .unwrap_or(s.len());
    &s[..end]
}

/// The path or use tree that starts at `s` (up to the end of a braced group, or of the path).
fn path_at(s: &str) -> &str {
    if s.starts_with('{') {
        let mut depth = 0;
        for (j, ch) in s.char_indices() {
            depth += match ch {
                '{' => 1,
                '}' => -1,
                _ => 0,
            };
            if depth == 0 {
                return &s[..=j];
            }
        }
        return s;
    }
    ident(s)
}

/// One crate: its top-level (non-test) modules, each with its files.
struct Crate {
    name: String,
    modules: BTreeMap<String, Vec<PathBuf>>,
    /// Names the root binds (`pub use m::X`) to the module they come from.
    reexports: BTreeMap<String, String>,
}

/// Every `.rs` file below `dir`.
fn rs_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for path in entries.map(|e| e.expect("readable directory").path()) {
        match path.is_dir() {
            true => rs_files(&path, out),
            false if path.extension().is_some_and(|x| x == "rs") => out.push(path),
            false => {}
        }
    }
}

fn read_crate(dir: &Path) -> Option<Crate> {
    let src = dir.join("src");
    let root = ["lib.rs", "main.rs"]
        .iter()
        .map(|f| src.join(f))
        .find(|p| p.exists())?;
    let code = code_only(&std::fs::read_to_string(&root).expect("readable crate root"));
    let mut modules = BTreeMap::new();
    let mut test_only = false;
    for line in code.lines().map(str::trim) {
        let decl = line
            .strip_prefix("pub ")
            .or(line.strip_prefix("pub(crate) "))
            .unwrap_or(line);
        if let Some(m) = decl.strip_prefix("mod ").filter(|m| m.ends_with(';')) {
            let m = ident(m.trim()).to_string();
            if !test_only {
                let mut files = Vec::new();
                let single = src.join(format!("{m}.rs"));
                if single.exists() {
                    files.push(single);
                }
                rs_files(&src.join(&m), &mut files);
                assert!(
                    !files.is_empty(),
                    "{}: no file of module {m}",
                    root.display()
                );
                modules.insert(m, files);
            }
        }
        if !line.is_empty() {
            test_only = line == "#[cfg(test)]";
        }
    }
    let mut reexports: BTreeMap<String, String> = BTreeMap::new();
    // Twice, so that `pub use m::inner; pub use inner::X` (in any order) maps X to m.
    for statement in code.split(';').chain(code.split(';')) {
        // The last `use` of the statement (attributes or an item may stand before it).
        let Some(k) = statement
            .match_indices("use ")
            .map(|(k, _)| k)
            .filter(|&k| k == 0 || !ident_char(statement[..k].chars().next_back()))
            .last()
        else {
            continue;
        };
        let tree = statement[k + 4..].trim();
        let tree = tree
            .strip_prefix("crate::")
            .or(tree.strip_prefix("self::"))
            .unwrap_or(tree);
        for (first, name) in use_leaves(tree) {
            let module = match modules.contains_key(&first) {
                true => Some(first),
                false => reexports.get(&first).cloned(),
            };
            if let Some(module) = module.filter(|_| name != "*" && name != "self") {
                reexports.insert(name, module);
            }
        }
    }
    let name = dir.file_name()?.to_string_lossy().into_owned();
    Some(Crate {
        name,
        modules,
        reexports,
    })
}

/// One import: `from` names `to` at `file:line`.
struct Edge {
    to: String,
    at: String,
}

/// The module-level imports of every module of `krate`.
fn edges(krate: &Crate, src: &Path) -> BTreeMap<String, Vec<Edge>> {
    let mut out: BTreeMap<String, Vec<Edge>> = BTreeMap::new();
    for (module, files) in &krate.modules {
        for file in files {
            let text = std::fs::read_to_string(file).expect("readable source");
            let code = without_test_blocks(&code_only(&text));
            // How deep the file is below the root: src/m.rs and src/m/mod.rs are 1.
            let rel = file.strip_prefix(src).expect("file below src");
            let mut depth = rel.components().count();
            if rel.file_name().is_some_and(|f| f == "mod.rs") {
                depth -= 1;
            }
            for (line_no, line) in code.lines().enumerate() {
                let mut targets = Vec::new();
                for (i, _) in line.match_indices("crate::") {
                    let before = line[..i].chars().next_back();
                    if before == Some('$') || ident_char(before) {
                        continue;
                    }
                    targets.push(path_at(&line[i + "crate::".len()..]));
                }
                let ups = "super::".repeat(depth);
                for (i, _) in line.match_indices(&ups) {
                    let rest = &line[i + ups.len()..];
                    let before = &line[..i];
                    if !rest.starts_with("super::") && !before.ends_with("::") {
                        targets.push(path_at(rest));
                    }
                }
                for tree in targets {
                    for (first, name) in use_leaves(tree) {
                        let to = match krate.modules.contains_key(&first) {
                            true => first,
                            false => {
                                match krate.reexports.get(&name).or(krate.reexports.get(&first)) {
                                    Some(m) => m.clone(),
                                    None => continue,
                                }
                            }
                        };
                        if &to != module {
                            let at = format!("{}:{}", file.display(), line_no + 1);
                            out.entry(module.clone()).or_default().push(Edge { to, at });
                        }
                    }
                }
            }
        }
    }
    out
}

/// The cycles of the module graph, one per strongly connected component of more than one
/// module, each written `a -> b (file:line) -> … -> a (file:line)`.
fn cycles(krate: &Crate, graph: &BTreeMap<String, Vec<Edge>>) -> Vec<String> {
    let next = |m: &str| -> BTreeSet<&str> {
        graph
            .get(m)
            .into_iter()
            .flatten()
            .map(|e| e.to.as_str())
            .collect()
    };
    let reach = |from: &str| -> BTreeSet<String> {
        let mut seen = BTreeSet::new();
        let mut stack = vec![from.to_string()];
        while let Some(m) = stack.pop() {
            for n in next(&m) {
                if seen.insert(n.to_string()) {
                    stack.push(n.to_string());
                }
            }
        }
        seen
    };
    let reaches: BTreeMap<&str, BTreeSet<String>> = krate
        .modules
        .keys()
        .map(|m| (m.as_str(), reach(m)))
        .collect();
    let mut reported = BTreeSet::new();
    let mut out = Vec::new();
    for m in krate.modules.keys() {
        if !reaches[m.as_str()].contains(m) || reported.contains(m) {
            continue;
        }
        // The shortest cycle through m, by breadth-first search back to m.
        let mut parent: BTreeMap<String, (String, String)> = BTreeMap::new();
        let mut queue = std::collections::VecDeque::from([m.clone()]);
        'bfs: while let Some(a) = queue.pop_front() {
            for e in graph.get(&a).into_iter().flatten() {
                if e.to == *m {
                    parent.insert(m.clone(), (a.clone(), e.at.clone()));
                    break 'bfs;
                }
                if !parent.contains_key(&e.to) {
                    parent.insert(e.to.clone(), (a.clone(), e.at.clone()));
                    queue.push_back(e.to.clone());
                }
            }
        }
        let mut steps = Vec::new();
        let mut at = m.clone();
        loop {
            let (from, line) = parent[&at].clone();
            steps.push(format!("{at} ({line})"));
            at = from;
            if at == *m {
                break;
            }
        }
        steps.reverse();
        let cycle = format!("{}: {m} -> {}", krate.name, steps.join(" -> "));
        let component: Vec<&String> = krate
            .modules
            .keys()
            .filter(|n| reaches[m.as_str()].contains(*n) && reaches[n.as_str()].contains(m))
            .collect();
        reported.extend(component.into_iter().cloned());
        out.push(cycle);
    }
    out
}

/// The cycles of every crate below `crates`.
fn cycles_below(crates: &Path) -> Vec<String> {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(crates)
        .expect("readable crates/")
        .map(|e| e.expect("readable entry").path())
        .collect();
    dirs.sort();
    let mut out = Vec::new();
    for dir in dirs {
        if let Some(krate) = read_crate(&dir) {
            out.extend(cycles(&krate, &edges(&krate, &dir.join("src"))));
        }
    }
    out
}

#[test]
fn no_crate_has_an_import_cycle_between_its_modules() {
    let crates = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let found = cycles_below(&crates);
    assert!(
        found.is_empty(),
        "import cycles between modules:\n{}",
        found.join("\n")
    );
}

#[test]
fn the_checker_finds_a_cycle() {
    let dir = std::env::temp_dir().join(format!("fgdyn-module-cycles-{}", std::process::id()));
    let write = |path: &str, text: &str| {
        let path = dir.join(path);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, text).unwrap();
    };
    write(
        "k/src/lib.rs",
        "mod a;\nmod b;\nmod c;\n#[cfg(test)]\nmod t;\npub use c::Thing;\n",
    );
    // a -> b through a grouped import; b -> c through a name the root re-exports; c -> a
    // through `super::`, from a file inside c/. Comments, strings and test blocks do not count.
    write(
        "k/src/a.rs",
        "use crate::{b::f, Other};\n// crate::c\nconst S: &str = \"crate::c\";\n",
    );
    write("k/src/b.rs", "fn g() -> crate::Thing { todo!() }\n");
    write(
        "k/src/c.rs",
        "mod inner;\npub struct Thing;\n#[cfg(test)]\nmod tests {\n    use crate::b;\n}\n",
    );
    write("k/src/c/inner.rs", "use super::super::a::x;\n");
    write("k/src/t.rs", "use crate::a;\n");
    write("clean/src/main.rs", "mod a;\nmod b;\n");
    write("clean/src/a.rs", "use crate::b::f;\n");
    write("clean/src/b.rs", "/* use crate::a; */ fn f() {}\n");
    let found = cycles_below(&dir);
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(found.len(), 1, "{found:?}");
    let cycle = &found[0];
    assert!(cycle.starts_with("k: a -> b ("), "{cycle}");
    assert!(
        cycle.contains("-> c (") && cycle.ends_with("inner.rs:1)"),
        "{cycle}"
    );
}

/// The fgdyn crates (folder names) of a `Cargo.toml` section (`[dependencies]`, ...).
fn fgdyn_deps(toml: &str, section: &str) -> BTreeSet<String> {
    let mut inside = false;
    let mut out = BTreeSet::new();
    for line in toml.lines().map(str::trim) {
        if line.starts_with('[') {
            inside = line == section;
        } else if inside {
            if let Some(rest) = line.strip_prefix("fgdyn-") {
                out.insert(ident(rest).to_string());
            }
        }
    }
    out
}

/// The backquoted names of `text`.
fn quoted(text: &str) -> BTreeSet<String> {
    text.split('`')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .collect()
}

#[test]
fn the_crate_imports_are_those_of_architecture_md() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let doc = std::fs::read_to_string(root.join("ARCHITECTURE.md")).expect("ARCHITECTURE.md");
    let table = doc
        .split("What each crate imports")
        .nth(1)
        .expect("ARCHITECTURE.md has the table of what each crate imports");
    let mut rows = 0;
    for line in table
        .lines()
        .skip_while(|l| !l.starts_with("| crate"))
        .skip(2)
    {
        let Some(cells) = line.strip_prefix('|') else {
            break;
        };
        let cells: Vec<&str> = cells.split('|').map(str::trim).collect();
        let name = cells[0].trim_matches('`');
        let (deps, build) = match cells[1].split_once("(build:") {
            Some((deps, build)) => (quoted(deps), quoted(build)),
            None => (
                quoted(cells[1].split('(').next().unwrap_or("")),
                BTreeSet::new(),
            ),
        };
        let toml = std::fs::read_to_string(root.join("crates").join(name).join("Cargo.toml"))
            .unwrap_or_else(|e| panic!("ARCHITECTURE.md names crate {name}: {e}"));
        assert_eq!(
            deps,
            fgdyn_deps(&toml, "[dependencies]"),
            "{name}: [dependencies]"
        );
        assert_eq!(
            build,
            fgdyn_deps(&toml, "[build-dependencies]"),
            "{name}: [build-dependencies]"
        );
        rows += 1;
    }
    let crates = std::fs::read_dir(root.join("crates")).unwrap();
    let with_toml = crates.filter(|e| e.as_ref().unwrap().path().join("Cargo.toml").exists());
    assert_eq!(
        rows,
        with_toml.count(),
        "ARCHITECTURE.md's table has a row per crate"
    );
}
