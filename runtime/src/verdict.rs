//! What a predicate said about one point.

use serde::{Deserialize, Serialize};

/// The answer for one point. Callers must treat [`Verdict::Error`] as forbidden:
/// a predicate that cannot answer does not get to open space up.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// The predicate returned `True`: the point is inside the constraint.
    Forbidden,
    /// The predicate returned the `False` singleton, and no limit was hit on the way.
    Allowed,
    /// No trustworthy answer: treat as forbidden.
    Error(PointError),
}

/// Why a point has no real answer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PointError {
    /// The predicate raised an exception.
    Raised,
    /// It returned something other than a real `bool` (1, None, NaN, a string...).
    NotBool,
    /// The point used up its fuel (per point, or what was left of the batch's).
    OutOfFuel,
    /// The guest ran out of its linear-memory allowance (a growth was refused, or a
    /// `MemoryError` was raised during the point, even if the predicate caught it).
    MemoryLimit,
    /// The call's wall-clock deadline passed.
    Deadline,
    /// The wasm stack overflowed, or Python's recursion limit was hit (a
    /// `RecursionError` was raised during the point, even if the predicate caught it).
    StackOverflow,
    /// Any other trap (the guest aborted, broke its protocol with the host, or the
    /// predicate switched off the guest's limit monitor).
    Trap,
    /// Never evaluated: an earlier limit stopped the batch.
    NotRun,
}

impl Verdict {
    /// Fail-safe reading: only an explicit `False` allows a point.
    pub fn is_forbidden_or_error(self) -> bool {
        !matches!(self, Verdict::Allowed)
    }

    /// One character: `1` forbidden, `0` allowed, `E` error (the `--verdicts-out` format).
    pub fn symbol(self) -> char {
        match self {
            Verdict::Forbidden => '1',
            Verdict::Allowed => '0',
            Verdict::Error(_) => 'E',
        }
    }

    pub(crate) fn from_guest(code: u8) -> Verdict {
        match code {
            abi::CODE_ALLOWED => Verdict::Allowed,
            abi::CODE_FORBIDDEN => Verdict::Forbidden,
            abi::CODE_RAISED => Verdict::Error(PointError::Raised),
            abi::CODE_NOT_BOOL => Verdict::Error(PointError::NotBool),
            abi::CODE_RECURSION_LIMIT => Verdict::Error(PointError::StackOverflow),
            abi::CODE_MEMORY_ERROR => Verdict::Error(PointError::MemoryLimit),
            _ => Verdict::Error(PointError::Trap),
        }
    }

    /// Whether the guest code means a limit was hit (it sets the batch's outcome).
    pub(crate) fn guest_limit(code: u8) -> bool {
        matches!(
            code,
            abi::CODE_RECURSION_LIMIT | abi::CODE_MEMORY_ERROR | abi::CODE_MONITOR_REMOVED
        )
    }
}

/// The guest/host contract, shared in source with the guest (guest-sdk/src/abi.rs).
#[allow(dead_code)]
pub(crate) mod abi {
    include!("../../guest-sdk/src/abi.rs");
}
