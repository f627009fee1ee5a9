//! Helpers shared by the end-to-end tests: run the binary, find the repository's files.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs `stpr` with a cache of the test build's own, shared by every test binary.
pub fn stpr(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stpr"))
        .args(args)
        .env(
            "STPR_CACHE_DIR",
            Path::new(env!("CARGO_TARGET_TMPDIR")).join("stpr-cache"),
        )
        .output()
        .expect("stpr runs")
}

pub fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn repo(rel: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join(rel)
        .display()
        .to_string()
}

pub fn scen(name: &str) -> String {
    repo(&format!("scenarios/{name}"))
}

pub fn example(name: &str) -> String {
    repo(&format!("examples/predicates/{name}"))
}

/// Material in ../shared/data (the repository's sibling).
pub fn shared(rel: &str) -> String {
    stpr_testkit::shared::path(rel).display().to_string()
}

/// A copy of the stock prompt templates in `dir`, to edit in a test.
pub fn copy_prompts(dir: &Path) {
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("prompts");
    for f in [
        "system.txt",
        "environment.txt",
        "constraint.txt",
        "signature.txt",
        "repair.txt",
    ] {
        std::fs::copy(src.join(f), dir.join(f)).unwrap();
    }
}
