//! Expressions over abstract values: each IR op and library call mapped to its
//! interval rule, and expressions prepared once to be evaluated over many boxes.

use super::arith::{
    fabs, fadd, fatan2, fatan2_side, fcmp, fcopysign, fdiv, ffmod, fhypot, fmono_exact, fmul, fneg,
    fnorm, fpow, fpyfloordiv, fpymod, fsincos, fsqr, fsqrt, ftan, i_arith, i_cmp_f, i_floordiv,
    i_mod, i_overflow, icmp, straddles_cut, trans_dec, trans_inc, CutSide,
};
use super::domain::{down, up, AbstractValue, BoolInterval, FloatInterval, IntInterval, INF};
use super::{BASIC_ULPS, TRANS_ULPS};
use crate::{mathlib, BinOp, Expr, Fun, Slot, Ty, UnOp};

/// An expression made ready once for many boxes: constants are already abstract values
/// and squares are found, so evaluating it compares no subtrees.
#[derive(Clone, Debug)]
pub(super) enum PreparedExpr {
    Const(AbstractValue),
    Local(Slot),
    Un(UnOp, Box<PreparedExpr>),
    /// `a * a` with both factors the same expression: a square (>= 0), not a product of
    /// two independent factors.
    Sqr(Box<PreparedExpr>),
    Bin(BinOp, Box<PreparedExpr>, Box<PreparedExpr>),
    Call(Fun, Vec<PreparedExpr>),
    Select(Box<PreparedExpr>, Box<PreparedExpr>, Box<PreparedExpr>),
}

impl PreparedExpr {
    pub(super) fn new(e: &Expr) -> PreparedExpr {
        let b = |e: &Expr| Box::new(PreparedExpr::new(e));
        match e {
            Expr::F(v) => PreparedExpr::Const(AbstractValue::F(FloatInterval::point(*v))),
            Expr::I(v) => PreparedExpr::Const(AbstractValue::I(IntInterval { lo: *v, hi: *v })),
            Expr::B(v) => PreparedExpr::Const(AbstractValue::B(BoolInterval::point(*v))),
            Expr::Local(s) => PreparedExpr::Local(*s),
            Expr::Un(op, a) => PreparedExpr::Un(*op, b(a)),
            // `same`, not `==`: `0.0 == -0.0`, but `x + 0.0` and `x + -0.0` differ at -0.0.
            Expr::Bin(BinOp::FMul, x, y) if x.same(y) => PreparedExpr::Sqr(b(x)),
            Expr::Bin(op, x, y) => PreparedExpr::Bin(*op, b(x), b(y)),
            Expr::Call(f, args) => {
                PreparedExpr::Call(*f, args.iter().map(PreparedExpr::new).collect())
            }
            Expr::Select(c, x, y) => PreparedExpr::Select(b(c), b(x), b(y)),
        }
    }
}

/// The set of values `e` takes when the locals range over `locals`.
pub fn expr(e: &Expr, locals: &[AbstractValue]) -> AbstractValue {
    eval_prepared(&PreparedExpr::new(e), locals)
}

/// [`expr`] of an expression made ready with [`PreparedExpr::new`].
pub(super) fn eval_prepared(e: &PreparedExpr, locals: &[AbstractValue]) -> AbstractValue {
    match e {
        PreparedExpr::Const(v) => *v,
        PreparedExpr::Local(s) => locals
            .get(*s as usize)
            .copied()
            .unwrap_or(AbstractValue::F(FloatInterval::TOP)),
        PreparedExpr::Un(op, a) => unop(*op, eval_prepared(a, locals)),
        PreparedExpr::Sqr(a) => AbstractValue::F(fsqr(eval_prepared(a, locals).f())),
        PreparedExpr::Bin(op, a, b) => {
            binop(*op, eval_prepared(a, locals), eval_prepared(b, locals))
        }
        PreparedExpr::Call(f, args) => {
            // The math functions take at most four arguments: no allocation for them.
            const ON_STACK: usize = 4;
            if args.len() <= ON_STACK {
                let mut vals = [AbstractValue::F(FloatInterval::TOP); ON_STACK];
                for (v, a) in vals.iter_mut().zip(args) {
                    *v = eval_prepared(a, locals);
                }
                call(*f, &vals[..args.len()])
            } else {
                let vals: Vec<AbstractValue> =
                    args.iter().map(|a| eval_prepared(a, locals)).collect();
                call(*f, &vals)
            }
        }
        PreparedExpr::Select(c, a, b) => {
            let (c, a, b) = (
                eval_prepared(c, locals).b(),
                eval_prepared(a, locals),
                eval_prepared(b, locals),
            );
            match (c.t, c.f) {
                (true, false) => a,
                (false, true) => b,
                _ => AbstractValue::join(a, b),
            }
        }
    }
}

fn unop(op: UnOp, a: AbstractValue) -> AbstractValue {
    use UnOp::*;
    match op {
        FNeg => AbstractValue::F(fneg(a.f())),
        FAbs => AbstractValue::F(fabs(a.f())),
        FSqrt => AbstractValue::F(fsqrt(a.f())),
        FFloor => AbstractValue::F(fmono_exact(a.f(), f64::floor)),
        FCeil => AbstractValue::F(fmono_exact(a.f(), f64::ceil)),
        FTrunc => AbstractValue::F(fmono_exact(a.f(), f64::trunc)),
        FNearest => AbstractValue::F(fmono_exact(a.f(), f64::round_ties_even)),
        FIsNan => {
            let a = a.f();
            AbstractValue::B(BoolInterval::of(a.nan, !a.empty()))
        }
        FIsInf => {
            let a = a.f();
            let finite = !a.empty() && a.lo < INF && a.hi > -INF;
            AbstractValue::B(BoolInterval::of(a.has_inf(), a.nan || finite))
        }
        FIsFinite => {
            let a = a.f();
            let finite = !a.empty() && a.lo < INF && a.hi > -INF;
            AbstractValue::B(BoolInterval::of(finite, a.nan || a.has_inf()))
        }
        IToF => {
            let a = a.i();
            // Conversion rounds to nearest: monotone.
            AbstractValue::F(FloatInterval::widened(
                a.lo as f64,
                a.hi as f64,
                false,
                BASIC_ULPS,
            ))
        }
        FToI => {
            let a = a.f();
            // `as` saturates and is monotone; NaN gives 0.
            let mut r = if a.empty() {
                IntInterval { lo: 0, hi: 0 }
            } else {
                IntInterval {
                    lo: a.lo as i64,
                    hi: a.hi as i64,
                }
            };
            if a.nan {
                r = IntInterval::join(r, IntInterval { lo: 0, hi: 0 });
            }
            AbstractValue::I(r)
        }
        INeg => {
            let a = a.i();
            AbstractValue::I(IntInterval::from_i128(-(a.hi as i128), -(a.lo as i128)))
        }
        IAbs => {
            let a = a.i();
            if a.lo == i64::MIN {
                AbstractValue::I(IntInterval::TOP)
            } else if a.lo >= 0 {
                AbstractValue::I(a)
            } else if a.hi <= 0 {
                AbstractValue::I(IntInterval {
                    lo: -a.hi,
                    hi: -a.lo,
                })
            } else {
                AbstractValue::I(IntInterval {
                    lo: 0,
                    hi: (-a.lo).max(a.hi),
                })
            }
        }
        BToI => {
            let a = a.b();
            AbstractValue::I(IntInterval {
                lo: if a.f { 0 } else { 1 },
                hi: if a.t { 1 } else { 0 },
            })
        }
        Not => {
            let a = a.b();
            AbstractValue::B(BoolInterval::of(a.f, a.t))
        }
    }
}

fn binop(op: BinOp, a: AbstractValue, b: AbstractValue) -> AbstractValue {
    use BinOp::*;
    match op {
        FAdd => AbstractValue::F(fadd(a.f(), b.f())),
        FSub => AbstractValue::F(fadd(a.f(), fneg(b.f()))),
        FMul => AbstractValue::F(fmul(a.f(), b.f())),
        FDiv => AbstractValue::F(fdiv(a.f(), b.f())),
        FCopysign => AbstractValue::F(fcopysign(a.f(), b.f())),
        FEq | FNe | FLt | FLe | FGt | FGe => AbstractValue::B(fcmp(op, a.f(), b.f())),
        IAdd | ISub | IMul => AbstractValue::I(i_arith(op, a.i(), b.i())),
        IEq | INe | ILt | ILe | IGt | IGe => AbstractValue::B(icmp(op, a.i(), b.i())),
        BAnd => {
            let (a, b) = (a.b(), b.b());
            AbstractValue::B(BoolInterval::of(a.t && b.t, a.f || b.f))
        }
        BOr => {
            let (a, b) = (a.b(), b.b());
            AbstractValue::B(BoolInterval::of(a.t || b.t, a.f && b.f))
        }
        BEq => {
            let (a, b) = (a.b(), b.b());
            AbstractValue::B(BoolInterval::of(
                (a.t && b.t) || (a.f && b.f),
                (a.t && b.f) || (a.f && b.t),
            ))
        }
    }
}

/// The sides of atan2's branch cut the current run takes: the `k`-th call that
/// straddles the cut takes side bit `k` of `bits` while `k < width`, both sides after
/// (see `exec`'s partitioned run). One run at a time per thread.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct CutChoices {
    pub bits: u32,
    pub width: u32,
    /// Straddling calls seen in this run.
    pub seen: u32,
}

std::thread_local! {
    static CUTS: core::cell::Cell<CutChoices> = const {
        core::cell::Cell::new(CutChoices { bits: 0, width: 0, seen: 0 })
    };
}

/// Starts a run that takes the sides in `bits` (the first `width` straddling calls).
pub(super) fn begin_cuts(bits: u32, width: u32) {
    CUTS.with(|c| {
        c.set(CutChoices {
            bits,
            width,
            seen: 0,
        })
    });
}

/// How many straddling calls the run since [`begin_cuts`] made.
pub(super) fn cuts_seen() -> u32 {
    CUTS.with(|c| c.get().seen)
}

fn atan2_in_run(y: FloatInterval, x: FloatInterval) -> FloatInterval {
    if !straddles_cut(y, x) {
        return fatan2(y, x);
    }
    let side = CUTS.with(|c| {
        let mut v = c.get();
        let k = v.seen;
        v.seen += 1;
        c.set(v);
        if k >= v.width {
            CutSide::Both
        } else if v.bits >> k & 1 == 0 {
            CutSide::Upper
        } else {
            CutSide::Lower
        }
    });
    fatan2_side(y, x, side)
}

/// Above this, `mathlib::exp` (musl's algorithm) returns +inf: its first test.
const EXP_OVERFLOW: f64 = 709.782712893384;

fn call(f: Fun, args: &[AbstractValue]) -> AbstractValue {
    let fa = |k: usize| args.get(k).map_or(FloatInterval::TOP, |v| v.f());
    let ia = |k: usize| args.get(k).map_or(IntInterval::TOP, |v| v.i());
    if args.len() != f.signature().0.len() {
        return match f.signature().1 {
            Ty::F64 => AbstractValue::F(FloatInterval::TOP),
            Ty::I64 => AbstractValue::I(IntInterval::TOP),
            Ty::Bool => AbstractValue::B(BoolInterval::TOP),
        };
    }
    let pi = core::f64::consts::PI;
    let r = match f {
        Fun::Exp => {
            let r = trans_inc(fa(0), -INF, INF, mathlib::exp);
            // Past the overflow threshold libm's exp returns +inf exactly (it tests the
            // argument first), so the widening must not pull the lower end below it:
            // `math.exp` there certainly raises OverflowError.
            if !r.empty() && fa(0).lo > EXP_OVERFLOW {
                FloatInterval { lo: INF, ..r }
            } else {
                r
            }
        }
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
            FloatInterval {
                lo: r.lo.max(down(-pi / 2.0, TRANS_ULPS)),
                hi: r.hi.min(up(pi / 2.0, TRANS_ULPS)),
                ..r
            }
        }
        Fun::Atan2 => atan2_in_run(fa(0), fa(1)),
        Fun::Pow => fpow(fa(0), fa(1)),
        Fun::Fmod => ffmod(fa(0), fa(1)),
        Fun::Hypot => fhypot(fa(0), fa(1)),
        Fun::Norm2 | Fun::Norm3 | Fun::Norm4 => {
            let v: Vec<FloatInterval> = (0..args.len()).map(fa).collect();
            fnorm(&v)
        }
        Fun::PyMod => fpymod(fa(0), fa(1)),
        Fun::PyFloorDiv => fpyfloordiv(fa(0), fa(1)),
        Fun::IFloorDiv => return AbstractValue::I(i_floordiv(ia(0), ia(1))),
        Fun::IMod => return AbstractValue::I(i_mod(ia(0), ia(1))),
        Fun::IAddOv => return AbstractValue::B(i_overflow(BinOp::IAdd, ia(0), ia(1))),
        Fun::ISubOv => return AbstractValue::B(i_overflow(BinOp::ISub, ia(0), ia(1))),
        Fun::IMulOv => return AbstractValue::B(i_overflow(BinOp::IMul, ia(0), ia(1))),
        Fun::IDivOv => {
            let (a, b) = (ia(0), ia(1));
            let t = a.contains(i64::MIN) && b.contains(-1);
            let only = a.lo == i64::MIN && a.hi == i64::MIN && b.lo == -1 && b.hi == -1;
            return AbstractValue::B(BoolInterval::of(t, !only));
        }
        Fun::ICmpF => return AbstractValue::I(i_cmp_f(ia(0), fa(1))),
    };
    AbstractValue::F(r)
}
