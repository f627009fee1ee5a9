//! What a predicate said about one point.

use serde::{Deserialize, Serialize};

/// The answer for one point. Callers must treat [`Verdict::Error`] as forbidden:
/// a predicate that cannot answer does not get to open space up.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    Forbidden,
    Allowed,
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
    /// The guest ran out of its linear-memory allowance.
    MemoryLimit,
    /// The call's wall-clock deadline passed.
    Deadline,
    /// The wasm stack overflowed.
    StackOverflow,
    /// Any other trap (the guest aborted, or a bug in the guest).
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
            0 => Verdict::Allowed,
            1 => Verdict::Forbidden,
            2 => Verdict::Error(PointError::Raised),
            3 => Verdict::Error(PointError::NotBool),
            _ => Verdict::Error(PointError::Trap),
        }
    }
}
