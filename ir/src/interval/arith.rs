//! The interval rules of the IR's float and int operations, comparisons and library
//! functions: each maps its argument intervals to an interval holding every result.

use super::domain::{down, up, BoolInterval, FloatInterval, IntInterval, INF};
use super::{BASIC_ULPS, TRANS_ULPS};
use crate::{mathlib, BinOp};

/// Above this magnitude or width, `sin`/`cos` give `[-1, 1]` and `tan` everything.
const TRIG_MAX_ARG: f64 = 1.0e6;
const TRIG_MAX_WIDTH: f64 = 1.0;

// ---------- float ops ----------

pub(super) fn fadd(a: FloatInterval, b: FloatInterval) -> FloatInterval {
    let nan = a.nan
        || b.nan
        || (!a.empty()
            && !b.empty()
            && ((a.lo == -INF && b.hi == INF) || (a.hi == INF && b.lo == -INF)));
    if a.empty() || b.empty() {
        return FloatInterval::NAN;
    }
    // Two points whose sum is exact (no rounding error: Knuth's TwoSum) give that point,
    // unwidened: every tier computes it exactly. So `x - 3.0` on the plane x = 3 is
    // exactly zero, and a division by it certainly raises.
    if a.lo == a.hi && b.lo == b.hi && !nan {
        let s = a.lo + b.lo;
        let bv = s - a.lo;
        let err = (a.lo - (s - bv)) + (b.lo - bv);
        if s.is_finite() && err == 0.0 {
            return FloatInterval { lo: s, hi: s, nan };
        }
    }
    FloatInterval::widened(a.lo + b.lo, a.hi + b.hi, nan, BASIC_ULPS)
}

pub(super) fn fneg(a: FloatInterval) -> FloatInterval {
    FloatInterval {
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

pub(super) fn fmul(a: FloatInterval, b: FloatInterval) -> FloatInterval {
    if a.empty() || b.empty() {
        return FloatInterval::NAN;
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
    FloatInterval::widened(lo, hi, nan, BASIC_ULPS)
}

pub(super) fn fsqr(a: FloatInterval) -> FloatInterval {
    if a.empty() {
        return FloatInterval::NAN;
    }
    let (m, n) = (a.lo.abs(), a.hi.abs());
    let hi = m.max(n);
    let lo = if a.has_zero() { 0.0 } else { m.min(n) };
    FloatInterval {
        lo: down(lo * lo, BASIC_ULPS).max(0.0),
        hi: up(hi * hi, BASIC_ULPS),
        nan: a.nan,
    }
}

pub(super) fn fdiv(a: FloatInterval, b: FloatInterval) -> FloatInterval {
    if a.empty() || b.empty() {
        return FloatInterval::NAN;
    }
    if b.has_zero() {
        return FloatInterval::TOP;
    }
    let c = [a.lo / b.lo, a.lo / b.hi, a.hi / b.lo, a.hi / b.hi];
    if c.iter().any(|v| v.is_nan()) {
        return FloatInterval::TOP;
    }
    let lo = c.iter().copied().fold(INF, f64::min);
    let hi = c.iter().copied().fold(-INF, f64::max);
    FloatInterval::widened(lo, hi, a.nan || b.nan, BASIC_ULPS)
}

pub(super) fn fabs(a: FloatInterval) -> FloatInterval {
    if a.empty() {
        return a;
    }
    if a.lo >= 0.0 {
        a
    } else if a.hi <= 0.0 {
        fneg(a)
    } else {
        FloatInterval {
            lo: 0.0,
            hi: (-a.lo).max(a.hi),
            nan: a.nan,
        }
    }
}

pub(super) fn fcopysign(a: FloatInterval, b: FloatInterval) -> FloatInterval {
    let m = fabs(a);
    // Zeros and NaNs carry a sign the interval does not track: take both.
    if !b.nan && !b.empty() && b.lo > 0.0 {
        m
    } else if !b.nan && !b.empty() && b.hi < 0.0 {
        fneg(m)
    } else {
        FloatInterval::join(m, fneg(m))
    }
}

/// A monotone nondecreasing exact op (floor, ceil, trunc, nearest) on the range.
pub(super) fn fmono_exact(a: FloatInterval, f: fn(f64) -> f64) -> FloatInterval {
    if a.empty() {
        return a;
    }
    FloatInterval {
        lo: f(a.lo),
        hi: f(a.hi),
        nan: a.nan,
    }
}

pub(super) fn fsqrt(a: FloatInterval) -> FloatInterval {
    let nan = a.nan || (!a.empty() && a.lo < 0.0);
    if a.empty() || a.hi < 0.0 {
        return FloatInterval {
            nan,
            ..FloatInterval::NAN
        };
    }
    let lo = a.lo.max(0.0);
    FloatInterval {
        lo: down(lo.sqrt(), BASIC_ULPS).max(0.0),
        hi: up(a.hi.sqrt(), BASIC_ULPS),
        nan,
    }
}

/// A monotone nondecreasing libm function on the part of `a` in `[dlo, dhi]`;
/// NaN when `a` leaves the domain.
pub(super) fn trans_inc(a: FloatInterval, dlo: f64, dhi: f64, f: fn(f64) -> f64) -> FloatInterval {
    let nan = a.nan || (!a.empty() && (a.lo < dlo || a.hi > dhi));
    let (lo, hi) = (a.lo.max(dlo), a.hi.min(dhi));
    if a.empty() || lo > hi {
        return FloatInterval {
            nan,
            ..FloatInterval::NAN
        };
    }
    FloatInterval::widened(f(lo), f(hi), nan, TRANS_ULPS)
}

pub(super) fn trans_dec(a: FloatInterval, dlo: f64, dhi: f64, f: fn(f64) -> f64) -> FloatInterval {
    let nan = a.nan || (!a.empty() && (a.lo < dlo || a.hi > dhi));
    let (lo, hi) = (a.lo.max(dlo), a.hi.min(dhi));
    if a.empty() || lo > hi {
        return FloatInterval {
            nan,
            ..FloatInterval::NAN
        };
    }
    FloatInterval::widened(f(hi), f(lo), nan, TRANS_ULPS)
}

/// `sin` (`shift` = 0) or `cos` (`shift` = pi/2, as cos x = sin(x + pi/2)).
/// Critical points of sin: pi/2 + k pi, a maximum for even k, a minimum for odd k.
pub(super) fn fsincos(a: FloatInterval, cos: bool) -> FloatInterval {
    if a.empty() {
        return a;
    }
    let nan = a.nan || a.has_inf();
    if !(a.lo.abs() <= TRIG_MAX_ARG && a.hi.abs() <= TRIG_MAX_ARG) || a.hi - a.lo > TRIG_MAX_WIDTH {
        return FloatInterval {
            lo: -1.0,
            hi: 1.0,
            nan,
        };
    }
    let f = if cos { mathlib::cos } else { mathlib::sin };
    let (fl, fh) = (f(a.lo), f(a.hi));
    let mut r = FloatInterval::widened(fl.min(fh), fl.max(fh), nan, TRANS_ULPS);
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
        r = FloatInterval::join(r, FloatInterval::point(v));
    }
    r
}

pub(super) fn ftan(a: FloatInterval) -> FloatInterval {
    if a.empty() {
        return a;
    }
    if !(a.lo.abs() <= TRIG_MAX_ARG && a.hi.abs() <= TRIG_MAX_ARG) || a.hi - a.lo > TRIG_MAX_WIDTH {
        return FloatInterval::TOP;
    }
    let pi = core::f64::consts::PI;
    let off = core::f64::consts::FRAC_PI_2;
    let k0 = ((a.lo - off) / pi - 1e-6).ceil() as i64;
    let k1 = ((a.hi - off) / pi + 1e-6).floor() as i64;
    if k0 <= k1 {
        return FloatInterval::TOP; // a pole may be inside
    }
    FloatInterval::widened(mathlib::tan(a.lo), mathlib::tan(a.hi), a.nan, TRANS_ULPS)
}

/// Which side of atan2's branch cut a straddling call takes in the current run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum CutSide {
    /// Both: the whole `[-pi, pi]`.
    Both,
    /// The points with `y >= +0` (angles up to `pi`).
    Upper,
    /// The points with `y <= -0` (angles down to `-pi`).
    Lower,
}

/// Does `atan2(y, x)` over these intervals straddle the branch cut (the negative x axis,
/// where `+0.0` and `-0.0` in `y` give `pi` and `-pi`)?
pub(super) fn straddles_cut(y: FloatInterval, x: FloatInterval) -> bool {
    !(y.empty() || x.empty() || x.lo > 0.0 || y.lo > 0.0 || y.hi < 0.0)
}

/// [`fatan2`] over the part of the box on one side of the cut: the closed half-plane
/// `y >= +0` or `y <= -0` (a zero `x` taken as possibly `-0.0`), where atan2 is
/// monotone along each axis, so the corners bound it.
pub(super) fn fatan2_side(y: FloatInterval, x: FloatInterval, side: CutSide) -> FloatInterval {
    if side == CutSide::Both || !straddles_cut(y, x) {
        return fatan2(y, x);
    }
    let (ylo, yhi) = match side {
        CutSide::Upper => (0.0, y.hi),
        _ => (y.lo, -0.0),
    };
    // The corners, and both signed zeros where x may be zero (the interval does not
    // track a zero's sign; their values are values of points of the box, so adding
    // them can only widen the bound, never lose a point).
    let mut xs = [x.lo, x.hi, x.lo, x.hi];
    if x.lo <= 0.0 && 0.0 <= x.hi {
        xs[2] = 0.0;
        xs[3] = -0.0;
    }
    let (mut lo, mut hi) = (INF, -INF);
    for yv in [ylo, yhi] {
        for xv in xs {
            let v = mathlib::atan2(yv, xv);
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    FloatInterval::widened(lo, hi, y.nan || x.nan, TRANS_ULPS)
}

pub(super) fn fatan2(y: FloatInterval, x: FloatInterval) -> FloatInterval {
    let nan = y.nan || x.nan;
    if y.empty() || x.empty() {
        return FloatInterval {
            nan: true,
            ..FloatInterval::NAN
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
        FloatInterval::widened(lo, hi, nan, TRANS_ULPS)
    } else {
        FloatInterval::widened(-pi, pi, nan, TRANS_ULPS)
    }
}

pub(super) fn fpow(a: FloatInterval, b: FloatInterval) -> FloatInterval {
    if a.empty() || b.empty() {
        return FloatInterval::TOP;
    }
    let nan = a.nan || b.nan;
    let finite = a.lo.is_finite() && a.hi.is_finite() && b.lo.is_finite() && b.hi.is_finite();
    if a.lo > 0.0 {
        if !finite {
            return FloatInterval {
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
        let r = FloatInterval::widened(lo, hi, nan, TRANS_ULPS);
        return FloatInterval {
            lo: r.lo.max(0.0),
            ..r
        };
    }
    // A fixed small integer exponent over any base: x^n is monotone on each side of 0.
    if b.lo == b.hi && b.lo.fract() == 0.0 && b.lo.abs() <= 64.0 && finite {
        let n = b.lo;
        if n == 0.0 {
            // x ** 0 is 1 for every x (NaN too); a NaN exponent gives NaN (1 ** nan is 1).
            return FloatInterval {
                lo: 1.0,
                hi: 1.0,
                nan: b.nan,
            };
        }
        if n < 0.0 && a.has_zero() {
            return FloatInterval::TOP;
        }
        let (pl, ph) = (mathlib::pow(a.lo, n), mathlib::pow(a.hi, n));
        let mut lo = pl.min(ph);
        let mut hi = pl.max(ph);
        if a.has_zero() {
            // Even n: minimum 0 at 0; odd n: monotone, the ends suffice.
            lo = lo.min(0.0);
            hi = hi.max(0.0);
        }
        return FloatInterval::widened(lo, hi, nan, TRANS_ULPS);
    }
    FloatInterval::TOP
}

pub(super) fn ffmod(a: FloatInterval, b: FloatInterval) -> FloatInterval {
    if a.empty() || b.empty() || b.has_zero() || b.nan {
        return FloatInterval::TOP;
    }
    let nan = a.nan || a.has_inf();
    let m = b.lo.abs().max(b.hi.abs());
    let mmin = b.lo.abs().min(b.hi.abs());
    let (lo, hi) = (a.lo, a.hi);
    if lo > -mmin && hi < mmin {
        return a; // |x| < |y|: fmod is the identity (fmod is exact)
    }
    let r = if lo >= 0.0 {
        FloatInterval::new(0.0, hi.min(m))
    } else if hi <= 0.0 {
        FloatInterval::new(lo.max(-m), 0.0)
    } else {
        FloatInterval::new(lo.max(-m), hi.min(m))
    };
    FloatInterval { nan, ..r }
}

pub(super) fn fpymod(a: FloatInterval, b: FloatInterval) -> FloatInterval {
    if a.empty() || b.empty() || b.has_zero() || b.nan {
        return FloatInterval::TOP;
    }
    let nan = a.nan || a.has_inf();
    // A fixed divisor and a dividend within one period: Python's `%` is non-decreasing
    // there (fmod is exact, and adding the divisor rounds monotonically), so the ends
    // bound it; a wrap shows as the ends' results out of order (e.g. an angle range
    // [3 pi - e, 3 pi] % 2 pi, after atan2 and `+ 2 pi`).
    if b.lo == b.hi && a.lo.is_finite() && a.hi.is_finite() && a.hi - a.lo < b.lo.abs() {
        let (lo, hi) = (mathlib::py_mod(a.lo, b.lo), mathlib::py_mod(a.hi, b.lo));
        if lo <= hi && lo.is_finite() && hi.is_finite() {
            return FloatInterval::widened(lo, hi, nan, BASIC_ULPS);
        }
    }
    // The result takes the divisor's sign; `m + y` rounds, so |r| <= |y| inclusive.
    if b.lo > 0.0 {
        if !a.empty() && a.lo >= 0.0 && a.hi < b.lo {
            return a;
        }
        FloatInterval {
            lo: 0.0,
            hi: b.hi,
            nan,
        }
    } else {
        if !a.empty() && a.hi <= 0.0 && a.lo > b.hi {
            return a;
        }
        FloatInterval {
            lo: b.lo,
            hi: 0.0,
            nan,
        }
    }
}

pub(super) fn fpyfloordiv(a: FloatInterval, b: FloatInterval) -> FloatInterval {
    if a.empty() || b.empty() || b.has_zero() || b.nan {
        return FloatInterval::TOP;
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
    FloatInterval {
        lo: down(lo, n),
        hi: up(hi, n),
        nan: nan || q.nan,
    }
}

pub(super) fn fnorm(args: &[FloatInterval]) -> FloatInterval {
    let mut lo = [0.0f64; 4];
    let mut hi = [0.0f64; 4];
    let mut nan = false;
    let n = args.len().min(4);
    for i in 0..n {
        let a = fabs(args[i]);
        nan |= a.nan;
        if a.empty() {
            return FloatInterval {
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
    let r = FloatInterval::widened(l, h, nan, TRANS_ULPS);
    FloatInterval {
        lo: r.lo.max(0.0),
        ..r
    }
}

pub(super) fn fhypot(a: FloatInterval, b: FloatInterval) -> FloatInterval {
    let (a, b) = (fabs(a), fabs(b));
    if a.empty() || b.empty() {
        return FloatInterval {
            lo: 0.0,
            hi: INF,
            nan: true,
        };
    }
    let r = FloatInterval::widened(
        mathlib::hypot(a.lo, b.lo),
        mathlib::hypot(a.hi, b.hi),
        a.nan || b.nan,
        TRANS_ULPS,
    );
    FloatInterval {
        lo: r.lo.max(0.0),
        ..r
    }
}

// ---------- comparisons ----------

pub(super) fn fcmp(op: BinOp, a: FloatInterval, b: FloatInterval) -> BoolInterval {
    let any_nan = a.nan || b.nan;
    if a.empty() || b.empty() {
        // Only NaN on a side: every ordered comparison is False, != is True.
        return if op == BinOp::FNe {
            BoolInterval::point(true)
        } else {
            BoolInterval::point(false)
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
        BoolInterval::of(t, f)
    } else {
        BoolInterval::of(t, f || any_nan)
    }
}

pub(super) fn icmp(op: BinOp, a: IntInterval, b: IntInterval) -> BoolInterval {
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
    BoolInterval::of(t, f)
}

// ---------- int helpers ----------

pub(super) fn i_arith(op: BinOp, a: IntInterval, b: IntInterval) -> IntInterval {
    let (al, ah, bl, bh) = (a.lo as i128, a.hi as i128, b.lo as i128, b.hi as i128);
    match op {
        BinOp::IAdd => IntInterval::from_i128(al + bl, ah + bh),
        BinOp::ISub => IntInterval::from_i128(al - bh, ah - bl),
        _ => {
            let c = [al * bl, al * bh, ah * bl, ah * bh];
            IntInterval::from_i128(*c.iter().min().unwrap(), *c.iter().max().unwrap())
        }
    }
}

/// Whether the exact i128 result range of `op` may / may not leave i64.
pub(super) fn i_overflow(op: BinOp, a: IntInterval, b: IntInterval) -> BoolInterval {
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
    BoolInterval::of(lo < mn || hi > mx, hi >= mn && lo <= mx)
}

pub(super) fn i_floordiv(a: IntInterval, b: IntInterval) -> IntInterval {
    let mut r: Option<IntInterval> = None;
    let mut add = |v: IntInterval| r = Some(r.map_or(v, |w| IntInterval::join(w, v)));
    if b.contains(0) {
        add(IntInterval { lo: 0, hi: 0 }); // the reference evaluator gives 0 (the lowering raised)
    }
    if a.lo == i64::MIN && b.contains(-1) {
        return IntInterval::TOP; // MIN // -1 wraps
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
            add(IntInterval {
                lo: *c.iter().min().unwrap(),
                hi: *c.iter().max().unwrap(),
            });
        }
    }
    r.unwrap_or(IntInterval::TOP)
}

pub(super) fn i_mod(a: IntInterval, b: IntInterval) -> IntInterval {
    if a.lo == a.hi && b.lo == b.hi {
        return IntInterval {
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
    IntInterval { lo, hi }
}

pub(super) fn i_cmp_f(i: IntInterval, f: FloatInterval) -> IntInterval {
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
    let mut r: Option<IntInterval> = None;
    for (k, &on) in codes.iter().enumerate() {
        if on {
            let v = IntInterval {
                lo: vals[k],
                hi: vals[k],
            };
            r = Some(r.map_or(v, |w| IntInterval::join(w, v)));
        }
    }
    r.unwrap_or(IntInterval { lo: -1, hi: 2 })
}
