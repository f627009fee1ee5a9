//! The shape of the code, checked: only the command line knows clap or prints, the
//! planner knows nothing of wasm or LLMs, the IR nothing of the parser, the sandbox
//! or the planner, and the lowering nothing of the sandbox or the planner.

use std::path::{Path, PathBuf};

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Files under `dir` (relative to the repository) whose code mentions one of `words`,
/// with the offending line; doc comments and `//` comments do not count.
fn offenders(dir: &str, words: &[&str], allowed: &dyn Fn(&Path) -> bool) -> Vec<String> {
    let mut files = Vec::new();
    rust_files(&root().join(dir), &mut files);
    let mut bad = Vec::new();
    for f in files {
        if allowed(&f) {
            continue;
        }
        let text = std::fs::read_to_string(&f).unwrap();
        for (i, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            if words.iter().any(|w| code.contains(w)) {
                bad.push(format!("{}:{}: {}", f.display(), i + 1, line.trim()));
            }
        }
    }
    bad
}

#[test]
fn only_the_cli_knows_clap() {
    let cli = root().join("src/cli");
    let main = root().join("src/main.rs");
    let bad = offenders("src", &["clap"], &|f| f.starts_with(&cli) || f == main);
    assert!(
        bad.is_empty(),
        "clap outside src/cli and main.rs:\n{}",
        bad.join("\n")
    );
    for lib in ["runtime/src", "planner/src", "ir/src", "lower/src"] {
        let bad = offenders(lib, &["clap"], &|_| false);
        assert!(bad.is_empty(), "clap in a library:\n{}", bad.join("\n"));
    }
}

#[test]
fn only_the_cli_prints() {
    let cli = root().join("src/cli");
    let main = root().join("src/main.rs");
    let words = ["println!", "print!(", "eprintln!", "eprint!("];
    for dir in ["src", "runtime/src", "planner/src", "ir/src", "lower/src"] {
        let bad = offenders(dir, &words, &|f| f.starts_with(&cli) || f == main);
        assert!(
            bad.is_empty(),
            "printing outside the CLI:\n{}",
            bad.join("\n")
        );
    }
}

#[test]
fn the_planner_knows_nothing_of_wasm_or_llms() {
    let words = ["stpr_runtime", "wasmtime", "reqwest", "rustpython"];
    let bad = offenders("planner/src", &words, &|_| false);
    assert!(bad.is_empty(), "{}", bad.join("\n"));
    let manifest = std::fs::read_to_string(root().join("planner/Cargo.toml")).unwrap();
    for w in words {
        assert!(
            !manifest.contains(&w.replace('_', "-")),
            "planner depends on {w}"
        );
    }
    let runtime = std::fs::read_to_string(root().join("runtime/Cargo.toml")).unwrap();
    assert!(
        !runtime.contains("stpr-planner"),
        "runtime depends on the planner"
    );
}

/// `crate`'s sources and manifest mention none of `words` (a crate name's `-` form in
/// the manifest).
fn knows_nothing_of(crate_dir: &str, words: &[&str]) {
    let bad = offenders(&format!("{crate_dir}/src"), words, &|_| false);
    assert!(bad.is_empty(), "{}", bad.join("\n"));
    let manifest = std::fs::read_to_string(root().join(crate_dir).join("Cargo.toml")).unwrap();
    for w in words {
        assert!(
            !manifest.contains(&w.replace('_', "-")),
            "{crate_dir} depends on {w}"
        );
    }
}

#[test]
fn the_ir_knows_nothing_of_the_parser_the_sandbox_or_the_planner() {
    // The IR is what the host receives untrusted: it must not need what made it.
    knows_nothing_of(
        "ir",
        &[
            "ruff_",
            "rustpython",
            "wasmtime",
            "reqwest",
            "stpr_runtime",
            "stpr_planner",
            "stpr_lower",
        ],
    );
}

#[test]
fn the_lowering_knows_nothing_of_the_sandbox_or_the_planner() {
    // It runs inside the interval guest; only the IR joins it to the host.
    knows_nothing_of(
        "lower",
        &["wasmtime", "reqwest", "stpr_runtime", "stpr_planner"],
    );
}
