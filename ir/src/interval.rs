//! Interval semantics of the IR: the predicate over a box `[x]×[y]×[z]`.
//!
//! [`eval_box`] answers [`BoxVerdict::Forbidden`] only when every point of the box
//! returns True, [`BoxVerdict::Allowed`] only when every point returns False, and
//! [`BoxVerdict::Unknown`] otherwise. A point that may raise or return a non-bool
//! makes the box neither (so an error point never lies in an Allowed box).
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

use std::collections::BTreeMap;

use crate::{mathlib, BinOp, Expr, Fun, Func, Module, Ret, Slot, Stmt, Ty, UnOp};

/// Extra ulps added on each side of a correctly rounded op's result.
pub const BASIC_ULPS: u32 = 1;
/// Ulps added on each side of a transcendental function's result (see the module docs).
pub const TRANS_ULPS: u32 = 8;
/// Above this magnitude or width, `sin`/`cos` give `[-1, 1]` and `tan` everything.
const TRIG_MAX_ARG: f64 = 1.0e6;
const TRIG_MAX_WIDTH: f64 = 1.0;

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

/// A set of floats: `[lo, hi]` (empty when `lo > hi`) plus NaN when `nan`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FI {
    /// Lower bound (may be `-inf`).
    pub lo: f64,
    /// Upper bound (may be `+inf`).
    pub hi: f64,
    /// May the value be NaN?
    pub nan: bool,
}

/// A set of ints: `lo..=hi`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct II {
    /// Lower bound.
    pub lo: i64,
    /// Upper bound.
    pub hi: i64,
}

/// A set of bools: which of True and False may occur.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BI {
    /// True may occur.
    pub t: bool,
    /// False may occur.
    pub f: bool,
}

/// An abstract value of one of the three types.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AVal {
    /// A float set.
    F(FI),
    /// An int set.
    I(II),
    /// A bool set.
    B(BI),
}

const INF: f64 = f64::INFINITY;

fn down(v: f64, n: u32) -> f64 {
    if v.is_nan() {
        return -INF;
    }
    let mut v = v;
    for _ in 0..n {
        v = v.next_down();
    }
    v
}

fn up(v: f64, n: u32) -> f64 {
    if v.is_nan() {
        return INF;
    }
    let mut v = v;
    for _ in 0..n {
        v = v.next_up();
    }
    v
}

impl FI {
    /// Every float and NaN.
    pub const TOP: FI = FI {
        lo: -INF,
        hi: INF,
        nan: true,
    };
    /// Only NaN.
    pub const NAN: FI = FI {
        lo: INF,
        hi: -INF,
        nan: true,
    };

    /// `[lo, hi]` without NaN; NaN bounds give [`FI::TOP`].
    pub fn new(lo: f64, hi: f64) -> FI {
        if lo.is_nan() || hi.is_nan() {
            return FI::TOP;
        }
        FI { lo, hi, nan: false }
    }
    /// The single value `v` (NaN gives [`FI::NAN`]).
    pub fn point(v: f64) -> FI {
        if v.is_nan() {
            FI::NAN
        } else {
            FI {
                lo: v,
                hi: v,
                nan: false,
            }
        }
    }
    fn empty(&self) -> bool {
        self.lo > self.hi || self.lo.is_nan() || self.hi.is_nan()
    }
    /// Does the set hold `v`?
    pub fn contains(&self, v: f64) -> bool {
        if v.is_nan() {
            self.nan
        } else {
            self.lo <= v && v <= self.hi
        }
    }
    fn join(a: FI, b: FI) -> FI {
        let nan = a.nan || b.nan;
        if a.empty() {
            return FI { nan, ..b };
        }
        if b.empty() {
            return FI { nan, ..a };
        }
        FI {
            lo: a.lo.min(b.lo),
            hi: a.hi.max(b.hi),
            nan,
        }
    }
    /// Range `[lo, hi]` widened by `n` ulps each side (a NaN bound means unbounded).
    fn widened(lo: f64, hi: f64, nan: bool, n: u32) -> FI {
        FI {
            lo: down(lo, n),
            hi: up(hi, n),
            nan,
        }
    }
    fn has_inf(&self) -> bool {
        !self.empty() && (self.lo == -INF || self.hi == INF)
    }
    fn has_zero(&self) -> bool {
        !self.empty() && self.lo <= 0.0 && self.hi >= 0.0
    }
}

impl II {
    const TOP: II = II {
        lo: i64::MIN,
        hi: i64::MAX,
    };
    fn join(a: II, b: II) -> II {
        II {
            lo: a.lo.min(b.lo),
            hi: a.hi.max(b.hi),
        }
    }
    /// From an exact i128 range: all of i64 when it may not fit (the op wraps).
    fn from_i128(lo: i128, hi: i128) -> II {
        if lo < i64::MIN as i128 || hi > i64::MAX as i128 {
            II::TOP
        } else {
            II {
                lo: lo as i64,
                hi: hi as i64,
            }
        }
    }
    fn contains(&self, v: i64) -> bool {
        self.lo <= v && v <= self.hi
    }
}

impl BI {
    const TOP: BI = BI { t: true, f: true };
    fn of(t: bool, f: bool) -> BI {
        BI { t, f }
    }
    fn point(v: bool) -> BI {
        BI { t: v, f: !v }
    }
}

impl AVal {
    fn f(self) -> FI {
        match self {
            AVal::F(v) => v,
            _ => FI::TOP,
        }
    }
    fn i(self) -> II {
        match self {
            AVal::I(v) => v,
            _ => II::TOP,
        }
    }
    fn b(self) -> BI {
        match self {
            AVal::B(v) => v,
            _ => BI::TOP,
        }
    }
    fn join(a: AVal, b: AVal) -> AVal {
        match (a, b) {
            (AVal::F(x), AVal::F(y)) => AVal::F(FI::join(x, y)),
            (AVal::I(x), AVal::I(y)) => AVal::I(II::join(x, y)),
            (AVal::B(x), AVal::B(y)) => AVal::B(BI::of(x.t || y.t, x.f || y.f)),
            // Ill-typed: the reference evaluator would read a default; anything goes.
            (AVal::F(_), _) => AVal::F(FI::TOP),
            (AVal::I(_), _) => AVal::I(II::TOP),
            (AVal::B(_), _) => AVal::B(BI::TOP),
        }
    }
}

// ---------- float ops ----------

fn fadd(a: FI, b: FI) -> FI {
    let nan = a.nan
        || b.nan
        || (!a.empty()
            && !b.empty()
            && ((a.lo == -INF && b.hi == INF) || (a.hi == INF && b.lo == -INF)));
    if a.empty() || b.empty() {
        return FI::NAN;
    }
    FI::widened(a.lo + b.lo, a.hi + b.hi, nan, BASIC_ULPS)
}

fn fneg(a: FI) -> FI {
    FI {
        lo: -a.hi,
        hi: -a.lo,
        nan: a.nan,
    }
}

fn mul0(x: f64, y: f64) -> f64 {
    // 0 * inf: NaN is flagged separately; for the range the limit 0 is right.
    if x == 0.0 || y == 0.0 {
        0.0
    } else {
        x * y
    }
}

fn fmul(a: FI, b: FI) -> FI {
    if a.empty() || b.empty() {
        return FI::NAN;
    }
    let nan = a.nan || b.nan || (a.has_zero() && b.has_inf()) || (b.has_zero() && a.has_inf());
    let c = [
        mul0(a.lo, b.lo),
        mul0(a.lo, b.hi),
        mul0(a.hi, b.lo),
        mul0(a.hi, b.hi),
    ];
    let lo = c.iter().copied().fold(INF, f64::min);
    let hi = c.iter().copied().fold(-INF, f64::max);
    FI::widened(lo, hi, nan, BASIC_ULPS)
}

fn fsqr(a: FI) -> FI {
    if a.empty() {
        return FI::NAN;
    }
    let (m, n) = (a.lo.abs(), a.hi.abs());
    let hi = m.max(n);
    let lo = if a.has_zero() { 0.0 } else { m.min(n) };
    FI {
        lo: down(lo * lo, BASIC_ULPS).max(0.0),
        hi: up(hi * hi, BASIC_ULPS),
        nan: a.nan,
    }
}

fn fdiv(a: FI, b: FI) -> FI {
    if a.empty() || b.empty() {
        return FI::NAN;
    }
    if b.has_zero() {
        return FI::TOP;
    }
    let c = [a.lo / b.lo, a.lo / b.hi, a.hi / b.lo, a.hi / b.hi];
    if c.iter().any(|v| v.is_nan()) {
        return FI::TOP;
    }
    let lo = c.iter().copied().fold(INF, f64::min);
    let hi = c.iter().copied().fold(-INF, f64::max);
    FI::widened(lo, hi, a.nan || b.nan, BASIC_ULPS)
}

fn fabs(a: FI) -> FI {
    if a.empty() {
        return a;
    }
    if a.lo >= 0.0 {
        a
    } else if a.hi <= 0.0 {
        fneg(a)
    } else {
        FI {
            lo: 0.0,
            hi: (-a.lo).max(a.hi),
            nan: a.nan,
        }
    }
}

fn fcopysign(a: FI, b: FI) -> FI {
    let m = fabs(a);
    // Zeros and NaNs carry a sign the interval does not track: take both.
    if !b.nan && !b.empty() && b.lo > 0.0 {
        m
    } else if !b.nan && !b.empty() && b.hi < 0.0 {
        fneg(m)
    } else {
        FI::join(m, fneg(m))
    }
}

/// A monotone nondecreasing exact op (floor, ceil, trunc, nearest) on the range.
fn fmono_exact(a: FI, f: fn(f64) -> f64) -> FI {
    if a.empty() {
        return a;
    }
    FI {
        lo: f(a.lo),
        hi: f(a.hi),
        nan: a.nan,
    }
}

fn fsqrt(a: FI) -> FI {
    let nan = a.nan || (!a.empty() && a.lo < 0.0);
    if a.empty() || a.hi < 0.0 {
        return FI { nan, ..FI::NAN };
    }
    let lo = a.lo.max(0.0);
    FI {
        lo: down(lo.sqrt(), BASIC_ULPS).max(0.0),
        hi: up(a.hi.sqrt(), BASIC_ULPS),
        nan,
    }
}

/// A monotone nondecreasing libm function on the part of `a` in `[dlo, dhi]`;
/// NaN when `a` leaves the domain.
fn trans_inc(a: FI, dlo: f64, dhi: f64, f: fn(f64) -> f64) -> FI {
    let nan = a.nan || (!a.empty() && (a.lo < dlo || a.hi > dhi));
    let (lo, hi) = (a.lo.max(dlo), a.hi.min(dhi));
    if a.empty() || lo > hi {
        return FI { nan, ..FI::NAN };
    }
    FI::widened(f(lo), f(hi), nan, TRANS_ULPS)
}

fn trans_dec(a: FI, dlo: f64, dhi: f64, f: fn(f64) -> f64) -> FI {
    let nan = a.nan || (!a.empty() && (a.lo < dlo || a.hi > dhi));
    let (lo, hi) = (a.lo.max(dlo), a.hi.min(dhi));
    if a.empty() || lo > hi {
        return FI { nan, ..FI::NAN };
    }
    FI::widened(f(hi), f(lo), nan, TRANS_ULPS)
}

/// `sin` (`shift` = 0) or `cos` (`shift` = pi/2, as cos x = sin(x + pi/2)).
/// Critical points of sin: pi/2 + k pi, a maximum for even k, a minimum for odd k.
fn fsincos(a: FI, cos: bool) -> FI {
    if a.empty() {
        return a;
    }
    let nan = a.nan || a.has_inf();
    if !(a.lo.abs() <= TRIG_MAX_ARG && a.hi.abs() <= TRIG_MAX_ARG) || a.hi - a.lo > TRIG_MAX_WIDTH {
        return FI {
            lo: -1.0,
            hi: 1.0,
            nan,
        };
    }
    let f = if cos { mathlib::cos } else { mathlib::sin };
    let (fl, fh) = (f(a.lo), f(a.hi));
    let mut r = FI::widened(fl.min(fh), fl.max(fh), nan, TRANS_ULPS);
    // cos has its critical points at k pi (max for even k); sin at pi/2 + k pi.
    let off = if cos {
        0.0
    } else {
        core::f64::consts::FRAC_PI_2
    };
    let pi = core::f64::consts::PI;
    // Slack of 1e-6 in k: far above the rounding error of these divisions at |x| <= 1e6.
    let k0 = ((a.lo - off) / pi - 1e-6).ceil() as i64;
    let k1 = ((a.hi - off) / pi + 1e-6).floor() as i64;
    for k in k0..=k1 {
        let v = if k.rem_euclid(2) == 0 { 1.0 } else { -1.0 };
        r = FI::join(r, FI::point(v));
    }
    r
}

fn ftan(a: FI) -> FI {
    if a.empty() {
        return a;
    }
    if !(a.lo.abs() <= TRIG_MAX_ARG && a.hi.abs() <= TRIG_MAX_ARG) || a.hi - a.lo > TRIG_MAX_WIDTH {
        return FI::TOP;
    }
    let pi = core::f64::consts::PI;
    let off = core::f64::consts::FRAC_PI_2;
    let k0 = ((a.lo - off) / pi - 1e-6).ceil() as i64;
    let k1 = ((a.hi - off) / pi + 1e-6).floor() as i64;
    if k0 <= k1 {
        return FI::TOP; // a pole may be inside
    }
    FI::widened(mathlib::tan(a.lo), mathlib::tan(a.hi), a.nan, TRANS_ULPS)
}

fn fatan2(y: FI, x: FI) -> FI {
    let nan = y.nan || x.nan;
    if y.empty() || x.empty() {
        return FI {
            nan: true,
            ..FI::NAN
        };
    }
    let pi = core::f64::consts::PI;
    // atan2 is monotone along each axis inside an open half-plane that excludes the
    // branch cut (the negative x axis, where -0.0 and 0.0 differ): extrema at corners.
    if x.lo > 0.0 || y.lo > 0.0 || y.hi < 0.0 {
        let c = [
            mathlib::atan2(y.lo, x.lo),
            mathlib::atan2(y.lo, x.hi),
            mathlib::atan2(y.hi, x.lo),
            mathlib::atan2(y.hi, x.hi),
        ];
        let lo = c.iter().copied().fold(INF, f64::min);
        let hi = c.iter().copied().fold(-INF, f64::max);
        FI::widened(lo, hi, nan, TRANS_ULPS)
    } else {
        FI::widened(-pi, pi, nan, TRANS_ULPS)
    }
}

fn fpow(a: FI, b: FI) -> FI {
    if a.empty() || b.empty() {
        return FI::TOP;
    }
    let nan = a.nan || b.nan;
    let finite = a.lo.is_finite() && a.hi.is_finite() && b.lo.is_finite() && b.hi.is_finite();
    if a.lo > 0.0 {
        if !finite {
            return FI {
                lo: 0.0,
                hi: INF,
                nan,
            };
        }
        // x^y = exp(y ln x) with y ln x bilinear in (y, ln x): extrema at corners.
        let c = [
            mathlib::pow(a.lo, b.lo),
            mathlib::pow(a.lo, b.hi),
            mathlib::pow(a.hi, b.lo),
            mathlib::pow(a.hi, b.hi),
        ];
        let lo = c.iter().copied().fold(INF, f64::min);
        let hi = c.iter().copied().fold(-INF, f64::max);
        let r = FI::widened(lo, hi, nan, TRANS_ULPS);
        return FI {
            lo: r.lo.max(0.0),
            ..r
        };
    }
    // A fixed small integer exponent over any base: x^n is monotone on each side of 0.
    if b.lo == b.hi && b.lo.fract() == 0.0 && b.lo.abs() <= 64.0 && finite {
        let n = b.lo;
        if n == 0.0 {
            // x ** 0 is 1 for every x (NaN too); a NaN exponent gives NaN (1 ** nan is 1).
            return FI {
                lo: 1.0,
                hi: 1.0,
                nan: b.nan,
            };
        }
        if n < 0.0 && a.has_zero() {
            return FI::TOP;
        }
        let (pl, ph) = (mathlib::pow(a.lo, n), mathlib::pow(a.hi, n));
        let mut lo = pl.min(ph);
        let mut hi = pl.max(ph);
        if a.has_zero() {
            // Even n: minimum 0 at 0; odd n: monotone, the ends suffice.
            lo = lo.min(0.0);
            hi = hi.max(0.0);
        }
        return FI::widened(lo, hi, nan, TRANS_ULPS);
    }
    FI::TOP
}

fn ffmod(a: FI, b: FI) -> FI {
    if a.empty() || b.empty() || b.has_zero() || b.nan {
        return FI::TOP;
    }
    let nan = a.nan || a.has_inf();
    let m = b.lo.abs().max(b.hi.abs());
    let mmin = b.lo.abs().min(b.hi.abs());
    let (lo, hi) = (a.lo, a.hi);
    if lo > -mmin && hi < mmin {
        return a; // |x| < |y|: fmod is the identity (fmod is exact)
    }
    let r = if lo >= 0.0 {
        FI::new(0.0, hi.min(m))
    } else if hi <= 0.0 {
        FI::new(lo.max(-m), 0.0)
    } else {
        FI::new(lo.max(-m), hi.min(m))
    };
    FI { nan, ..r }
}

fn fpymod(a: FI, b: FI) -> FI {
    if a.empty() || b.empty() || b.has_zero() || b.nan {
        return FI::TOP;
    }
    let nan = a.nan || a.has_inf();
    // The result takes the divisor's sign; `m + y` rounds, so |r| <= |y| inclusive.
    if b.lo > 0.0 {
        if !a.empty() && a.lo >= 0.0 && a.hi < b.lo {
            return a;
        }
        FI {
            lo: 0.0,
            hi: b.hi,
            nan,
        }
    } else {
        if !a.empty() && a.hi <= 0.0 && a.lo > b.hi {
            return a;
        }
        FI {
            lo: b.lo,
            hi: 0.0,
            nan,
        }
    }
}

fn fpyfloordiv(a: FI, b: FI) -> FI {
    if a.empty() || b.empty() || b.has_zero() || b.nan {
        return FI::TOP;
    }
    let q = fdiv(a, b);
    if q.empty() {
        return q;
    }
    // CPython's `//` is floor of the exact quotient x / y (fmod is exact, and the
    // rounded quotient is snapped back to the integer) while that integer is below
    // 2^50; above, it is within a few ulps of it. `q` holds the exact quotient, so
    // its floors, widened, hold the result.
    let nan = a.nan || a.has_inf() || b.has_inf();
    let (lo, hi) = (down(q.lo, TRANS_ULPS).floor(), up(q.hi, TRANS_ULPS).floor());
    const EXACT: f64 = (1u64 << 50) as f64;
    let n = if lo.abs() < EXACT && hi.abs() < EXACT {
        0
    } else {
        TRANS_ULPS
    };
    FI {
        lo: down(lo, n),
        hi: up(hi, n),
        nan: nan || q.nan,
    }
}

fn fnorm(args: &[FI]) -> FI {
    let mut lo = [0.0f64; 4];
    let mut hi = [0.0f64; 4];
    let mut nan = false;
    let n = args.len().min(4);
    for i in 0..n {
        let a = fabs(args[i]);
        nan |= a.nan;
        if a.empty() {
            return FI {
                lo: 0.0,
                hi: INF,
                nan: true,
            };
        }
        lo[i] = a.lo;
        hi[i] = a.hi;
    }
    // Monotone in every |coordinate| (norm is within 1 ulp of the true norm).
    let (l, h) = (mathlib::norm(&lo[..n]), mathlib::norm(&hi[..n]));
    let r = FI::widened(l, h, nan, TRANS_ULPS);
    FI {
        lo: r.lo.max(0.0),
        ..r
    }
}

fn fhypot(a: FI, b: FI) -> FI {
    let (a, b) = (fabs(a), fabs(b));
    if a.empty() || b.empty() {
        return FI {
            lo: 0.0,
            hi: INF,
            nan: true,
        };
    }
    let r = FI::widened(
        mathlib::hypot(a.lo, b.lo),
        mathlib::hypot(a.hi, b.hi),
        a.nan || b.nan,
        TRANS_ULPS,
    );
    FI {
        lo: r.lo.max(0.0),
        ..r
    }
}

// ---------- comparisons ----------

fn fcmp(op: BinOp, a: FI, b: FI) -> BI {
    let any_nan = a.nan || b.nan;
    if a.empty() || b.empty() {
        // Only NaN on a side: every ordered comparison is False, != is True.
        return if op == BinOp::FNe {
            BI::point(true)
        } else {
            BI::point(false)
        };
    }
    let (t, f) = match op {
        BinOp::FLt => (a.lo < b.hi, a.hi >= b.lo),
        BinOp::FLe => (a.lo <= b.hi, a.hi > b.lo),
        BinOp::FGt => (a.hi > b.lo, a.lo <= b.hi),
        BinOp::FGe => (a.hi >= b.lo, a.lo < b.hi),
        BinOp::FEq | BinOp::FNe => {
            let may_eq = a.lo <= b.hi && b.lo <= a.hi;
            let may_ne = !(a.lo == a.hi && b.lo == b.hi && a.lo == b.lo);
            if op == BinOp::FEq {
                (may_eq, may_ne)
            } else {
                (may_ne || any_nan, may_eq)
            }
        }
        _ => (true, true),
    };
    // NaN makes ordered comparisons and == False, != True.
    if op == BinOp::FNe {
        BI::of(t, f)
    } else {
        BI::of(t, f || any_nan)
    }
}

fn icmp(op: BinOp, a: II, b: II) -> BI {
    let (t, f) = match op {
        BinOp::ILt => (a.lo < b.hi, a.hi >= b.lo),
        BinOp::ILe => (a.lo <= b.hi, a.hi > b.lo),
        BinOp::IGt => (a.hi > b.lo, a.lo <= b.hi),
        BinOp::IGe => (a.hi >= b.lo, a.lo < b.hi),
        BinOp::IEq | BinOp::INe => {
            let may_eq = a.lo <= b.hi && b.lo <= a.hi;
            let may_ne = !(a.lo == a.hi && b.lo == b.hi && a.lo == b.lo);
            if op == BinOp::IEq {
                (may_eq, may_ne)
            } else {
                (may_ne, may_eq)
            }
        }
        _ => (true, true),
    };
    BI::of(t, f)
}

// ---------- int helpers ----------

fn i_arith(op: BinOp, a: II, b: II) -> II {
    let (al, ah, bl, bh) = (a.lo as i128, a.hi as i128, b.lo as i128, b.hi as i128);
    match op {
        BinOp::IAdd => II::from_i128(al + bl, ah + bh),
        BinOp::ISub => II::from_i128(al - bh, ah - bl),
        _ => {
            let c = [al * bl, al * bh, ah * bl, ah * bh];
            II::from_i128(*c.iter().min().unwrap(), *c.iter().max().unwrap())
        }
    }
}

/// Whether the exact i128 result range of `op` may / may not leave i64.
fn i_overflow(op: BinOp, a: II, b: II) -> BI {
    let (al, ah, bl, bh) = (a.lo as i128, a.hi as i128, b.lo as i128, b.hi as i128);
    let (lo, hi) = match op {
        BinOp::IAdd => (al + bl, ah + bh),
        BinOp::ISub => (al - bh, ah - bl),
        _ => {
            let c = [al * bl, al * bh, ah * bl, ah * bh];
            (*c.iter().min().unwrap(), *c.iter().max().unwrap())
        }
    };
    let (mn, mx) = (i64::MIN as i128, i64::MAX as i128);
    // The range of a product is not all attained, but "may" only needs a superset.
    BI::of(lo < mn || hi > mx, hi >= mn && lo <= mx)
}

fn i_floordiv(a: II, b: II) -> II {
    let mut r: Option<II> = None;
    let mut add = |v: II| r = Some(r.map_or(v, |w| II::join(w, v)));
    if b.contains(0) {
        add(II { lo: 0, hi: 0 }); // the reference evaluator gives 0 (the lowering raised)
    }
    if a.lo == i64::MIN && b.contains(-1) {
        return II::TOP; // MIN // -1 wraps
    }
    // Floor division is monotone in a and, on each sign of b, extreme at the corners.
    for (bl, bh) in [(b.lo.max(1), b.hi), (b.lo, b.hi.min(-1))] {
        if bl <= bh {
            let c = [
                mathlib::i_floordiv(a.lo, bl),
                mathlib::i_floordiv(a.lo, bh),
                mathlib::i_floordiv(a.hi, bl),
                mathlib::i_floordiv(a.hi, bh),
            ];
            add(II {
                lo: *c.iter().min().unwrap(),
                hi: *c.iter().max().unwrap(),
            });
        }
    }
    r.unwrap_or(II::TOP)
}

fn i_mod(a: II, b: II) -> II {
    if a.lo == a.hi && b.lo == b.hi {
        return II {
            lo: if b.lo == 0 {
                0
            } else {
                mathlib::i_mod(a.lo, b.lo)
            },
            hi: if b.lo == 0 {
                0
            } else {
                mathlib::i_mod(a.lo, b.lo)
            },
        };
    }
    if b.lo > 0 && a.lo >= 0 && a.hi < b.lo {
        return a;
    }
    // The result has the divisor's sign and |r| < |b| (0 for b == 0).
    let lo = if b.lo < 0 { b.lo + 1 } else { 0 };
    let hi = if b.hi > 0 { b.hi - 1 } else { 0 };
    II { lo, hi }
}

fn i_cmp_f(i: II, f: FI) -> II {
    let mut codes = [false; 4];
    if f.nan {
        codes[3] = true;
    }
    if !f.empty() {
        let lo_vs_hi = mathlib::i_cmp_f(i.lo, f.hi);
        let hi_vs_lo = mathlib::i_cmp_f(i.hi, f.lo);
        codes[0] = lo_vs_hi == -1; // some i < some f
        codes[2] = hi_vs_lo == 1; // some i > some f
        codes[1] = lo_vs_hi <= 0 && hi_vs_lo >= 0; // ranges overlap
    }
    let vals = [-1i64, 0, 1, 2];
    let mut r: Option<II> = None;
    for (k, &on) in codes.iter().enumerate() {
        if on {
            let v = II {
                lo: vals[k],
                hi: vals[k],
            };
            r = Some(r.map_or(v, |w| II::join(w, v)));
        }
    }
    r.unwrap_or(II { lo: -1, hi: 2 })
}

// ---------- expressions ----------

/// An expression made ready once for many boxes: constants are already abstract values
/// and squares are found, so evaluating it compares no subtrees.
#[derive(Clone, Debug)]
enum PExpr {
    Const(AVal),
    Local(Slot),
    Un(UnOp, Box<PExpr>),
    /// `a * a` with both factors the same expression: a square (>= 0), not a product of
    /// two independent factors.
    Sqr(Box<PExpr>),
    Bin(BinOp, Box<PExpr>, Box<PExpr>),
    Call(Fun, Vec<PExpr>),
    Select(Box<PExpr>, Box<PExpr>, Box<PExpr>),
}

impl PExpr {
    fn new(e: &Expr) -> PExpr {
        let b = |e: &Expr| Box::new(PExpr::new(e));
        match e {
            Expr::F(v) => PExpr::Const(AVal::F(FI::point(*v))),
            Expr::I(v) => PExpr::Const(AVal::I(II { lo: *v, hi: *v })),
            Expr::B(v) => PExpr::Const(AVal::B(BI::point(*v))),
            Expr::Local(s) => PExpr::Local(*s),
            Expr::Un(op, a) => PExpr::Un(*op, b(a)),
            // `same`, not `==`: `0.0 == -0.0`, but `x + 0.0` and `x + -0.0` differ at -0.0.
            Expr::Bin(BinOp::FMul, x, y) if x.same(y) => PExpr::Sqr(b(x)),
            Expr::Bin(op, x, y) => PExpr::Bin(*op, b(x), b(y)),
            Expr::Call(f, args) => PExpr::Call(*f, args.iter().map(PExpr::new).collect()),
            Expr::Select(c, x, y) => PExpr::Select(b(c), b(x), b(y)),
        }
    }
}

/// The set of values `e` takes when the locals range over `locals`.
pub fn expr(e: &Expr, locals: &[AVal]) -> AVal {
    pexpr(&PExpr::new(e), locals)
}

fn pexpr(e: &PExpr, locals: &[AVal]) -> AVal {
    match e {
        PExpr::Const(v) => *v,
        PExpr::Local(s) => locals.get(*s as usize).copied().unwrap_or(AVal::F(FI::TOP)),
        PExpr::Un(op, a) => unop(*op, pexpr(a, locals)),
        PExpr::Sqr(a) => AVal::F(fsqr(pexpr(a, locals).f())),
        PExpr::Bin(op, a, b) => binop(*op, pexpr(a, locals), pexpr(b, locals)),
        PExpr::Call(f, args) => {
            // The math functions take at most four arguments: no allocation for them.
            const ON_STACK: usize = 4;
            if args.len() <= ON_STACK {
                let mut vals = [AVal::F(FI::TOP); ON_STACK];
                for (v, a) in vals.iter_mut().zip(args) {
                    *v = pexpr(a, locals);
                }
                call(*f, &vals[..args.len()])
            } else {
                let vals: Vec<AVal> = args.iter().map(|a| pexpr(a, locals)).collect();
                call(*f, &vals)
            }
        }
        PExpr::Select(c, a, b) => {
            let (c, a, b) = (pexpr(c, locals).b(), pexpr(a, locals), pexpr(b, locals));
            match (c.t, c.f) {
                (true, false) => a,
                (false, true) => b,
                _ => AVal::join(a, b),
            }
        }
    }
}

fn unop(op: UnOp, a: AVal) -> AVal {
    use UnOp::*;
    match op {
        FNeg => AVal::F(fneg(a.f())),
        FAbs => AVal::F(fabs(a.f())),
        FSqrt => AVal::F(fsqrt(a.f())),
        FFloor => AVal::F(fmono_exact(a.f(), f64::floor)),
        FCeil => AVal::F(fmono_exact(a.f(), f64::ceil)),
        FTrunc => AVal::F(fmono_exact(a.f(), f64::trunc)),
        FNearest => AVal::F(fmono_exact(a.f(), f64::round_ties_even)),
        FIsNan => {
            let a = a.f();
            AVal::B(BI::of(a.nan, !a.empty()))
        }
        FIsInf => {
            let a = a.f();
            let finite = !a.empty() && a.lo < INF && a.hi > -INF;
            AVal::B(BI::of(a.has_inf(), a.nan || finite))
        }
        FIsFinite => {
            let a = a.f();
            let finite = !a.empty() && a.lo < INF && a.hi > -INF;
            AVal::B(BI::of(finite, a.nan || a.has_inf()))
        }
        IToF => {
            let a = a.i();
            // Conversion rounds to nearest: monotone.
            AVal::F(FI::widened(a.lo as f64, a.hi as f64, false, BASIC_ULPS))
        }
        FToI => {
            let a = a.f();
            // `as` saturates and is monotone; NaN gives 0.
            let mut r = if a.empty() {
                II { lo: 0, hi: 0 }
            } else {
                II {
                    lo: a.lo as i64,
                    hi: a.hi as i64,
                }
            };
            if a.nan {
                r = II::join(r, II { lo: 0, hi: 0 });
            }
            AVal::I(r)
        }
        INeg => {
            let a = a.i();
            AVal::I(II::from_i128(-(a.hi as i128), -(a.lo as i128)))
        }
        IAbs => {
            let a = a.i();
            if a.lo == i64::MIN {
                AVal::I(II::TOP)
            } else if a.lo >= 0 {
                AVal::I(a)
            } else if a.hi <= 0 {
                AVal::I(II {
                    lo: -a.hi,
                    hi: -a.lo,
                })
            } else {
                AVal::I(II {
                    lo: 0,
                    hi: (-a.lo).max(a.hi),
                })
            }
        }
        BToI => {
            let a = a.b();
            AVal::I(II {
                lo: if a.f { 0 } else { 1 },
                hi: if a.t { 1 } else { 0 },
            })
        }
        Not => {
            let a = a.b();
            AVal::B(BI::of(a.f, a.t))
        }
    }
}

fn binop(op: BinOp, a: AVal, b: AVal) -> AVal {
    use BinOp::*;
    match op {
        FAdd => AVal::F(fadd(a.f(), b.f())),
        FSub => AVal::F(fadd(a.f(), fneg(b.f()))),
        FMul => AVal::F(fmul(a.f(), b.f())),
        FDiv => AVal::F(fdiv(a.f(), b.f())),
        FCopysign => AVal::F(fcopysign(a.f(), b.f())),
        FEq | FNe | FLt | FLe | FGt | FGe => AVal::B(fcmp(op, a.f(), b.f())),
        IAdd | ISub | IMul => AVal::I(i_arith(op, a.i(), b.i())),
        IEq | INe | ILt | ILe | IGt | IGe => AVal::B(icmp(op, a.i(), b.i())),
        BAnd => {
            let (a, b) = (a.b(), b.b());
            AVal::B(BI::of(a.t && b.t, a.f || b.f))
        }
        BOr => {
            let (a, b) = (a.b(), b.b());
            AVal::B(BI::of(a.t || b.t, a.f && b.f))
        }
        BEq => {
            let (a, b) = (a.b(), b.b());
            AVal::B(BI::of(
                (a.t && b.t) || (a.f && b.f),
                (a.t && b.f) || (a.f && b.t),
            ))
        }
    }
}

fn call(f: Fun, args: &[AVal]) -> AVal {
    let fa = |k: usize| args.get(k).map_or(FI::TOP, |v| v.f());
    let ia = |k: usize| args.get(k).map_or(II::TOP, |v| v.i());
    if args.len() != f.signature().0.len() {
        return match f.signature().1 {
            Ty::F64 => AVal::F(FI::TOP),
            Ty::I64 => AVal::I(II::TOP),
            Ty::Bool => AVal::B(BI::TOP),
        };
    }
    let pi = core::f64::consts::PI;
    let r = match f {
        Fun::Exp => trans_inc(fa(0), -INF, INF, mathlib::exp),
        Fun::Log => trans_inc(fa(0), 0.0, INF, mathlib::log),
        Fun::Log2 => trans_inc(fa(0), 0.0, INF, mathlib::log2),
        Fun::Log10 => trans_inc(fa(0), 0.0, INF, mathlib::log10),
        Fun::Sin => fsincos(fa(0), false),
        Fun::Cos => fsincos(fa(0), true),
        Fun::Tan => ftan(fa(0)),
        Fun::Asin => trans_inc(fa(0), -1.0, 1.0, mathlib::asin),
        Fun::Acos => trans_dec(fa(0), -1.0, 1.0, mathlib::acos),
        Fun::Atan => {
            let r = trans_inc(fa(0), -INF, INF, mathlib::atan);
            FI {
                lo: r.lo.max(down(-pi / 2.0, TRANS_ULPS)),
                hi: r.hi.min(up(pi / 2.0, TRANS_ULPS)),
                ..r
            }
        }
        Fun::Atan2 => fatan2(fa(0), fa(1)),
        Fun::Pow => fpow(fa(0), fa(1)),
        Fun::Fmod => ffmod(fa(0), fa(1)),
        Fun::Hypot => fhypot(fa(0), fa(1)),
        Fun::Norm2 | Fun::Norm3 | Fun::Norm4 => {
            let v: Vec<FI> = (0..args.len()).map(fa).collect();
            fnorm(&v)
        }
        Fun::PyMod => fpymod(fa(0), fa(1)),
        Fun::PyFloorDiv => fpyfloordiv(fa(0), fa(1)),
        Fun::IFloorDiv => return AVal::I(i_floordiv(ia(0), ia(1))),
        Fun::IMod => return AVal::I(i_mod(ia(0), ia(1))),
        Fun::IAddOv => return AVal::B(i_overflow(BinOp::IAdd, ia(0), ia(1))),
        Fun::ISubOv => return AVal::B(i_overflow(BinOp::ISub, ia(0), ia(1))),
        Fun::IMulOv => return AVal::B(i_overflow(BinOp::IMul, ia(0), ia(1))),
        Fun::IDivOv => {
            let (a, b) = (ia(0), ia(1));
            let t = a.contains(i64::MIN) && b.contains(-1);
            let only = a.lo == i64::MIN && a.hi == i64::MIN && b.lo == -1 && b.hi == -1;
            return AVal::B(BI::of(t, !only));
        }
        Fun::ICmpF => return AVal::I(i_cmp_f(ia(0), fa(1))),
    };
    AVal::F(r)
}

// ---------- statements ----------

/// What the returns reached so far may give.
#[derive(Default, Clone, Copy)]
struct Rets {
    t: bool,
    f: bool,
    err: bool,
}

/// How facts ([`Facts`]) know an expression: its class among the predicate's
/// expressions (expressions that are [`Expr::same`] share one), and the class of the
/// expression with one `not` taken off (itself when there is none).
#[derive(Clone, Copy, Debug)]
struct Key {
    id: u32,
    inner: u32,
    negated: bool,
}

/// A statement made ready once for many boxes: what the evaluator needs to know about
/// it that does not depend on the box (which slots it reads and writes, which
/// expressions are the same) is worked out here, not on every box.
#[derive(Debug)]
enum Node {
    Set {
        slot: Slot,
        e: PExpr,
        key: Key,
        /// [`read_mask`] of the expression.
        mask: u128,
        /// Does the expression read `slot` itself?
        reads_self: bool,
    },
    If {
        c: PExpr,
        key: Key,
        /// The condition with one `not` taken off, when that is a local.
        local: Option<Slot>,
        mask: u128,
        then: Vec<Node>,
        other: Vec<Node>,
        /// [`written`] of both branches.
        written: u128,
    },
    Block {
        body: Vec<Node>,
        written: u128,
    },
    Exit(u32),
    /// `return` of one value (anything but a bool is an error).
    Return(PExpr, Key),
    /// A return that is an error: a raise, a non-bool, or not one value.
    Fails,
}

/// Gives each expression the facts may compare a class: a structural hash buckets
/// them, [`Expr::same`] decides within a bucket.
#[derive(Default)]
struct Classes<'e> {
    buckets: BTreeMap<u64, Vec<(&'e Expr, u32)>>,
    next: u32,
}

/// A hash of the program `e` is: equal for expressions that are [`Expr::same`] (floats
/// by their bits).
fn shape_hash(e: &Expr) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut mix = |v: u64| h = (h ^ v).wrapping_mul(0x0100_0000_01b3);
    crate::visit_expr(e, &mut |x| match x {
        Expr::F(v) => mix(v.to_bits() ^ 1),
        Expr::I(v) => mix(*v as u64 ^ 2),
        Expr::B(v) => mix(u64::from(*v) ^ 3),
        Expr::Local(s) => mix(u64::from(*s) << 8 ^ 4),
        Expr::Un(op, _) => mix((*op as u64) << 8 ^ 5),
        Expr::Bin(op, _, _) => mix((*op as u64) << 8 ^ 6),
        Expr::Call(f, args) => mix((*f as u64) << 8 ^ (args.len() as u64) << 16 ^ 7),
        Expr::Select(..) => mix(8),
    });
    h
}

impl<'e> Classes<'e> {
    fn class(&mut self, e: &'e Expr) -> u32 {
        let bucket = self.buckets.entry(shape_hash(e)).or_default();
        if let Some(&(_, id)) = bucket.iter().find(|(x, _)| x.same(e)) {
            return id;
        }
        let id = self.next;
        self.next += 1;
        bucket.push((e, id));
        id
    }

    fn key(&mut self, e: &'e Expr) -> Key {
        let (inner, negated) = without_not(e);
        Key {
            id: self.class(e),
            inner: self.class(inner),
            negated,
        }
    }

    fn nodes(&mut self, body: &'e [Stmt]) -> Vec<Node> {
        body.iter()
            .map(|s| match s {
                Stmt::Set(slot, e) => Node::Set {
                    slot: *slot,
                    e: PExpr::new(e),
                    key: self.key(e),
                    mask: read_mask(e),
                    reads_self: reads(e, *slot),
                },
                Stmt::If(c, a, b) => Node::If {
                    c: PExpr::new(c),
                    key: self.key(c),
                    local: match without_not(c).0 {
                        Expr::Local(s) => Some(*s),
                        _ => None,
                    },
                    mask: read_mask(c),
                    then: self.nodes(a),
                    other: self.nodes(b),
                    written: written(a) | written(b),
                },
                Stmt::Block(b) => Node::Block {
                    body: self.nodes(b),
                    written: written(b),
                },
                Stmt::Exit(n) => Node::Exit(*n),
                Stmt::Return(Ret::Value(es)) if es.len() == 1 => {
                    Node::Return(PExpr::new(&es[0]), self.key(&es[0]))
                }
                Stmt::Return(_) => Node::Fails,
            })
            .collect()
    }
}

/// `e` with one `not` taken off, and whether there was one.
fn without_not(e: &Expr) -> (&Expr, bool) {
    match e {
        Expr::Un(UnOp::Not, a) => (a, true),
        _ => (e, false),
    }
}

struct Flow {
    /// The locals when control may fall through, `None` when it cannot.
    next: Option<Vec<AVal>>,
    /// `exits[n]`: locals when control may leave the n-th enclosing block.
    exits: Vec<Option<Vec<AVal>>>,
}

/// Buffers kept across the boxes of a batch: the evaluator copies the locals and the
/// facts at every branch, and allocating each copy anew was ~13% of its native time.
#[derive(Default)]
struct Scratch {
    locals: Vec<Vec<AVal>>,
    facts: Vec<Facts>,
}

impl Scratch {
    fn copy(&mut self, l: &[AVal]) -> Vec<AVal> {
        let mut v = self.locals.pop().unwrap_or_default();
        v.clear();
        v.extend_from_slice(l);
        v
    }

    fn give(&mut self, l: Option<Vec<AVal>>) {
        if let Some(l) = l {
            self.locals.push(l);
        }
    }

    fn copy_facts(&mut self, f: &Facts) -> Facts {
        let mut c = self.facts.pop().unwrap_or_default();
        c.known.clear();
        c.known.extend_from_slice(&f.known);
        c.holds.clear();
        c.holds.extend_from_slice(&f.holds);
        c
    }

    fn join(&mut self, a: Option<Vec<AVal>>, b: Option<Vec<AVal>>) -> Option<Vec<AVal>> {
        match (a, b) {
            (None, x) | (x, None) => x,
            (Some(mut a), Some(b)) => {
                for (x, y) in a.iter_mut().zip(&b) {
                    *x = AVal::join(*x, *y);
                }
                self.locals.push(b);
                Some(a)
            }
        }
    }

    fn join_exits(&mut self, a: &mut Vec<Option<Vec<AVal>>>, b: Vec<Option<Vec<AVal>>>) {
        if a.len() < b.len() {
            a.resize(b.len(), None);
        }
        for (k, e) in b.into_iter().enumerate() {
            let cur = a[k].take();
            a[k] = self.join(cur, e);
        }
    }
}

/// What is known on the current path: conditions of the enclosing `if`s with the
/// branch taken, and locals that hold the value of an expression that has not been
/// invalidated since. Python's `a and b` lowers to "t = a; if t: t = b" (or to
/// "if a: return b else: return a"), so without this a False `b` under an unknown `a`
/// would still be Unknown; with it, the else branch knows `t` (and `a`) is False.
/// Expressions are known by their [`Key`] classes.
#[derive(Clone, Default)]
struct Facts {
    /// Bool expressions with their value on this path, and [`read_mask`] of each.
    known: Vec<(u32, bool, u128)>,
    /// `slot` was last set to this expression (which does not read it), and its mask.
    holds: Vec<(Slot, u32, u128)>,
}

fn reads(e: &Expr, slot: Slot) -> bool {
    let mut r = false;
    crate::visit_expr(e, &mut |x| r |= matches!(x, Expr::Local(s) if *s == slot));
    r
}

/// Bit `slot % 128` for every slot `e` reads: a set that may hold more than `e` reads,
/// never less, so forgetting by it forgets at least what it must.
fn read_mask(e: &Expr) -> u128 {
    let mut m = 0u128;
    crate::visit_expr(e, &mut |x| {
        if let Expr::Local(s) = x {
            m |= 1u128 << (*s % 128);
        }
    });
    m
}

/// Bit `slot % 128` for every slot any `Set` under `body` may write (like
/// [`read_mask`], a superset).
fn written(body: &[Stmt]) -> u128 {
    let mut m = 0u128;
    for s in body {
        match s {
            Stmt::Set(slot, _) => m |= 1u128 << (*slot % 128),
            Stmt::If(_, a, b) => m |= written(a) | written(b),
            Stmt::Block(b) => m |= written(b),
            _ => {}
        }
    }
    m
}

impl Facts {
    /// The value of the expression `key` names on this path, if a fact gives it.
    fn value_of(&self, key: Key) -> Option<bool> {
        self.known
            .iter()
            .find(|&&(f, _, _)| f == key.id || f == key.inner)
            .map(|&(f, v, _)| if f == key.id { v } else { v != key.negated })
    }

    /// `slot` changes: forget what read it or what it held.
    fn forget(&mut self, slot: Slot) {
        if self.known.is_empty() && self.holds.is_empty() {
            return;
        }
        let bit = 1u128 << (slot % 128);
        self.known.retain(|(_, _, m)| m & bit == 0);
        self.holds.retain(|(s, _, m)| *s != slot && m & bit == 0);
    }

    /// The slots of `mask` ([`written`]) change: forget what read or held any of them.
    fn forget_all(&mut self, mask: u128) {
        if mask == 0 || (self.known.is_empty() && self.holds.is_empty()) {
            return;
        }
        self.known.retain(|(_, _, m)| m & mask == 0);
        self.holds
            .retain(|(s, _, m)| mask & (1u128 << (*s % 128)) == 0 && m & mask == 0);
    }

    /// The bool locals known to equal the condition `key` (with one `not` taken off:
    /// `local`) or its negation where the condition is `v`.
    fn refine(&self, key: Key, local: Option<Slot>, v: bool, locals: &mut [AVal]) {
        let mut refine = |slot: Slot, val: bool| {
            if let Some(AVal::B(_)) = locals.get(slot as usize) {
                locals[slot as usize] = AVal::B(BI::point(val));
            }
        };
        if let Some(s) = local {
            refine(s, v != key.negated);
        }
        for &(slot, e, _) in &self.holds {
            if e == key.id {
                refine(slot, v);
            } else if e == key.inner {
                refine(slot, v != key.negated);
            }
        }
    }
}

/// The evaluation of one box: what its returns give, and the buffers it reuses.
struct Run<'s> {
    rets: Rets,
    scratch: &'s mut Scratch,
}

/// `e`'s values, or the one a fact gives it on this path.
fn eval_known(e: &PExpr, key: Key, locals: &[AVal], facts: &Facts) -> AVal {
    match facts.value_of(key) {
        Some(v) => AVal::B(BI::point(v)),
        None => pexpr(e, locals),
    }
}

impl Run<'_> {
    fn stmts(&mut self, body: &[Node], locals: Vec<AVal>, mut facts: Facts) -> Flow {
        let mut cur = Some(locals);
        let mut exits: Vec<Option<Vec<AVal>>> = Vec::new();
        for s in body {
            let Some(mut l) = cur.take() else { break };
            match s {
                Node::Set {
                    slot,
                    e,
                    key,
                    mask,
                    reads_self,
                } => {
                    let v = eval_known(e, *key, &l, &facts);
                    if let Some(x) = l.get_mut(*slot as usize) {
                        *x = v;
                    }
                    facts.forget(*slot);
                    // Only bool locals are ever refined by a branch: track only those.
                    if matches!(l.get(*slot as usize), Some(AVal::B(_))) && !reads_self {
                        facts.holds.push((*slot, key.id, *mask));
                    }
                    cur = Some(l);
                }
                Node::If {
                    c,
                    key,
                    local,
                    mask,
                    then,
                    other,
                    written,
                } => {
                    let cv = eval_known(c, *key, &l, &facts).b();
                    let mut next = None;
                    let mut arm =
                        |run: &mut Self, body: &[Node], v: bool, mut locals: Vec<AVal>| {
                            facts.refine(*key, *local, v, &mut locals);
                            let fl = if body.is_empty() {
                                // Nothing runs: only what the condition says of the locals.
                                Flow {
                                    next: Some(locals),
                                    exits: Vec::new(),
                                }
                            } else {
                                let mut fa = run.scratch.copy_facts(&facts);
                                fa.known.push((key.id, v, *mask));
                                run.stmts(body, locals, fa)
                            };
                            next = run.scratch.join(next.take(), fl.next);
                            run.scratch.join_exits(&mut exits, fl.exits);
                        };
                    match (cv.t, cv.f) {
                        (true, true) => {
                            let copy = self.scratch.copy(&l);
                            arm(self, then, true, copy);
                            arm(self, other, false, l);
                        }
                        (true, false) => arm(self, then, true, l),
                        (false, true) => arm(self, other, false, l),
                        (false, false) => self.scratch.give(Some(l)),
                    }
                    // What the branches wrote is no longer known after them.
                    facts.forget_all(*written);
                    cur = next;
                }
                Node::Block { body, written } => {
                    let inner = self.scratch.copy_facts(&facts);
                    let mut fl = self.stmts(body, l, inner);
                    let mut next = fl.next;
                    if !fl.exits.is_empty() {
                        next = self.scratch.join(next, fl.exits.remove(0));
                    }
                    self.scratch.join_exits(&mut exits, fl.exits);
                    facts.forget_all(*written);
                    cur = next;
                }
                Node::Exit(n) => {
                    let mut e = vec![None; *n as usize + 1];
                    e[*n as usize] = Some(l);
                    self.scratch.join_exits(&mut exits, e);
                }
                Node::Return(e, key) => {
                    match eval_known(e, *key, &l, &facts) {
                        AVal::B(b) => {
                            self.rets.t |= b.t;
                            self.rets.f |= b.f;
                        }
                        _ => self.rets.err = true,
                    }
                    self.scratch.give(Some(l));
                }
                Node::Fails => {
                    self.rets.err = true;
                    self.scratch.give(Some(l));
                }
            }
        }
        self.scratch.facts.push(facts);
        Flow { next: cur, exits }
    }
}

fn initial_locals(f: &Func) -> Vec<AVal> {
    f.locals
        .iter()
        .map(|t| match t {
            Ty::F64 => AVal::F(FI::point(0.0)),
            Ty::I64 => AVal::I(II { lo: 0, hi: 0 }),
            Ty::Bool => AVal::B(BI::point(false)),
        })
        .collect()
}

/// Runs `body` from `locals` with the parameters set to `params`.
fn run(body: &[Node], locals: &[AVal], params: &[FI], scratch: &mut Scratch) -> Rets {
    let mut l = scratch.copy(locals);
    for (l, p) in l.iter_mut().zip(params) {
        *l = AVal::F(*p);
    }
    let facts = scratch.copy_facts(&Facts::default());
    let mut r = Run {
        rets: Rets::default(),
        scratch,
    };
    let fl = r.stmts(body, l, facts);
    let mut rets = r.rets;
    // Falling off the end (or an exit past every block) returns None: not a bool.
    if fl.next.is_some() || fl.exits.iter().any(|e| e.is_some()) {
        rets.err = true;
    }
    scratch.give(fl.next);
    for e in fl.exits {
        scratch.give(e);
    }
    rets
}

fn verdict(r: Rets) -> BoxVerdict {
    match (r.t, r.f, r.err) {
        (true, false, false) => BoxVerdict::Forbidden,
        (false, true, false) => BoxVerdict::Allowed,
        _ => BoxVerdict::Unknown,
    }
}

fn box_params(b: [f64; 6]) -> Option<[FI; 3]> {
    let axes = [(b[0], b[1]), (b[2], b[3]), (b[4], b[5])];
    if axes
        .iter()
        .any(|&(lo, hi)| !(lo.is_finite() && hi.is_finite() && lo <= hi))
    {
        return None;
    }
    Some(axes.map(|(lo, hi)| FI::new(lo, hi)))
}

/// The predicate of `m` over the box `[x.0, x.1] × [y.0, y.1] × [z.0, z.1]`.
///
/// A box with a NaN or infinite bound, or with `lo > hi` on an axis, is [`BoxVerdict::Unknown`].
pub fn eval_box(m: &Module, x: (f64, f64), y: (f64, f64), z: (f64, f64)) -> BoxVerdict {
    match box_params([x.0, x.1, y.0, y.1, z.0, z.1]) {
        Some(p) => {
            let f = &m.predicate;
            let body = Classes::default().nodes(&f.body);
            verdict(run(&body, &initial_locals(f), &p, &mut Scratch::default()))
        }
        None => BoxVerdict::Unknown,
    }
}

/// [`eval_box`] with the box as `[xmin, xmax, ymin, ymax, zmin, zmax]`.
pub fn eval_bounds(m: &Module, b: [f64; 6]) -> BoxVerdict {
    eval_box(m, (b[0], b[1]), (b[2], b[3]), (b[4], b[5]))
}

/// A predicate ready for many boxes. LLMs compute a camera's axes or a zone's radius
/// from constants on every call (`math.cos(math.radians(225))`), and a box query would
/// redo that interval arithmetic for every box: each maximal subexpression that reads
/// no local or parameter is evaluated once, here, into a local slot of its own, and
/// replaced by a read of it. The expressions are pure and total, so the value is the
/// same wherever they stood; every box then starts from those locals. What the
/// evaluator needs to know of the statements is worked out here too ([`Node`]).
pub struct Prepared {
    body: Vec<Node>,
    locals: Vec<AVal>,
    hoisted: usize,
}

fn reads_nothing(e: &Expr) -> bool {
    let mut closed = true;
    crate::visit_expr(e, &mut |x| closed &= !matches!(x, Expr::Local(_)));
    closed
}
/// Replaces the maximal closed subexpressions of `e` by new locals (at most `room` more).
fn hoist(e: &mut Expr, tys: &mut Vec<Ty>, vals: &mut Vec<AVal>, room: usize) {
    if matches!(e, Expr::F(_) | Expr::I(_) | Expr::B(_) | Expr::Local(_)) {
        return;
    }
    if reads_nothing(e) && vals.len() < room {
        let v = expr(e, &[]);
        tys.push(match v {
            AVal::F(_) => Ty::F64,
            AVal::I(_) => Ty::I64,
            AVal::B(_) => Ty::Bool,
        });
        *e = Expr::Local((tys.len() - 1) as Slot);
        vals.push(v);
        return;
    }
    match e {
        Expr::Un(_, a) => hoist(a, tys, vals, room),
        Expr::Bin(_, a, b) => {
            hoist(a, tys, vals, room);
            hoist(b, tys, vals, room);
        }
        Expr::Call(_, args) => args.iter_mut().for_each(|a| hoist(a, tys, vals, room)),
        Expr::Select(c, a, b) => {
            hoist(c, tys, vals, room);
            hoist(a, tys, vals, room);
            hoist(b, tys, vals, room);
        }
        _ => {}
    }
}

fn hoist_stmts(body: &mut [Stmt], tys: &mut Vec<Ty>, vals: &mut Vec<AVal>, room: usize) {
    for s in body {
        match s {
            Stmt::Set(_, e) => hoist(e, tys, vals, room),
            Stmt::If(c, a, b) => {
                hoist(c, tys, vals, room);
                hoist_stmts(a, tys, vals, room);
                hoist_stmts(b, tys, vals, room);
            }
            Stmt::Block(b) => hoist_stmts(b, tys, vals, room),
            Stmt::Return(Ret::Value(es)) => es.iter_mut().for_each(|e| hoist(e, tys, vals, room)),
            Stmt::Exit(_) | Stmt::Return(_) => {}
        }
    }
}

impl Prepared {
    /// Hoists and evaluates `module`'s constant subexpressions.
    pub fn new(mut module: Module) -> Prepared {
        let f = &mut module.predicate;
        let mut tys = f.locals.clone();
        let mut vals = Vec::new();
        // Slots are u16: never hoist past them.
        let room = (Slot::MAX as usize).saturating_sub(tys.len());
        hoist_stmts(&mut f.body, &mut tys, &mut vals, room);
        f.locals = tys;
        let mut locals = initial_locals(f);
        let hoisted = vals.len();
        let first = locals.len() - hoisted;
        for (l, v) in locals[first..].iter_mut().zip(vals) {
            *l = v;
        }
        Prepared {
            body: Classes::default().nodes(&f.body),
            locals,
            hoisted,
        }
    }

    /// How many constant subexpressions were hoisted.
    pub fn hoisted(&self) -> usize {
        self.hoisted
    }

    /// [`eval_bounds`] on this predicate.
    pub fn eval_bounds(&self, b: [f64; 6]) -> BoxVerdict {
        self.eval_in(b, &mut Scratch::default())
    }

    /// [`Prepared::eval_bounds`] of each box in turn, reusing the evaluator's buffers.
    pub fn verdicts<'p>(
        &'p self,
        boxes: impl IntoIterator<Item = [f64; 6]> + 'p,
    ) -> impl Iterator<Item = BoxVerdict> + 'p {
        let mut scratch = Scratch::default();
        boxes
            .into_iter()
            .map(move |b| self.eval_in(b, &mut scratch))
    }

    fn eval_in(&self, b: [f64; 6], scratch: &mut Scratch) -> BoxVerdict {
        match box_params(b) {
            Some(p) => verdict(run(&self.body, &self.locals, &p, scratch)),
            None => BoxVerdict::Unknown,
        }
    }
}
