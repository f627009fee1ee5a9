//! Interval semantics of the IR: the predicate over a box `[x]×[y]×[z]`.
//!
//! [`eval_box`] answers [`BoxVerdict::Forbidden`] only when every point of the box
//! returns True, [`BoxVerdict::Allowed`] only when every point returns False, and
//! [`BoxVerdict::Unknown`] otherwise. A point that may raise or return a non-bool
//! makes the box neither (so an error point never lies in an Allowed box). Planning
//! reads error points as stpr counts them, forbidden ([`ErrorPoints::Forbidden`] in
//! [`Prepared::verdicts`]): there a box is Forbidden when no point of it returns
//! False, so a barrier of points that raise blocks. A point past the tier's own
//! limits (an int beyond i64) is never read either way.
//!
//! Soundness rests on three facts about the point semantics ([`crate::eval`]):
//! * `+ - * /`, `sqrt`, conversions and `floor`-like ops are IEEE correctly rounded and
//!   monotone (rounding to nearest is monotone), so evaluating them at the interval's
//!   extreme corners gives bounds that hold for every point inside, bit for bit. We
//!   widen those by one ulp anyway ([`BASIC_ULPS`]): free, and it covers a compiled tier
//!   that fused or reordered an op.
//! * The transcendental functions of [`crate::mathlib`] (musl's libm, CPython's
//!   `vector_norm`) are documented to within 1 ulp of the true function. The true
//!   function is monotone between the corners we evaluate, so for any `x` inside,
//!   `f̃(x) >= f(x) - 1ulp >= f(lo) - 1ulp >= f̃(lo) - 2ulp`. We widen by
//!   [`TRANS_ULPS`] = 8 steps of `next_down`/`next_up`: four times that bound, which also
//!   absorbs the halving of the ulp when a step crosses a power of two.
//! * Periodic functions are widened to `[-1, 1]` (or everything, for `tan`) when the
//!   argument is wide or large; otherwise every critical point the interval could
//!   contain (found with slack) contributes its extreme value.
//!
//! A float interval carries a "may be NaN" flag; its range may be empty (only NaN).
//! Ints are exact `i64` intervals (a wrapping op that may wrap gives all of `i64`).
//! `if` on an unknown condition runs both branches and joins their locals.
//! No I/O, threads or allocation beyond `alloc` vectors: usable inside a wasm guest.
//!
//! The parts: `domain` (the abstract values), `arith` (each op's interval rule), `ops`
//! (expressions over abstract values) and `exec` (statements over a box).

mod arith;
mod domain;
mod exec;
mod ops;

pub use domain::{AbstractValue, BoolInterval, FloatInterval, IntInterval};
pub use exec::{eval_bounds, eval_box, ErrorPoints, Prepared};
pub use ops::expr;

/// Extra ulps added on each side of a correctly rounded op's result.
pub const BASIC_ULPS: u32 = 1;
/// Ulps added on each side of a transcendental function's result (see the module docs).
pub const TRANS_ULPS: u32 = 8;

/// What the predicate does on every point of a box.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BoxVerdict {
    /// Every point returns True.
    Forbidden,
    /// Every point returns False.
    Allowed,
    /// Either answer, or an error (raise, non-bool), may occur somewhere in the box.
    Unknown,
}
