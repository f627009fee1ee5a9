//! The abstract values: float, int and bool intervals, and the outward rounding steps
//! ([`down`], [`up`]) the interval rules widen their results by.

/// A set of floats: `[lo, hi]` (empty when `lo > hi`) plus NaN when `nan`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FloatInterval {
    /// Lower bound (may be `-inf`).
    pub lo: f64,
    /// Upper bound (may be `+inf`).
    pub hi: f64,
    /// May the value be NaN?
    pub nan: bool,
}

/// A set of ints: `lo..=hi`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct IntInterval {
    /// Lower bound.
    pub lo: i64,
    /// Upper bound.
    pub hi: i64,
}

/// A set of bools: which of True and False may occur.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BoolInterval {
    /// True may occur.
    pub t: bool,
    /// False may occur.
    pub f: bool,
}

/// An abstract value of one of the three types.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AbstractValue {
    /// A float set.
    F(FloatInterval),
    /// An int set.
    I(IntInterval),
    /// A bool set.
    B(BoolInterval),
}

pub(super) const INF: f64 = f64::INFINITY;

pub(super) fn down(v: f64, n: u32) -> f64 {
    if v.is_nan() {
        return -INF;
    }
    let mut v = v;
    for _ in 0..n {
        v = v.next_down();
    }
    v
}

pub(super) fn up(v: f64, n: u32) -> f64 {
    if v.is_nan() {
        return INF;
    }
    let mut v = v;
    for _ in 0..n {
        v = v.next_up();
    }
    v
}

impl FloatInterval {
    /// Every float and NaN.
    pub const TOP: FloatInterval = FloatInterval {
        lo: -INF,
        hi: INF,
        nan: true,
    };
    /// Only NaN.
    pub const NAN: FloatInterval = FloatInterval {
        lo: INF,
        hi: -INF,
        nan: true,
    };

    /// `[lo, hi]` without NaN; NaN bounds give [`FloatInterval::TOP`].
    pub fn new(lo: f64, hi: f64) -> FloatInterval {
        if lo.is_nan() || hi.is_nan() {
            return FloatInterval::TOP;
        }
        FloatInterval { lo, hi, nan: false }
    }
    /// The single value `v` (NaN gives [`FloatInterval::NAN`]).
    pub fn point(v: f64) -> FloatInterval {
        if v.is_nan() {
            FloatInterval::NAN
        } else {
            FloatInterval {
                lo: v,
                hi: v,
                nan: false,
            }
        }
    }
    pub(super) fn empty(&self) -> bool {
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
    pub(super) fn join(a: FloatInterval, b: FloatInterval) -> FloatInterval {
        let nan = a.nan || b.nan;
        if a.empty() {
            return FloatInterval { nan, ..b };
        }
        if b.empty() {
            return FloatInterval { nan, ..a };
        }
        FloatInterval {
            lo: a.lo.min(b.lo),
            hi: a.hi.max(b.hi),
            nan,
        }
    }
    /// Range `[lo, hi]` widened by `n` ulps each side (a NaN bound means unbounded).
    pub(super) fn widened(lo: f64, hi: f64, nan: bool, n: u32) -> FloatInterval {
        FloatInterval {
            lo: down(lo, n),
            hi: up(hi, n),
            nan,
        }
    }
    pub(super) fn has_inf(&self) -> bool {
        !self.empty() && (self.lo == -INF || self.hi == INF)
    }
    pub(super) fn has_zero(&self) -> bool {
        !self.empty() && self.lo <= 0.0 && self.hi >= 0.0
    }
}

impl IntInterval {
    pub(super) const TOP: IntInterval = IntInterval {
        lo: i64::MIN,
        hi: i64::MAX,
    };
    pub(super) fn join(a: IntInterval, b: IntInterval) -> IntInterval {
        IntInterval {
            lo: a.lo.min(b.lo),
            hi: a.hi.max(b.hi),
        }
    }
    /// From an exact i128 range: all of i64 when it may not fit (the op wraps).
    pub(super) fn from_i128(lo: i128, hi: i128) -> IntInterval {
        if lo < i64::MIN as i128 || hi > i64::MAX as i128 {
            IntInterval::TOP
        } else {
            IntInterval {
                lo: lo as i64,
                hi: hi as i64,
            }
        }
    }
    pub(super) fn contains(&self, v: i64) -> bool {
        self.lo <= v && v <= self.hi
    }
}

impl BoolInterval {
    pub(super) const TOP: BoolInterval = BoolInterval { t: true, f: true };
    pub(super) fn of(t: bool, f: bool) -> BoolInterval {
        BoolInterval { t, f }
    }
    pub(super) fn point(v: bool) -> BoolInterval {
        BoolInterval { t: v, f: !v }
    }
}

impl AbstractValue {
    pub(super) fn f(self) -> FloatInterval {
        match self {
            AbstractValue::F(v) => v,
            _ => FloatInterval::TOP,
        }
    }
    pub(super) fn i(self) -> IntInterval {
        match self {
            AbstractValue::I(v) => v,
            _ => IntInterval::TOP,
        }
    }
    pub(super) fn b(self) -> BoolInterval {
        match self {
            AbstractValue::B(v) => v,
            _ => BoolInterval::TOP,
        }
    }
    pub(super) fn join(a: AbstractValue, b: AbstractValue) -> AbstractValue {
        match (a, b) {
            (AbstractValue::F(x), AbstractValue::F(y)) => {
                AbstractValue::F(FloatInterval::join(x, y))
            }
            (AbstractValue::I(x), AbstractValue::I(y)) => AbstractValue::I(IntInterval::join(x, y)),
            (AbstractValue::B(x), AbstractValue::B(y)) => {
                AbstractValue::B(BoolInterval::of(x.t || y.t, x.f || y.f))
            }
            // Ill-typed: the reference evaluator would read a default; anything goes.
            (AbstractValue::F(_), _) => AbstractValue::F(FloatInterval::TOP),
            (AbstractValue::I(_), _) => AbstractValue::I(IntInterval::TOP),
            (AbstractValue::B(_), _) => AbstractValue::B(BoolInterval::TOP),
        }
    }
}
