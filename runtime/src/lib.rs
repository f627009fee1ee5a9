//! stpr-runtime: runs untrusted Python constraint predicates in a sandbox.
//!
//! Predicates are Python source written by an LLM. They run inside RustPython compiled
//! to `wasm32-wasip1` (the `guest-sdk` crate), executed by wasmtime with fuel, memory,
//! wall-clock and stack limits, one fresh instance per predicate, and no host access:
//! every import of the guest is a host stub (see `host.rs`).
//!
//! This crate knows nothing of planning. It answers one question per point: is it
//! forbidden, allowed, or could the predicate not say ([`Verdict::Error`], which callers
//! must treat as forbidden), and it keeps an [`Audit`] of what that cost.

pub mod audit;
mod cache;
pub mod compiled;
mod host;
pub mod limits;
mod predicate;
mod prewarm;
mod sandbox;
pub mod verdict;

pub use audit::{append_jsonl, Audit, FuelStats, Outcome};
pub use cache::default_cache_dir;
pub use limits::Limits;
pub use predicate::{Evaluation, LoadInfo, Predicate, Rejected};
pub use sandbox::{ModuleOrigin, Sandbox, SandboxOptions, GUEST_WASM};
pub use verdict::{PointError, Verdict};

/// The modules a predicate may import (mirrors the guest's allowlist).
pub const ALLOWED_IMPORTS: &[&str] = &["math"];
