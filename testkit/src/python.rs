//! CPython as the oracle: whether python3 (and numpy) is installed, and
//! tests/run_python.py run on a predicate file and points, giving its verdict codes
//! (0 allowed, 1 forbidden, 2 raised, 3 not a real bool).

use std::path::Path;
use std::process::Command;

/// tests/run_python.py at the repository root.
pub const RUN_PYTHON: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../tests/run_python.py");

/// Does `python3 ARGS` run and succeed?
pub fn runs(args: &[&str]) -> bool {
    Command::new("python3")
        .args(args)
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

/// Is python3 installed?
pub fn available() -> bool {
    runs(&["--version"])
}

/// Does python3 import numpy?
pub fn has_numpy() -> bool {
    runs(&["-c", "import numpy"])
}

/// What run_python.py answered.
pub struct Answers {
    /// One verdict code per point.
    pub codes: Vec<u8>,
    /// Its standard output (the bounding box on the last line).
    pub stdout: String,
}

/// Runs tests/run_python.py on `predicate` (a .py file) at `pts`, which it writes to
/// `points_file`; the codes are read back from `verdicts_file`. Panics, naming `name`,
/// when python3 cannot run or fails.
pub fn run_on_points(
    name: &str,
    predicate: &Path,
    pts: &[[f64; 3]],
    points_file: &Path,
    verdicts_file: &Path,
) -> Answers {
    std::fs::write(points_file, crate::points::to_le_bytes(pts)).unwrap();
    let run = Command::new("python3")
        .arg(RUN_PYTHON)
        .arg(predicate)
        .arg(points_file)
        .arg(verdicts_file)
        .output()
        .expect("python3 runs");
    assert!(
        run.status.success(),
        "{name}: python3 failed: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    Answers {
        codes: std::fs::read(verdicts_file).unwrap(),
        stdout: String::from_utf8_lossy(&run.stdout).into_owned(),
    }
}
