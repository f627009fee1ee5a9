//! Resource limits for one predicate: every number a hostile predicate could abuse.

use std::time::Duration;

use serde::{Deserialize, Serialize};

/// Limits applied to one predicate. Defaults are sized for the paper's predicates
/// (about 25,000 fuel per point) with two orders of magnitude of headroom.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Limits {
    /// Fuel one point may burn (about 12 fuel per ns on the reference machine).
    pub fuel_per_point: u64,
    /// Fuel one `evaluate` call may burn over all of its points.
    pub fuel_per_batch: u64,
    /// Fuel for compiling and running the predicate's module body.
    pub fuel_load: u64,
    /// Linear memory the guest may grow to, in bytes.
    pub memory_bytes: u64,
    /// Wall-clock budget of one call into the guest (a load, or one batch, including
    /// the reloads a batch makes after traps).
    pub deadline: Duration,
    /// Wall-clock budget of one predicate over its whole life: its load and every
    /// `evaluate` call together. Once spent, calls return at once with `Deadline`.
    pub predicate_time: Duration,
    /// Native stack the compiled wasm may use, in bytes.
    pub max_wasm_stack: usize,
    /// Bytes of stdout plus stderr kept per instance; the rest is counted and dropped.
    pub output_bytes: usize,
    /// Traps one `evaluate` call survives (each costs a fresh instance) before the rest
    /// of the batch is given up: a predicate that traps on every point is broken, and
    /// re-instantiating it for each of 100,000 points would only burn time.
    pub max_traps_per_batch: u32,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            fuel_per_point: 10_000_000,
            fuel_per_batch: 20_000_000_000,
            fuel_load: 2_000_000_000,
            memory_bytes: 256 << 20,
            deadline: Duration::from_secs(10),
            predicate_time: Duration::from_secs(60),
            max_wasm_stack: 2 << 20,
            output_bytes: 64 << 10,
            max_traps_per_batch: 32,
        }
    }
}
