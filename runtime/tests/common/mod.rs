//! Shared by the runtime's test binaries.
#![allow(dead_code)] // each test binary uses its own part

/// The verdict codes of tests/run_python.py (0 allowed, 1 forbidden, 2 raised, 3 not a
/// real bool), and 9 for a limit, which CPython never reports.
pub fn verdict_code(v: &stpr_runtime::Verdict) -> u8 {
    use stpr_runtime::{PointError, Verdict};
    match v {
        Verdict::Allowed => 0,
        Verdict::Forbidden => 1,
        Verdict::Error(PointError::Raised) => 2,
        Verdict::Error(PointError::NotBool) => 3,
        Verdict::Error(_) => 9,
    }
}

/// A sandbox with these limits and default tier, caching its artifacts in the test
/// target's own directory.
pub fn test_sandbox(
    limits: stpr_runtime::Limits,
    tier: stpr_runtime::Tier,
) -> stpr_runtime::Sandbox {
    stpr_runtime::Sandbox::with_options(stpr_runtime::SandboxOptions {
        limits,
        cache_dir: Some(std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("stpr-cache")),
        tier,
    })
    .unwrap()
}
