//! Shared by the lowering's unit-test binaries: lower a source and run its IR.
#![allow(dead_code, unused_imports)]

pub use stpr_ir::{ErrKind, EvalVerdict as V};

/// The reference evaluator's verdict at one point (the source must compile).
pub fn run(src: &str, x: f64, y: f64, z: f64) -> V {
    let m = stpr_lower::lower_source(src, "", &stpr_lower::Options::default())
        .unwrap_or_else(|e| panic!("{e}\n{src}"));
    stpr_ir::eval_predicate(&m, x, y, z)
}

/// Why the source does not compile (it must not).
pub fn refused(src: &str) -> String {
    match stpr_lower::lower_source(src, "", &stpr_lower::Options::default()) {
        Ok(_) => panic!("compiled:\n{src}"),
        Err(e) => e.reason,
    }
}

// Python's verdict codes: True is Forbidden, False is Allowed.
pub const T: V = V::Forbidden;
pub const F: V = V::Allowed;

/// A predicate with `body` (indented lines) after `import math`.
pub fn pred(body: &str) -> String {
    format!("import math\ndef is_in_constraints_a(x, y, z):\n{body}")
}

/// xorshift64: the same points on every run, no dependency.
pub struct Rng(pub u64);
impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Edge values every point-by-point comparison includes (in all combinations).
pub const EDGES: [f64; 12] = [
    0.0,
    -0.0,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::NAN,
    1e308,
    -1e308,
    5e-324,
    1.0,
    -1.0,
    0.5,
    2.0,
];

/// The corpus directory (tests/corpus at the repository root).
pub fn corpus_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/corpus")
}

/// Its `.py` files, sorted.
pub fn corpus_files() -> Vec<std::path::PathBuf> {
    let mut files: Vec<_> = std::fs::read_dir(corpus_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "py"))
        .collect();
    files.sort();
    files
}
