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

#![warn(missing_docs)]

use std::borrow::Cow;

pub mod audit;
mod cache;
pub mod compiled;
mod host;
mod interval;
pub mod limits;
mod predicate;
mod prewarm;
mod sandbox;
mod tier;
pub mod verdict;

pub use audit::{append_jsonl, Audit, FuelStats, Outcome};
pub use cache::default_cache_dir;
pub use interval::{BoxEvaluation, BoxVerdict, INTERVAL_WASM, MAX_BOXES};
pub use limits::Limits;
pub use predicate::{
    translation_probe_count, Evaluation, LoadInfo, Predicate, Rejected, PAIRING_POINTS,
};
pub use sandbox::{ModuleOrigin, Sandbox, SandboxOptions, GUEST_WASM};
pub use tier::{Tier, TierUsed};
pub use verdict::abi::{BBOX_PREFIX, PREDICATE_PREFIX};
pub use verdict::{PointError, Verdict};

/// The modules a predicate may import (the guest's allowlist, from the shared ABI file).
pub const ALLOWED_IMPORTS: &[&str] = verdict::abi::ALLOWED_IMPORTS;

/// Escapes the characters of guest-originated text (messages, tracebacks, printed
/// output, function names) that could drive a terminal or forge lines: C0/C1 control
/// characters other than newline and tab (ESC, CR, BEL...) and the bidirectional
/// overrides. They become `\u{..}` escapes; text without them is borrowed as is.
///
/// ```
/// use stpr_runtime::escape_for_terminal;
/// assert_eq!(escape_for_terminal("ok\nline"), "ok\nline");
/// assert_eq!(escape_for_terminal("\x1b[2Jgone\r"), "\\u{1b}[2Jgone\\u{d}");
/// ```
pub fn escape_for_terminal(s: &str) -> Cow<'_, str> {
    let unsafe_char = |c: char| verdict::abi::is_unsafe_char(c) && c != '\n' && c != '\t';
    if !s.chars().any(unsafe_char) {
        return Cow::Borrowed(s);
    }
    let mut out = String::with_capacity(s.len() + 16);
    for c in s.chars() {
        if unsafe_char(c) {
            out.push_str(&format!("\\u{{{:x}}}", c as u32));
        } else {
            out.push(c);
        }
    }
    Cow::Owned(out)
}
