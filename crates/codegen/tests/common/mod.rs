//! What the compiled-code tests share: deterministic states, compiling the test mains, running
//! a program on an input file.

#![allow(dead_code)]

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Deterministic states in [−1, 1].
pub fn state(n: usize, seed: &mut u64) -> Vec<f64> {
    (0..n)
        .map(|_| {
            *seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        })
        .collect()
}

/// Numbers separated by spaces, in a form both test mains read back exactly.
pub fn fmt(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:?}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Runs `bin` with `input` on its standard input, from a file (a pipe written before its
/// output is read deadlocks past the pipe's buffer), and returns its standard output.
pub fn run(bin: &Path, input: &str) -> String {
    let file = bin.with_extension("input.txt");
    std::fs::write(&file, input).unwrap();
    let out = Command::new(bin)
        .stdin(std::fs::File::open(&file).unwrap())
        .output()
        .unwrap_or_else(|e| panic!("{}: {e}", bin.display()));
    assert!(out.status.success(), "{} failed", bin.display());
    String::from_utf8(out.stdout).unwrap()
}

/// Compiles `dir/main.c` (the system C compiler, `$CC`, as C99) and `dir/main.rs` (rustc) at
/// full optimisation for this CPU: the paths of the two binaries.
pub fn compile_mains(dir: &Path) -> (PathBuf, PathBuf) {
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let (c_bin, rs_bin) = (dir.join("gen_c"), dir.join("gen_rs"));
    compile(
        Command::new(&cc)
            .current_dir(dir)
            .args(["-std=c99", "-O3", "-march=native", "-o"])
            .arg(&c_bin)
            .arg(dir.join("main.c"))
            .arg("-lm"),
        "the C compiler",
    );
    compile(
        Command::new("rustc")
            .current_dir(dir)
            .args([
                "--edition",
                "2021",
                "-C",
                "opt-level=3",
                "-C",
                "target-cpu=native",
                "-o",
            ])
            .arg(&rs_bin)
            .arg(dir.join("main.rs")),
        "rustc",
    );
    (c_bin, rs_bin)
}

fn compile(cmd: &mut Command, what: &str) {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot run: {e}"));
    assert!(
        out.status.success(),
        "{what} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// One generated solver with a second output array (`contacts`, `loops`): its lengths
/// `[nq, nv, nx]`, the entries of `known` beyond `nv` (given loop θ̈) and sources.
pub struct Solver<'a> {
    pub lens: [usize; 3],
    pub extra_known: usize,
    pub c: &'a str,
    pub rust: &'a str,
}

/// Writes the solvers and one main per language into `dir` and compiles them: each main reads
/// lines `k q… qd… known…` and prints `rc solved… extra…` (rc 0 on success) for solver `k`.
pub fn build_mains(dir: &Path, solvers: &[Solver]) -> (PathBuf, PathBuf) {
    let mut main_c = String::from("#include <stdio.h>\n#include <math.h>\n");
    let mut main_rs = String::new();
    let (mut c_calls, mut rs_calls) = (String::new(), String::new());
    for (k, s) in solvers.iter().enumerate() {
        let [nq, nv, nx] = s.lens;
        let ek = s.extra_known;
        std::fs::write(dir.join(format!("m{k}.c")), s.c).unwrap();
        std::fs::write(dir.join(format!("m{k}.rs")), s.rust).unwrap();
        let _ = writeln!(
            main_c,
            "#define fgdyn_solve solve_m{k}\n#include \"m{k}.c\"\n#undef fgdyn_solve\n#undef FGDYN_NV\n#undef FGDYN_NQ\n#undef FGDYN_NC\n#undef FGDYN_NL\n#undef FGDYN_NK"
        );
        let _ = writeln!(main_rs, "mod m{k} {{ include!(\"m{k}.rs\"); }}");
        let (c_extra, rs_decl, rs_extra) = match nx {
            0 => ("", String::new(), ""),
            _ => (
                ", out + n",
                format!("let mut c = [0.0; {nx}]; "),
                ", &mut c",
            ),
        };
        let _ = writeln!(
            c_calls,
            "    if (k == {k}) {{ m = {nq}; n = {nv}; c = {nx}; if (read(v, m + 2 * n + {ek})) return 3; rc = solve_m{k}(v, v + m, v + m + n, out{c_extra}); }}"
        );
        let rs_out = match nx {
            0 => "s.to_vec()",
            _ => "s.iter().chain(c.iter()).copied().collect::<Vec<f64>>()",
        };
        let _ = writeln!(
            rs_calls,
            "            {k} => {{ let mut s = [0.0; {nv}]; {rs_decl}let rc = m{k}::solve(v[..{nq}].try_into().unwrap(), v[{nq}..{nq} + {nv}].try_into().unwrap(), v[{nq} + {nv}..].try_into().unwrap(), &mut s{rs_extra}).is_ok(); (rc, {rs_out}) }}"
        );
    }
    let _ = write!(
        main_c,
        "static int read(double *v, int len) {{\n  for (int i = 0; i < len; ++i) if (scanf(\"%lf\", &v[i]) != 1) return 1;\n  return 0;\n}}\n\
         int main(void) {{\n  static double v[1024], out[1024];\n  int k;\n  while (scanf(\"%d\", &k) == 1) {{\n    int m = 0, n = 0, c = 0, rc = 9;\n{c_calls}    \
         printf(\"%d\", rc);\n    for (int i = 0; i < n + c; ++i) printf(\" %.17g\", out[i]);\n    printf(\"\\n\");\n  }}\n  return 0;\n}}\n"
    );
    let _ = write!(
        main_rs,
        "fn main() {{\n    use std::io::BufRead;\n    for line in std::io::stdin().lock().lines() {{\n        \
         let line = line.unwrap();\n        let mut it = line.split_whitespace();\n        \
         let k: usize = it.next().unwrap().parse().unwrap();\n        \
         let v: Vec<f64> = it.map(|x| x.parse().unwrap()).collect();\n        \
         let (ok, out) = match k {{\n{rs_calls}            _ => panic!(\"module\"),\n        }};\n        \
         let mut s = String::from(if ok {{ \"0\" }} else {{ \"1\" }});\n        \
         for x in out {{ s.push_str(&format!(\" {{:?}}\", x)); }}\n        println!(\"{{s}}\");\n    }}\n}}\n"
    );
    std::fs::write(dir.join("main.c"), &main_c).unwrap();
    std::fs::write(dir.join("main.rs"), &main_rs).unwrap();
    compile_mains(dir)
}
