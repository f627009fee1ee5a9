//! stpr: plan robot paths that obey plain-language "don't do that" constraints.
//!
//! The library behind the `stpr` command. An LLM turns each instruction into a Python
//! predicate (`generate`), the predicates run in the wasm sandbox of `stpr-runtime`,
//! and the planners of `stpr-planner` avoid what they forbid (`pipeline`). Every run
//! ends in one [`outcome::PlanOutcome`], the single source of the JSON status, the
//! printed line, the eval tables and the exit code.
//!
//! Nothing here parses command lines or prints: the binary's `cli` module does both.
//! Errors caused by what the caller gave (a bad scenario file, an unreadable path) are
//! [`InputError`]s, so a front end can tell them from failures of the subject.

pub mod audit;
pub mod defaults;
pub mod eval;
pub mod export;
pub mod fuzz;
pub mod generate;
pub mod llm;
pub mod node;
pub mod outcome;
pub mod pipeline;
pub mod points;
pub mod prompts;
pub mod scenario;

/// An error in what the caller gave (a file, a field, a value), as opposed to a
/// failing subject (a predicate rejected, no path). The CLI exits 2 on these.
#[derive(Debug)]
pub struct InputError(pub String);

impl std::fmt::Display for InputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for InputError {}

/// Reads a predicate file; an unreadable one is an [`InputError`] naming it.
pub fn read_source(path: &std::path::Path) -> anyhow::Result<String> {
    std::fs::read_to_string(path).map_err(|e| {
        InputError(format!(
            "cannot read predicate file {}: {e}",
            path.display()
        ))
        .into()
    })
}

/// Where live LLM replies are cached.
pub fn llm_cache_dir() -> Option<std::path::PathBuf> {
    stpr_runtime::default_cache_dir().map(|d| d.join("replies"))
}

/// The repository's own files (scenarios, examples, prompts), found from the build.
pub fn repo_path(rel: &str) -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel)
}
