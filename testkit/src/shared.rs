//! Paths: the repository's root, and the material in ../shared/data beside it (the
//! Gazebo worlds and the MovingAI benchmarks), which panic with what is missing.

use std::path::{Path, PathBuf};

/// The repository's root (this crate's parent).
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("testkit/ is inside the repository")
        .to_path_buf()
}

/// ../shared/data, the repository's sibling.
pub fn data() -> PathBuf {
    let d = repo().join("../shared/data");
    assert!(
        d.is_dir(),
        "the shared data folder {} is missing: these tests need ../shared/data (worlds/, movingai/) beside the repository",
        d.display()
    );
    d
}

/// `rel` inside ../shared/data, which must exist.
pub fn path(rel: &str) -> PathBuf {
    let p = data().join(rel);
    assert!(
        p.exists(),
        "{} is missing from the shared data folder",
        p.display()
    );
    p
}

/// `rel` inside ../shared/data/worlds.
pub fn world(rel: &str) -> PathBuf {
    path(&format!("worlds/{rel}"))
}

/// `rel` inside ../shared/data/movingai.
pub fn movingai(rel: &str) -> PathBuf {
    path(&format!("movingai/{rel}"))
}
