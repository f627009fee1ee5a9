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
