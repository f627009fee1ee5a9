//! The predicate corpus, tests/corpus/*.py at the repository root.

use std::path::PathBuf;

/// tests/corpus.
pub fn dir() -> PathBuf {
    crate::shared::repo().join("tests/corpus")
}

/// Its `.py` files, sorted.
pub fn files() -> Vec<PathBuf> {
    let mut files: Vec<_> = std::fs::read_dir(dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "py"))
        .collect();
    files.sort();
    files
}
