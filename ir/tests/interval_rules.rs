//! Every interval rule of `stpr_ir::interval` against CPython.
//!
//! For each op the interval evaluator handles (every `Fun`, `UnOp` and `BinOp`, and
//! selects) and each combination of endpoint classes of its argument intervals
//! (-inf, negative, -0.0, +0.0, positive, +inf, with and without the NaN flag, plus the
//! op's own special values: pow's integer exponents, trig's critical points, exp's
//! overflow threshold, ...), the op is evaluated over the intervals with
//! [`interval::expr`], then on every combination of representative points of those
//! intervals (the ends, both zeros when inside, a few interior values, NaN of both
//! signs when flagged) by the point evaluator and by `python3`, run once on a data file
//! of all the point tuples. The interval result must contain:
//! * the point evaluator's value (what the compiled tier computes, and what the
//!   lowering's raise checks read);
//! * CPython's value, when CPython returns one (NaN by the `nan` flag, bools by the
//!   BoolInterval set);
//! * when CPython raises (or returns a complex number): the box must be able to raise.
//!   IR ops never raise: the lowering puts an explicit check before or after each op
//!   (`if cond: return Raise(kind)`), and the interval evaluator treats a `Raise` it
//!   may reach as an error point (the box is Unknown). So "may raise" is "the check's
//!   condition, evaluated over the intervals, may be True". Each op here carries the
//!   check the lowering emits for it (`lower/src/func/arithmetic.rs` for operators,
//!   `lower/src/builtins.rs` and `builtins/math.rs` for functions), over the argument
//!   intervals and the op's interval result.
//!
//! Where CPython's value differs from the point evaluator's (libm against glibc, or a
//! lowering check that fires where CPython returns a value), the table prints it: that
//! is a point-semantics question, not an interval rule's; it fails only an interval
//! check if the interval misses either value.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::process::Command;

use stpr_ir::eval::{self, Val};
use stpr_ir::interval::{self, AbstractValue, BoolInterval, FloatInterval, IntInterval};
use stpr_ir::{BinOp, Expr, Fun, Ty, UnOp};
// splitmix64: a fixed seed, so every run checks the same boxes.
use stpr_testkit::rng::SplitMix64 as Rng;

// ---------- expressions ----------

fn l(s: u16) -> Expr {
    Expr::Local(s)
}
fn f(v: f64) -> Expr {
    Expr::F(v)
}
fn i(v: i64) -> Expr {
    Expr::I(v)
}
fn bin(op: BinOp, a: Expr, b: Expr) -> Expr {
    Expr::Bin(op, Box::new(a), Box::new(b))
}
fn un(op: UnOp, a: Expr) -> Expr {
    Expr::Un(op, Box::new(a))
}
fn call(fun: Fun, a: Vec<Expr>) -> Expr {
    Expr::Call(fun, a)
}
fn and(a: Expr, b: Expr) -> Expr {
    bin(BinOp::BAnd, a, b)
}
fn or(a: Expr, b: Expr) -> Expr {
    bin(BinOp::BOr, a, b)
}
fn not(a: Expr) -> Expr {
    un(UnOp::Not, a)
}
fn finite(a: Expr) -> Expr {
    un(UnOp::FIsFinite, a)
}

// ---------- the table ----------

const INF: f64 = f64::INFINITY;
const MAX: f64 = f64::MAX;
const TINY: f64 = 5e-324;
const TWO63: f64 = 9_223_372_036_854_775_808.0;
const TWO53: f64 = 9_007_199_254_740_992.0;

/// Endpoint values of a float argument, in order (-0.0 before 0.0): every pair
/// `lo <= hi` of them is an interval, with and without NaN; NaN alone is one more.
const BASE_F: &[f64] = &[
    -INF, -1e308, -2.5, -1.0, -0.5, -TINY, -0.0, 0.0, TINY, 0.5, 1.0, 2.5, 1e308, INF,
];
/// The endpoint classes alone, for ops of three or more arguments and selects.
const CLASS_F: &[f64] = &[-INF, -2.5, -0.0, 0.0, 1.0, INF];
/// Interior points a float interval is sampled at when they lie strictly inside.
const INTERIOR_F: &[f64] = &[
    -MAX, -1e300, -1e16, -3.0, -2.0, -1.5, -1.0, -0.75, -0.5, -1e-300, 1e-300, 0.5, 0.75, 1.0, 1.5,
    2.0, 3.0, 1e16, 1e300, MAX,
];
const MIN_I: i64 = i64::MIN;
const MAX_I: i64 = i64::MAX;
const BASE_I: &[i64] = &[
    MIN_I,
    MIN_I + 1,
    -(1 << 53) - 1,
    -7,
    -3,
    -1,
    0,
    1,
    2,
    3,
    7,
    (1 << 53) + 1,
    1 << 62,
    MAX_I - 1,
    MAX_I,
];
const INTERIOR_I: &[i64] = &[
    MIN_I / 2,
    -3037000500,
    -(1 << 32),
    -100,
    -2,
    -1,
    0,
    1,
    2,
    100,
    1 << 32,
    3037000499,
    3037000500,
    MAX_I / 2,
];

#[derive(Clone)]
enum Ends {
    /// Float intervals from these endpoints (plus the op's extra ones).
    F(Vec<f64>),
    I(Vec<i64>),
    /// {True}, {False}, {True, False}. (The empty set has no point to check.)
    B,
    /// These float intervals only.
    FSet(Vec<FloatInterval>),
}

struct Op {
    name: &'static str,
    e: Expr,
    /// The Python operation the IR op stands for, over `a, b, c, d`.
    py: &'static str,
    /// The lowering's raise check: over the arguments (slots `0..n`) and the op's
    /// result (slot `n`).
    guard: Option<Expr>,
    ends: Vec<Ends>,
    /// Extra interior sample values.
    interior: Vec<f64>,
    /// Interior samples per interval (at most).
    k: usize,
    /// Points outside the op's documented domain, where the lowering's check always
    /// raises before the op runs: the op is not evaluated there (the check must fire).
    outside: Option<fn(&[Val]) -> bool>,
}

fn with(base: &[f64], extra: &[f64]) -> Vec<f64> {
    let mut v: Vec<f64> = base.iter().chain(extra).copied().collect();
    // Total order puts -0.0 before 0.0.
    v.sort_by(|a, b| a.total_cmp(b));
    v.dedup_by(|a, b| a.to_bits() == b.to_bits());
    v
}

fn fends(extra: &[f64]) -> Ends {
    Ends::F(with(BASE_F, extra))
}

fn iends() -> Ends {
    Ends::I(BASE_I.to_vec())
}

fn op(name: &'static str, e: Expr, py: &'static str, guard: Option<Expr>, ends: Vec<Ends>) -> Op {
    let k = match ends.len() {
        1 => 12,
        2 => 4,
        _ => 2,
    };
    Op {
        name,
        e,
        py,
        guard,
        ends,
        interior: Vec::new(),
        k,
        outside: None,
    }
}

impl Op {
    fn interior(mut self, v: &[f64]) -> Op {
        self.interior.extend_from_slice(v);
        self
    }
}

fn table() -> Vec<Op> {
    use BinOp::*;
    use UnOp::*;
    let pi = std::f64::consts::PI;
    let h = std::f64::consts::FRAC_PI_2;
    let (a, b, r1, r2) = (l(0), l(1), l(1), l(2));
    let f1 = || vec![fends(&[])];
    let f2 = || vec![fends(&[]), fends(&[])];
    let zero_b = || bin(FEq, l(1), f(0.0));
    let mut t = Vec::new();

    // Float unary ops.
    t.push(op("FNeg", un(FNeg, a.clone()), "-a", None, f1()));
    t.push(op("FAbs", un(FAbs, a.clone()), "abs(a)", None, f1()));
    t.push(op(
        "FSqrt",
        un(FSqrt, a.clone()),
        "math.sqrt(a)",
        Some(bin(FLt, a.clone(), f(0.0))),
        f1(),
    ));
    // math.floor & co. return ints; float() of them is exact. The lowering's to_int
    // checks NaN (ValueError) and inf (OverflowError) first.
    let rounding = [
        -3.5,
        -2.5,
        -1.5,
        0.49999999999999994,
        1.5,
        2.5,
        3.5,
        2251799813685248.5,
    ];
    let to_int_guard = || Some(or(un(FIsNan, a.clone()), un(FIsInf, a.clone())));
    for (name, o, py) in [
        ("FFloor", FFloor, "float(math.floor(a))"),
        ("FCeil", FCeil, "float(math.ceil(a))"),
        ("FTrunc", FTrunc, "float(math.trunc(a))"),
        ("FNearest", FNearest, "float(round(a))"),
    ] {
        t.push(
            op(
                name,
                un(o, a.clone()),
                py,
                to_int_guard(),
                vec![fends(&[-1.5, 1.5, 3.5])],
            )
            .interior(&rounding)
            .interior(&[4503599627370497.0, -4503599627370497.0]),
        );
    }
    t.push(op(
        "FIsNan",
        un(FIsNan, a.clone()),
        "math.isnan(a)",
        None,
        f1(),
    ));
    t.push(op(
        "FIsInf",
        un(FIsInf, a.clone()),
        "math.isinf(a)",
        None,
        f1(),
    ));
    t.push(op(
        "FIsFinite",
        un(FIsFinite, a.clone()),
        "math.isfinite(a)",
        None,
        f1(),
    ));
    // int(x): to_int with trunc, then the range check on the truncated value.
    let big = |e: Expr| or(bin(FGe, e.clone(), f(TWO63)), bin(FLt, e, f(-TWO63)));
    t.push(
        op(
            "FToI",
            un(FToI, a.clone()),
            "int(a)",
            Some(or(
                or(un(FIsNan, a.clone()), un(FIsInf, a.clone())),
                big(un(FTrunc, a.clone())),
            )),
            vec![fends(&[
                -TWO63,
                -9223372036854774784.0,
                -TWO53,
                TWO53,
                9223372036854774784.0,
                TWO63,
            ])],
        )
        .interior(&[-1e19, -9.2e18, 9.2e18, 1e19, -0.99, 0.99]),
    );

    // Transcendentals: math.* of CPython (glibc), modelled by musl's libm.
    t.push(
        op(
            "Exp",
            call(Fun::Exp, vec![a.clone()]),
            "math.exp(a)",
            Some(and(un(FIsInf, r1.clone()), finite(a.clone()))),
            vec![fends(&[
                -745.2,
                -708.0,
                709.0,
                709.782712893384,
                709.7827128933841,
                710.0,
            ])],
        )
        .interior(&[-1000.0, -745.1, 100.0, 709.5, 720.0]),
    );
    for (name, fun, py) in [
        ("Log", Fun::Log, "math.log(a)"),
        ("Log2", Fun::Log2, "math.log2(a)"),
        ("Log10", Fun::Log10, "math.log10(a)"),
    ] {
        t.push(
            op(
                name,
                call(fun, vec![a.clone()]),
                py,
                Some(bin(FLe, a.clone(), f(0.0))),
                vec![fends(&[2.0, 10.0])],
            )
            .interior(&[1e-5, 10.0, 1024.0]),
        );
    }
    let trig_ends = [
        1.5, h, 1.6, 3.1, pi, 3.2, 4.7, 4.75, -h, -1.6, 999999.5, 1e6, 1000000.5, 1e22,
        // Around the floats nearest pi/2 + k pi (a minimum of sin, a pole of tan) and
        // k pi (a minimum of cos) for k = 318309, near the largest argument the
        // critical points are looked for at.
        999998.5, 999999.0, 999997.0, 999997.5,
    ];
    let trig_inner = [
        h,
        pi,
        1.5 * pi,
        2.0 * pi,
        -h,
        -pi,
        1e-8,
        1000000.25,
        999998.7867678403,
        999997.2159715135,
    ];
    for (name, fun, py) in [
        ("Sin", Fun::Sin, "math.sin(a)"),
        ("Cos", Fun::Cos, "math.cos(a)"),
        ("Tan", Fun::Tan, "math.tan(a)"),
    ] {
        t.push(
            op(
                name,
                call(fun, vec![a.clone()]),
                py,
                Some(un(FIsInf, a.clone())),
                vec![fends(&trig_ends)],
            )
            .interior(&trig_inner),
        );
    }
    let asin_ends = [-1.0000000000000002, -0.9, 0.9, 1.0000000000000002, 2.0];
    for (name, fun, py) in [
        ("Asin", Fun::Asin, "math.asin(a)"),
        ("Acos", Fun::Acos, "math.acos(a)"),
    ] {
        t.push(
            op(
                name,
                call(fun, vec![a.clone()]),
                py,
                Some(bin(FGt, un(FAbs, a.clone()), f(1.0))),
                vec![fends(&asin_ends)],
            )
            .interior(&[-0.99, 0.99, 0.25]),
        );
    }
    t.push(op(
        "Atan",
        call(Fun::Atan, vec![a.clone()]),
        "math.atan(a)",
        None,
        f1(),
    ));
    t.push(op(
        "Atan2",
        call(Fun::Atan2, vec![a.clone(), b.clone()]),
        "math.atan2(a, b)",
        None,
        f2(),
    ));

    // pow: bases and exponents of every class, integer exponents odd and even.
    let pow_base = || fends(&[-10.0, -2.0, 2.0, 10.0]);
    let pow_exp = || {
        Ends::F(with(
            &[
                -INF, -1e308, -65.0, -64.0, -3.0, -2.0, -1.0, -0.5, -0.0, 0.0, 0.5, 1.0, 2.0, 3.0,
                64.0, 65.0, 1e308, INF,
            ],
            &[],
        ))
    };
    let pow_inner = [-64.5, -0.25, 0.25, 4.0, 63.0, 1e-300];
    let pow = || call(Fun::Pow, vec![a.clone(), b.clone()]);
    // math.pow (math_pow): from finite operands, a NaN or infinite result raises.
    t.push(
        op(
            "Pow(math.pow)",
            pow(),
            "math.pow(a, b)",
            Some(and(
                and(finite(a.clone()), finite(b.clone())),
                or(un(FIsNan, r2.clone()), un(FIsInf, r2.clone())),
            )),
            vec![pow_base(), pow_exp()],
        )
        .interior(&pow_inner),
    );
    // `**` (float_pow): 0.0 ** negative finite raises, negative ** non-integer is a
    // complex number (the lowering's `cplx`), an infinite result from finite operands
    // raises (for a complex result too).
    t.push(
        op(
            "Pow(**)",
            pow(),
            "a ** b",
            Some(or(
                or(
                    and(
                        bin(FEq, a.clone(), f(0.0)),
                        and(bin(FLt, b.clone(), f(0.0)), finite(b.clone())),
                    ),
                    and(
                        and(bin(FLt, a.clone(), f(0.0)), finite(a.clone())),
                        and(
                            finite(b.clone()),
                            bin(FNe, b.clone(), un(FFloor, b.clone())),
                        ),
                    ),
                ),
                and(
                    un(FIsInf, r2.clone()),
                    and(finite(a.clone()), finite(b.clone())),
                ),
            )),
            vec![pow_base(), pow_exp()],
        )
        .interior(&pow_inner),
    );
    t.push(
        op(
            "Fmod",
            call(Fun::Fmod, vec![a.clone(), b.clone()]),
            "math.fmod(a, b)",
            Some(and(
                or(zero_b(), un(FIsInf, a.clone())),
                and(not(un(FIsNan, a.clone())), not(un(FIsNan, b.clone()))),
            )),
            vec![fends(&[3.0, -3.0]), fends(&[3.0, -3.0])],
        )
        .interior(&[5.5, -5.5, 7.0]),
    );
    t.push(
        op(
            "PyMod",
            call(Fun::PyMod, vec![a.clone(), b.clone()]),
            "a % b",
            Some(zero_b()),
            vec![fends(&[3.0, -3.0]), fends(&[3.0, -3.0])],
        )
        .interior(&[5.5, -5.5, 7.0]),
    );
    t.push(
        op(
            "PyFloorDiv",
            call(Fun::PyFloorDiv, vec![a.clone(), b.clone()]),
            "a // b",
            Some(zero_b()),
            vec![fends(&[3.0, -3.0]), fends(&[3.0, -3.0])],
        )
        .interior(&[5.5, -5.5, 7.0, 1e300]),
    );
    t.push(op(
        "Hypot",
        call(Fun::Hypot, vec![a.clone(), b.clone()]),
        "c_hypot(a, b)",
        None,
        f2(),
    ));
    t.push(op(
        "Norm2",
        call(Fun::Norm2, vec![a.clone(), b.clone()]),
        "math.hypot(a, b)",
        None,
        f2(),
    ));
    let few = || {
        Ends::FSet(vec![
            FloatInterval::point(0.0),
            FloatInterval::new(-1.0, 2.0),
            FloatInterval::point(1e308),
            FloatInterval::TOP,
            FloatInterval::NAN,
        ])
    };
    let class = || Ends::F(CLASS_F.to_vec());
    t.push(op(
        "Norm3",
        call(Fun::Norm3, vec![a.clone(), b.clone(), l(2)]),
        "math.hypot(a, b, c)",
        None,
        vec![class(), class(), class()],
    ));
    t.push(op(
        "Norm4",
        call(Fun::Norm4, vec![a.clone(), b.clone(), l(2), l(3)]),
        "math.hypot(a, b, c, d)",
        None,
        vec![class(), class(), few(), few()],
    ));

    // Float binary ops.
    for (name, o, py) in [
        ("FAdd", FAdd, "a + b"),
        ("FSub", FSub, "a - b"),
        ("FMul", FMul, "a * b"),
        ("FCopysign", FCopysign, "math.copysign(a, b)"),
        ("FEq", FEq, "a == b"),
        ("FNe", FNe, "a != b"),
        ("FLt", FLt, "a < b"),
        ("FLe", FLe, "a <= b"),
        ("FGt", FGt, "a > b"),
        ("FGe", FGe, "a >= b"),
    ] {
        t.push(op(name, bin(o, a.clone(), b.clone()), py, None, f2()));
    }
    t.push(op(
        "FDiv",
        bin(FDiv, a.clone(), b.clone()),
        "a / b",
        Some(zero_b()),
        f2(),
    ));
    // `x * x` of one expression is a square to the evaluator, not a product.
    t.push(op(
        "FMul(x, x)",
        bin(FMul, a.clone(), a.clone()),
        "a * a",
        None,
        f1(),
    ));

    // Ints: Python's exact ints; a result outside i64 is the lowering's IntOverflow.
    let i1 = || vec![iends()];
    let i2 = || vec![iends(), iends()];
    t.push(op("IToF", un(IToF, a.clone()), "float(a)", None, i1()));
    t.push(op(
        "INeg",
        un(INeg, a.clone()),
        "-a",
        Some(bin(IEq, a.clone(), i(MIN_I))),
        i1(),
    ));
    t.push(op(
        "IAbs",
        un(IAbs, a.clone()),
        "abs(a)",
        Some(bin(IEq, a.clone(), i(MIN_I))),
        i1(),
    ));
    for (name, o, ov, py) in [
        ("IAdd", IAdd, Fun::IAddOv, "a + b"),
        ("ISub", ISub, Fun::ISubOv, "a - b"),
        ("IMul", IMul, Fun::IMulOv, "a * b"),
    ] {
        t.push(op(
            name,
            bin(o, a.clone(), b.clone()),
            py,
            Some(call(ov, vec![a.clone(), b.clone()])),
            i2(),
        ));
    }
    for (name, o, py) in [
        ("IEq", IEq, "a == b"),
        ("INe", INe, "a != b"),
        ("ILt", ILt, "a < b"),
        ("ILe", ILe, "a <= b"),
        ("IGt", IGt, "a > b"),
        ("IGe", IGe, "a >= b"),
    ] {
        t.push(op(name, bin(o, a.clone(), b.clone()), py, None, i2()));
    }
    let idiv_guard = || {
        Some(or(
            bin(IEq, l(1), i(0)),
            call(Fun::IDivOv, vec![a.clone(), b.clone()]),
        ))
    };
    // mathlib::i_floordiv is for `b != 0`; `MIN // -1` wraps there (Python: 2**63).
    let mut floordiv = op(
        "IFloorDiv",
        call(Fun::IFloorDiv, vec![a.clone(), b.clone()]),
        "a // b",
        idiv_guard(),
        i2(),
    );
    floordiv.outside = Some(|v| v == [Val::I(MIN_I), Val::I(-1)]);
    t.push(floordiv);
    t.push(op(
        "IMod",
        call(Fun::IMod, vec![a.clone(), b.clone()]),
        "a % b",
        idiv_guard(),
        i2(),
    ));
    for (name, fun, py) in [
        ("IAddOv", Fun::IAddOv, "not (-2**63 <= a + b < 2**63)"),
        ("ISubOv", Fun::ISubOv, "not (-2**63 <= a - b < 2**63)"),
        ("IMulOv", Fun::IMulOv, "not (-2**63 <= a * b < 2**63)"),
    ] {
        t.push(op(
            name,
            call(fun, vec![a.clone(), b.clone()]),
            py,
            None,
            i2(),
        ));
    }
    t.push(op(
        "IDivOv",
        call(Fun::IDivOv, vec![a.clone(), b.clone()]),
        "not (-2**63 <= a // b < 2**63)",
        Some(bin(IEq, l(1), i(0))),
        i2(),
    ));
    t.push(
        op(
            "ICmpF",
            call(Fun::ICmpF, vec![a.clone(), b.clone()]),
            "2 if math.isnan(b) else (a > b) - (a < b)",
            None,
            vec![
                iends(),
                fends(&[
                    -TWO63,
                    -TWO53,
                    TWO53,
                    4611686018427387904.0,
                    9223372036854774784.0,
                    TWO63,
                    7.0,
                ]),
            ],
        )
        .interior(&[9007199254740993.0, 2.5, -7.5]),
    );

    // Bools.
    t.push(op(
        "BToI",
        un(BToI, a.clone()),
        "int(a)",
        None,
        vec![Ends::B],
    ));
    t.push(op("Not", un(Not, a.clone()), "not a", None, vec![Ends::B]));
    for (name, o, py) in [
        ("BAnd", BAnd, "a and b"),
        ("BOr", BOr, "a or b"),
        ("BEq", BEq, "a == b"),
    ] {
        t.push(op(
            name,
            bin(o, a.clone(), b.clone()),
            py,
            None,
            vec![Ends::B, Ends::B],
        ));
    }

    // Selects of each type.
    let sel = || Expr::Select(Box::new(l(0)), Box::new(l(1)), Box::new(l(2)));
    t.push(op(
        "Select(F)",
        sel(),
        "b if a else c",
        None,
        vec![Ends::B, class(), class()],
    ));
    t.push(op(
        "Select(I)",
        sel(),
        "b if a else c",
        None,
        vec![
            Ends::B,
            Ends::I(vec![MIN_I, -1, 0, 5, MAX_I]),
            Ends::I(vec![MIN_I, -1, 0, 5, MAX_I]),
        ],
    ));
    t.push(op(
        "Select(B)",
        sel(),
        "b if a else c",
        None,
        vec![Ends::B, Ends::B, Ends::B],
    ));
    t
}

// ---------- argument sets ----------

/// A point value, keyed by its bits (so -0.0, 0.0 and NaNs of both signs differ).
fn key(v: Val) -> (u8, u64) {
    match v {
        Val::F(x) => (0, x.to_bits()),
        Val::I(x) => (1, x as u64),
        Val::B(x) => (2, x as u64),
    }
}

/// The intervals of one argument and the points each is sampled at (indices into
/// `points`, which every interval of the argument shares).
struct ArgSet {
    points: Vec<Val>,
    ivs: Vec<(AbstractValue, Vec<usize>)>,
}

impl ArgSet {
    fn new(ends: &Ends, interior: &[f64], k: usize) -> ArgSet {
        let mut s = ArgSet {
            points: Vec::new(),
            ivs: Vec::new(),
        };
        let mut index: HashMap<(u8, u64), usize> = HashMap::new();
        let mut add = |points: &mut Vec<Val>, v: Val| -> usize {
            *index.entry(key(v)).or_insert_with(|| {
                points.push(v);
                points.len() - 1
            })
        };
        let mut fint = |s: &mut ArgSet, iv: FloatInterval| {
            let mut pts = Vec::new();
            if iv.nan {
                pts.push(f64::NAN);
                pts.push(-f64::NAN);
            }
            if iv.lo <= iv.hi {
                pts.push(iv.lo);
                pts.push(iv.hi);
                if iv.lo <= 0.0 && 0.0 <= iv.hi {
                    pts.push(-0.0);
                    pts.push(0.0);
                }
                let mut inner: Vec<f64> = INTERIOR_F
                    .iter()
                    .chain(interior)
                    .copied()
                    .filter(|&v| iv.lo < v && v < iv.hi)
                    .collect();
                inner.sort_by(|a, b| a.total_cmp(b));
                inner.dedup();
                let picked = spread(&inner, k);
                if picked.is_empty() && iv.lo.next_up() < iv.hi {
                    let mid = iv.lo / 2.0 + iv.hi / 2.0;
                    if mid.is_finite() && iv.lo < mid && mid < iv.hi {
                        pts.push(mid);
                    }
                }
                pts.extend(picked);
                // Next to the ends: where a rule's widening is thinnest.
                if k >= 8 && iv.lo < iv.hi {
                    for v in [iv.lo.next_up(), iv.hi.next_down()] {
                        if iv.lo < v && v < iv.hi && v.is_finite() {
                            pts.push(v);
                        }
                    }
                }
            }
            let idx = pts
                .into_iter()
                .map(|v| add(&mut s.points, Val::F(v)))
                .collect();
            s.ivs.push((AbstractValue::F(iv), idx));
        };
        match ends {
            Ends::F(e) => {
                for (x, &lo) in e.iter().enumerate() {
                    for &hi in &e[x..] {
                        for nan in [false, true] {
                            fint(&mut s, FloatInterval { lo, hi, nan });
                        }
                    }
                }
                fint(&mut s, FloatInterval::NAN);
            }
            Ends::FSet(ivs) => {
                for &iv in ivs {
                    fint(&mut s, iv);
                }
            }
            Ends::I(e) => {
                for (x, &lo) in e.iter().enumerate() {
                    for &hi in &e[x..] {
                        let mut pts = vec![lo, hi];
                        if lo <= 0 && 0 <= hi {
                            pts.push(0);
                        }
                        let inner: Vec<i64> = INTERIOR_I
                            .iter()
                            .copied()
                            .filter(|&v| lo < v && v < hi)
                            .collect();
                        let picked = spread(&inner, k.min(5));
                        if picked.is_empty() && hi - lo > 1 {
                            pts.push(lo + (hi - lo) / 2);
                        }
                        pts.extend(picked);
                        let idx = pts
                            .into_iter()
                            .map(|v| add(&mut s.points, Val::I(v)))
                            .collect();
                        s.ivs.push((AbstractValue::I(IntInterval { lo, hi }), idx));
                    }
                }
            }
            Ends::B => {
                for (t, fl) in [(true, false), (false, true), (true, true)] {
                    let mut idx = Vec::new();
                    if t {
                        idx.push(add(&mut s.points, Val::B(true)));
                    }
                    if fl {
                        idx.push(add(&mut s.points, Val::B(false)));
                    }
                    s.ivs
                        .push((AbstractValue::B(BoolInterval { t, f: fl }), idx));
                }
            }
        }
        for (_, idx) in &mut s.ivs {
            idx.sort_unstable();
            idx.dedup();
        }
        s
    }
}

/// At most `k` of `v`, evenly spread, first and last included.
fn spread<T: Copy>(v: &[T], k: usize) -> Vec<T> {
    if v.len() <= k {
        return v.to_vec();
    }
    if k == 0 {
        return Vec::new();
    }
    if k == 1 {
        return vec![v[v.len() / 2]];
    }
    (0..k).map(|j| v[j * (v.len() - 1) / (k - 1)]).collect()
}

// ---------- CPython ----------

#[derive(Clone, Debug)]
enum Py {
    F(f64),
    I(i64),
    B(bool),
    /// An exception (its type name), or a result outside i64 (`IntOverflow`).
    Raise(String),
    Complex,
}

/// Python's `float.hex`, and `nan`/`-nan` for NaNs (the script builds a NaN's sign).
fn hex(v: f64) -> String {
    if v.is_nan() {
        return if v.is_sign_negative() { "-nan" } else { "nan" }.into();
    }
    if v.is_infinite() {
        return if v > 0.0 { "inf" } else { "-inf" }.into();
    }
    let bits = v.to_bits();
    let sign = if bits >> 63 == 1 { "-" } else { "" };
    let exp = ((bits >> 52) & 0x7ff) as i32;
    let man = bits & ((1u64 << 52) - 1);
    if exp == 0 && man == 0 {
        return format!("{sign}0x0.0p+0");
    }
    let (lead, e) = if exp == 0 {
        (0, -1022)
    } else {
        (1, exp - 1023)
    };
    format!("{sign}0x{lead}.{man:013x}p{e:+}")
}

/// Parses Python's `float.hex` output (exactly: its mantissa has at most 53 bits).
fn unhex(s: &str) -> f64 {
    match s {
        "nan" => return f64::NAN,
        "inf" => return INF,
        "-inf" => return -INF,
        _ => {}
    }
    let (neg, s) = match s.strip_prefix('-') {
        Some(r) => (true, r),
        None => (false, s),
    };
    let s = s
        .strip_prefix("0x")
        .unwrap_or_else(|| panic!("bad hex float {s}"));
    let (m, e) = s
        .split_once('p')
        .unwrap_or_else(|| panic!("bad hex float {s}"));
    let (ip, fp) = m.split_once('.').unwrap_or((m, ""));
    let mut man: u64 = u64::from_str_radix(ip, 16).unwrap();
    for c in fp.chars() {
        man = man * 16 + c.to_digit(16).unwrap() as u64;
    }
    let mut exp: i32 = e.parse::<i32>().unwrap() - 4 * fp.len() as i32;
    assert!(man < 1 << 57, "hex float {s} too long");
    let v = if man == 0 {
        0.0
    } else {
        // man * 2^exp, built from its bits: exact for a double.
        while man >= 1 << 53 {
            assert!(man & 1 == 0, "inexact hex float {s}");
            man >>= 1;
            exp += 1;
        }
        while man < 1 << 52 {
            man <<= 1;
            exp -= 1;
        }
        let biased = exp + 52 + 1023;
        if biased >= 1 {
            assert!(biased < 2047, "hex float {s} overflows");
            f64::from_bits(((biased as u64) << 52) | (man & ((1 << 52) - 1)))
        } else {
            let shift = 1 - biased;
            assert!(man & ((1 << shift) - 1) == 0, "inexact subnormal {s}");
            f64::from_bits(man >> shift)
        }
    };
    if neg {
        -v
    } else {
        v
    }
}

fn token(v: Val) -> String {
    match v {
        Val::F(x) => format!("f{}", hex(x)),
        Val::I(x) => format!("i{x}"),
        Val::B(x) => format!("b{}", x as u8),
    }
}

const SCRIPT_HEAD: &str = r#"
import ctypes, ctypes.util, math, sys
_m = ctypes.CDLL(ctypes.util.find_library("m"))
_m.hypot.restype = ctypes.c_double
_m.hypot.argtypes = [ctypes.c_double, ctypes.c_double]
def c_hypot(a, b):
    return _m.hypot(a, b)
def _arg(t):
    k, v = t[0], t[1:]
    if k == "f":
        return -math.nan if v == "-nan" else float.fromhex(v)
    if k == "i":
        return int(v)
    return v == "1"
def _out(r):
    if isinstance(r, bool):
        return "B %d" % r
    if isinstance(r, int):
        return "I %d" % r if -2**63 <= r < 2**63 else "E IntOverflow"
    if isinstance(r, float):
        return "F " + r.hex()
    if isinstance(r, complex):
        return "C"
    return "E unexpected_" + type(r).__name__
"#;

const SCRIPT_TAIL: &str = r#"
out = []
with open(sys.argv[1]) as f:
    for line in f:
        p = line.split()
        try:
            out.append(_out(OPS[int(p[0])](*[_arg(t) for t in p[1:]])))
        except Exception as e:
            out.append("E " + type(e).__name__)
sys.stdout.write("\n".join(out) + "\n")
"#;

fn parse_py(line: &str) -> Py {
    let (k, v) = line.split_once(' ').unwrap_or((line, ""));
    match k {
        "F" => Py::F(unhex(v)),
        "I" => Py::I(v.parse().unwrap()),
        "B" => Py::B(v == "1"),
        "C" => Py::Complex,
        "E" => Py::Raise(v.to_string()),
        _ => panic!("python3 printed {line:?}"),
    }
}

/// Every tuple of `sizes`, in mixed radix order (the last index fastest).
fn tuples(sizes: &[usize]) -> Vec<Vec<usize>> {
    let mut out = vec![Vec::new()];
    for &n in sizes {
        let mut next = Vec::with_capacity(out.len() * n);
        for t in &out {
            for j in 0..n {
                let mut u = t.clone();
                u.push(j);
                next.push(u);
            }
        }
        out = next;
    }
    out
}

/// Runs python3 once on every `(op, point tuple)`: CPython's outcome for each.
fn cpython(ops: &[Op], lines: &[(usize, Vec<Val>)]) -> Vec<Py> {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let script = dir.join("interval_rules.py");
    let data = dir.join("interval_rules.txt");
    let mut s = String::from(SCRIPT_HEAD);
    s.push_str("OPS = [\n");
    for o in ops {
        writeln!(s, "    lambda a=None, b=None, c=None, d=None: {},", o.py).unwrap();
    }
    s.push_str("]\n");
    s.push_str(SCRIPT_TAIL);
    std::fs::write(&script, s).unwrap();
    let mut d = String::new();
    for (n, vals) in lines {
        d.push_str(&n.to_string());
        for &v in vals {
            d.push(' ');
            d.push_str(&token(v));
        }
        d.push('\n');
    }
    std::fs::write(&data, d).unwrap();
    let out = Command::new("python3")
        .arg(&script)
        .arg(&data)
        .output()
        .expect("python3 must be on PATH: CPython is this test's oracle");
    assert!(
        out.status.success(),
        "python3 failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let res: Vec<Py> = text.lines().map(parse_py).collect();
    assert_eq!(res.len(), lines.len(), "python3 printed one line per case");
    res
}

// ---------- checks ----------

fn holds(r: &AbstractValue, v: &Val) -> Option<bool> {
    match (r, v) {
        (AbstractValue::F(r), Val::F(v)) => Some(r.contains(*v)),
        (AbstractValue::I(r), Val::I(v)) => Some(r.lo <= *v && *v <= r.hi),
        (AbstractValue::B(r), Val::B(v)) => Some(if *v { r.t } else { r.f }),
        _ => None,
    }
}

fn py_val(p: &Py) -> Option<Val> {
    match p {
        Py::F(v) => Some(Val::F(*v)),
        Py::I(v) => Some(Val::I(*v)),
        Py::B(v) => Some(Val::B(*v)),
        _ => None,
    }
}

fn same(a: &Val, b: &Val) -> bool {
    match (a, b) {
        (Val::F(x), Val::F(y)) => (x.is_nan() && y.is_nan()) || x.to_bits() == y.to_bits(),
        _ => a == b,
    }
}

fn show(v: &Val) -> String {
    match v {
        Val::F(x) => format!("{x:e}"),
        Val::I(x) => x.to_string(),
        Val::B(x) => x.to_string(),
    }
}

fn show_iv(v: &AbstractValue) -> String {
    match v {
        AbstractValue::F(x) => format!(
            "[{:e}, {:e}]{}",
            x.lo,
            x.hi,
            if x.nan { "+nan" } else { "" }
        ),
        AbstractValue::I(x) => format!("[{}, {}]", x.lo, x.hi),
        AbstractValue::B(x) => format!(
            "{{{}{}}}",
            if x.t { "T" } else { "" },
            if x.f { "F" } else { "" }
        ),
    }
}

/// What one point tuple does, worked out once for all the boxes holding it.
struct PointCase {
    vals: Vec<Val>,
    /// `None` outside the op's domain ([`Op::outside`]).
    ir: Option<Val>,
    py: Py,
}

#[derive(Default)]
struct Report {
    cases: u64,
    failures: u64,
    messages: Vec<String>,
    /// Point tuples where CPython's value differs from the point evaluator's.
    differ: u64,
    differ_examples: Vec<String>,
    /// Point tuples where the lowering's check fires but CPython returns a value.
    false_raise: u64,
    false_raise_examples: Vec<String>,
    raises: u64,
    /// Cases outside the op's domain.
    outside: u64,
    /// Failure messages for the file the test writes (many more than it prints).
    all: Vec<String>,
    /// What CPython raised (or returned instead of a float) somewhere.
    kinds: std::collections::BTreeSet<String>,
}

impl Report {
    fn fail(&mut self, m: String) {
        self.failures += 1;
        if self.messages.len() < 8 {
            self.messages.push(m.clone());
        }
        if self.all.len() < 100_000 {
            self.all.push(m);
        }
    }
}

/// The point evaluator on one point tuple, and what CPython did there.
fn point_case(o: &Op, vals: Vec<Val>, py: Py, rep: &mut Report) -> PointCase {
    let args = || vals.iter().map(show).collect::<Vec<_>>().join(", ");
    if o.outside.is_some_and(|out| out(&vals)) {
        // The check must not read the result it raises before.
        let fires = o
            .guard
            .as_ref()
            .map(|g| eval::expr(g, &vals) == Val::B(true));
        if fires != Some(true) {
            rep.fail(format!(
                "{}: ({}) is outside the op's domain, but no check fires",
                o.name,
                args()
            ));
        }
        return PointCase { vals, ir: None, py };
    }
    let ir = eval::expr(&o.e, &vals);
    let mut gl = vals.clone();
    gl.push(ir);
    let fires = o.guard.as_ref().map(|g| eval::expr(g, &gl) == Val::B(true));
    match py_val(&py) {
        Some(pv) => {
            if !same(&pv, &ir) {
                rep.differ += 1;
                if rep.differ_examples.len() < 6 {
                    rep.differ_examples.push(format!(
                        "({}): CPython {}, stpr {}",
                        args(),
                        show(&pv),
                        show(&ir)
                    ));
                }
            }
            if fires == Some(true) {
                rep.false_raise += 1;
                if rep.false_raise_examples.len() < 4 {
                    rep.false_raise_examples
                        .push(format!("({}): CPython {}", args(), show(&pv)));
                }
            }
        }
        None => {
            if fires != Some(true) {
                rep.fail(format!(
                    "{}: ({}): CPython {py:?} but the op's raise check does not fire at the point",
                    o.name,
                    args()
                ));
            }
        }
    }
    PointCase {
        vals,
        ir: Some(ir),
        py,
    }
}

/// The op over one tuple of intervals: its result, and whether the box may raise.
fn over(o: &Op, locals: &[AbstractValue]) -> (AbstractValue, Option<bool>) {
    let r = interval::expr(&o.e, locals);
    let may_raise = o.guard.as_ref().map(|g| {
        let mut gl = locals.to_vec();
        gl.push(r);
        match interval::expr(g, &gl) {
            AbstractValue::B(b) => b.t,
            _ => true,
        }
    });
    (r, may_raise)
}

/// One case: a point tuple inside the interval tuple `locals`, whose result is `r`.
fn check_case(
    o: &Op,
    locals: &[AbstractValue],
    r: &AbstractValue,
    may_raise: Option<bool>,
    c: &PointCase,
    rep: &mut Report,
) {
    rep.cases += 1;
    let ivs = || locals.iter().map(show_iv).collect::<Vec<_>>().join(" x ");
    let args = || c.vals.iter().map(show).collect::<Vec<_>>().join(", ");
    let Some(ir) = c.ir else {
        rep.outside += 1;
        if may_raise != Some(true) {
            rep.fail(format!(
                "{}: {} at ({}) is outside the op's domain, but the box cannot raise",
                o.name,
                ivs(),
                args()
            ));
        }
        return;
    };
    if holds(r, &ir) != Some(true) {
        rep.fail(format!(
            "{}: {} at ({}) is {} (point evaluator), outside {}",
            o.name,
            ivs(),
            args(),
            show(&ir),
            show_iv(r)
        ));
    }
    match py_val(&c.py) {
        Some(pv) => {
            if holds(r, &pv) != Some(true) {
                rep.fail(format!(
                    "{}: {} at ({}) is {} in CPython, outside {}",
                    o.name,
                    ivs(),
                    args(),
                    show(&pv),
                    show_iv(r)
                ));
            }
        }
        None => {
            rep.raises += 1;
            if let Py::Raise(k) = &c.py {
                if !rep.kinds.contains(k) {
                    rep.kinds.insert(k.clone());
                }
            } else if !rep.kinds.contains("complex") {
                rep.kinds.insert("complex".into());
            }
            if may_raise != Some(true) {
                rep.fail(format!(
                    "{}: {} at ({}) is {:?} in CPython, but the box cannot raise ({} = {})",
                    o.name,
                    ivs(),
                    args(),
                    c.py,
                    o.name,
                    show_iv(r)
                ));
            }
        }
    }
}

/// The exhaustive table: every interval tuple of the op's argument sets, at every
/// tuple of their points. `py` is CPython's outcome per tuple of [`tuples`] over the
/// argument sets' points.
fn check_table(o: &Op, sets: &[ArgSet], py: &[Py], rep: &mut Report) {
    let n = sets.len();
    let sizes: Vec<usize> = sets.iter().map(|a| a.points.len()).collect();
    let cases: Vec<PointCase> = tuples(&sizes)
        .into_iter()
        .zip(py)
        .map(|(t, p)| {
            let vals = sets.iter().zip(&t).map(|(a, &j)| a.points[j]).collect();
            point_case(o, vals, p.clone(), rep)
        })
        .collect();
    // Mixed radix strides of the point tuples.
    let mut stride = vec![1usize; n];
    for k in (0..n.saturating_sub(1)).rev() {
        stride[k] = stride[k + 1] * sizes[k + 1];
    }
    let iv_sizes: Vec<usize> = sets.iter().map(|a| a.ivs.len()).collect();
    for it in tuples(&iv_sizes) {
        let locals: Vec<AbstractValue> = sets.iter().zip(&it).map(|(a, &j)| a.ivs[j].0).collect();
        let (r, may_raise) = over(o, &locals);
        let pts: Vec<&Vec<usize>> = sets.iter().zip(&it).map(|(a, &j)| &a.ivs[j].1).collect();
        let psizes: Vec<usize> = pts.iter().map(|p| p.len()).collect();
        if psizes.contains(&0) {
            continue;
        }
        let mut ix = vec![0usize; n];
        loop {
            let flat: usize = (0..n).map(|k| pts[k][ix[k]] * stride[k]).sum();
            check_case(o, &locals, &r, may_raise, &cases[flat], rep);
            if next_tuple(&mut ix, &psizes) {
                break;
            }
        }
    }
}

/// Steps `ix` to the next tuple below `sizes` (the last index fastest); true when done.
fn next_tuple(ix: &mut [usize], sizes: &[usize]) -> bool {
    let mut k = ix.len();
    loop {
        if k == 0 {
            return true;
        }
        k -= 1;
        ix[k] += 1;
        if ix[k] < sizes[k] {
            return false;
        }
        ix[k] = 0;
    }
}

// ---------- random boxes ----------

/// The floats in order as integers (-0.0 just below 0.0; NaNs are not keyed).
fn fkey(v: f64) -> i64 {
    let b = v.to_bits() as i64;
    if b < 0 {
        !(b & i64::MAX)
    } else {
        b
    }
}

fn unfkey(k: i64) -> f64 {
    if k < 0 {
        f64::from_bits((!k | i64::MIN) as u64)
    } else {
        f64::from_bits(k as u64)
    }
}

/// A float of any magnitude, mostly moderate ones.
fn random_float(g: &mut Rng) -> f64 {
    let e = match g.below(10) {
        0..=4 => g.below(17) as i64 - 8,
        5..=7 => g.below(121) as i64 - 60,
        _ => g.below(2098) as i64 - 1074,
    };
    let m = 1.0 + g.unit();
    let v = m * 2f64.powi(e.clamp(-1022, 1023) as i32);
    let v = if e < -1022 {
        v * 2f64.powi((e + 1022) as i32)
    } else {
        v
    };
    if g.below(2) == 0 {
        -v
    } else {
        v
    }
}

/// An endpoint: one of the op's special values, a neighbour of one, or any float.
fn random_end(g: &mut Rng, pool: &[f64]) -> f64 {
    match g.below(8) {
        0..=2 => g.pick(pool),
        3 => {
            let v = g.pick(pool);
            if g.below(2) == 0 {
                v.next_up()
            } else {
                v.next_down()
            }
        }
        4 => {
            // A large integer or a half: pow's parity, `//`, rounding.
            let v = (g.below(1 << 20) as f64) * 2f64.powi(g.below(40) as i32);
            let v = if g.below(3) == 0 { v + 0.5 } else { v };
            if g.below(2) == 0 {
                -v
            } else {
                v
            }
        }
        _ => random_float(g),
    }
}

fn random_fi(g: &mut Rng, pool: &[f64]) -> (FloatInterval, Vec<f64>) {
    let nan = g.below(4) == 0;
    if g.below(40) == 0 {
        return (
            FloatInterval::NAN,
            vec![if g.below(2) == 0 { f64::NAN } else { -f64::NAN }],
        );
    }
    let a = random_end(g, pool);
    let b = if g.below(6) == 0 {
        a
    } else {
        random_end(g, pool)
    };
    let (lo, hi) = if a.total_cmp(&b).is_le() {
        (a, b)
    } else {
        (b, a)
    };
    // Fewer points than the table's (one zero, one NaN, each of a random sign): the
    // boxes are many and each point tuple is a line for python3.
    let sign = |g: &mut Rng, v: f64| if g.below(2) == 0 { v } else { -v };
    let mut pts = vec![lo, hi];
    if lo <= 0.0 && 0.0 <= hi {
        pts.push(sign(g, 0.0));
    }
    if lo < hi {
        // Uniform in value where finite, else uniform in the order of the floats.
        let u = g.unit();
        let v = lo * (1.0 - u) + hi * u;
        if lo < v && v < hi && g.below(2) == 0 {
            pts.push(v);
        } else {
            let (kl, kh) = (fkey(lo) as i128, fkey(hi) as i128);
            pts.push(unfkey(
                (kl + (g.next_u64() as i128).rem_euclid(kh - kl + 1)) as i64,
            ));
        }
    }
    if nan {
        pts.push(sign(g, f64::NAN));
    }
    (FloatInterval { lo, hi, nan }, pts)
}

fn random_int(g: &mut Rng) -> i64 {
    match g.below(4) {
        0 => g.pick(BASE_I),
        1 => g.pick(INTERIOR_I).wrapping_add(g.below(5) as i64 - 2),
        _ => {
            let bits = g.below(64) as u32;
            let v = (g.next_u64() >> (63 - bits.min(62))) as i64;
            if g.below(2) == 0 {
                v.wrapping_neg()
            } else {
                v
            }
        }
    }
}

fn random_ii(g: &mut Rng) -> (IntInterval, Vec<i64>) {
    let a = random_int(g);
    let b = if g.below(6) == 0 { a } else { random_int(g) };
    let (lo, hi) = (a.min(b), a.max(b));
    let mut pts = vec![lo, hi];
    if lo <= 0 && 0 <= hi {
        pts.push(0);
    }
    for _ in 0..1 {
        let w = (hi as i128 - lo as i128) as u128 + 1;
        pts.push((lo as i128 + (g.next_u64() as u128 % w) as i128) as i64);
    }
    (IntInterval { lo, hi }, pts)
}

/// A random box for `o`: an interval per argument and the points sampled in each.
fn random_box(g: &mut Rng, o: &Op, pools: &[Vec<f64>]) -> (Vec<AbstractValue>, Vec<Vec<Val>>) {
    let mut ivs = Vec::new();
    let mut pts = Vec::new();
    for (e, pool) in o.ends.iter().zip(pools) {
        match e {
            Ends::F(_) | Ends::FSet(_) => {
                let (iv, p) = random_fi(g, pool);
                ivs.push(AbstractValue::F(iv));
                pts.push(p.into_iter().map(Val::F).collect());
            }
            Ends::I(_) => {
                let (iv, p) = random_ii(g);
                ivs.push(AbstractValue::I(iv));
                pts.push(p.into_iter().map(Val::I).collect());
            }
            Ends::B => {
                let (t, f) = g.pick(&[(true, false), (false, true), (true, true)]);
                ivs.push(AbstractValue::B(BoolInterval { t, f }));
                let mut p = Vec::new();
                if t {
                    p.push(Val::B(true));
                }
                if f {
                    p.push(Val::B(false));
                }
                pts.push(p);
            }
        }
    }
    (ivs, pts)
}

/// Random boxes per op, by arity: each checks every tuple of its points. A deeper
/// search: `STPR_RULES_SCALE=20` (more boxes), `STPR_RULES_SEED=7` (other boxes).
const RANDOM_BOXES: [usize; 5] = [0, 1500, 800, 200, 60];

fn env_u64(name: &str, default: u64) -> u64 {
    std::env::var(name).map_or(default, |v| {
        v.parse().unwrap_or_else(|_| panic!("{name}={v}"))
    })
}

/// Does `e` hold an op of each kind the table must cover?
fn ops_in(
    e: &Expr,
    funs: &mut Vec<Fun>,
    uns: &mut Vec<UnOp>,
    bins: &mut Vec<BinOp>,
    sel: &mut bool,
) {
    stpr_ir::visit_expr(e, &mut |x| match x {
        Expr::Call(fun, _) => funs.push(*fun),
        Expr::Un(o, _) => uns.push(*o),
        Expr::Bin(o, _, _) => bins.push(*o),
        Expr::Select(..) => *sel = true,
        _ => {}
    });
}

#[test]
fn every_interval_rule_contains_cpython() {
    let ops = table();
    // Every op of the IR is an op of the table (not just inside a raise check).
    let (mut funs, mut uns, mut bins, mut sel) = (Vec::new(), Vec::new(), Vec::new(), false);
    for o in &ops {
        ops_in(&o.e, &mut funs, &mut uns, &mut bins, &mut sel);
    }
    let missing: Vec<String> = Fun::ALL
        .iter()
        .filter(|x| !funs.contains(x))
        .map(|x| format!("{x:?}"))
        .chain(
            UnOp::ALL
                .iter()
                .filter(|x| !uns.contains(x))
                .map(|x| format!("{x:?}")),
        )
        .chain(
            BinOp::ALL
                .iter()
                .filter(|x| !bins.contains(x))
                .map(|x| format!("{x:?}")),
        )
        .collect();
    assert!(
        missing.is_empty() && sel,
        "ops without a row: {missing:?} (select: {sel})"
    );
    for o in &ops {
        let tys: Vec<Ty> = o
            .ends
            .iter()
            .map(|e| match e {
                Ends::F(_) | Ends::FSet(_) => Ty::F64,
                Ends::I(_) => Ty::I64,
                Ends::B => Ty::Bool,
            })
            .collect();
        if let Expr::Call(fun, _) = &o.e {
            assert_eq!(fun.signature().0, &tys[..], "{}", o.name);
        }
    }

    // The exhaustive table's point tuples, then the random boxes', for one python3 run.
    let sets: Vec<Vec<ArgSet>> = ops
        .iter()
        .map(|o| {
            o.ends
                .iter()
                .map(|e| ArgSet::new(e, &o.interior, o.k))
                .collect()
        })
        .collect();
    let mut lines: Vec<(usize, Vec<Val>)> = Vec::new();
    let mut table_at = Vec::new();
    for (n, set) in sets.iter().enumerate() {
        table_at.push(lines.len());
        let sizes: Vec<usize> = set.iter().map(|a| a.points.len()).collect();
        for t in tuples(&sizes) {
            lines.push((n, set.iter().zip(&t).map(|(a, &j)| a.points[j]).collect()));
        }
    }
    table_at.push(lines.len());
    let scale = env_u64("STPR_RULES_SCALE", 1) as usize;
    let mut g = Rng(0x005e_ed1e_550f_c0de ^ env_u64("STPR_RULES_SEED", 0));
    let mut boxes = Vec::new();
    for (n, o) in ops.iter().enumerate() {
        let pools: Vec<Vec<f64>> = o
            .ends
            .iter()
            .map(|e| {
                let ends = match e {
                    Ends::F(v) => v.clone(),
                    _ => Vec::new(),
                };
                with(&ends, &with(INTERIOR_F, &o.interior))
            })
            .collect();
        for _ in 0..RANDOM_BOXES[o.ends.len()] * scale {
            let (ivs, pts) = random_box(&mut g, o, &pools);
            let sizes: Vec<usize> = pts.iter().map(|p| p.len()).collect();
            let first = lines.len();
            for t in tuples(&sizes) {
                lines.push((n, pts.iter().zip(&t).map(|(p, &j)| p[j]).collect()));
            }
            boxes.push((n, ivs, first, lines.len()));
        }
    }
    let py = cpython(&ops, &lines);

    let mut reps: Vec<Report> = ops.iter().map(|_| Report::default()).collect();
    for (n, (o, s)) in ops.iter().zip(&sets).enumerate() {
        check_table(o, s, &py[table_at[n]..table_at[n + 1]], &mut reps[n]);
    }
    let table_cases: Vec<u64> = reps.iter().map(|r| r.cases).collect();
    for (n, ivs, first, end) in boxes {
        let o = &ops[n];
        let (r, may_raise) = over(o, &ivs);
        for k in first..end {
            let c = point_case(o, lines[k].1.clone(), py[k].clone(), &mut reps[n]);
            check_case(o, &ivs, &r, may_raise, &c, &mut reps[n]);
        }
    }

    let (mut total, mut total_table) = (0u64, 0u64);
    let mut failed = Vec::new();
    let mut notes = String::new();
    let mut all_failures = String::new();
    for ((o, rep), &tc) in ops.iter().zip(&reps).zip(&table_cases) {
        println!(
            "{:<14} {:>9} table + {:>6} random cases ({} raising in CPython{}, {} outside the op's domain), {} failures",
            o.name,
            tc,
            rep.cases - tc,
            rep.raises,
            if rep.kinds.is_empty() {
                String::new()
            } else {
                format!(": {}", rep.kinds.iter().cloned().collect::<Vec<_>>().join(" "))
            },
            rep.outside,
            rep.failures
        );
        assert!(tc >= 3, "{}: only {tc} table cases", o.name);
        total += rep.cases;
        total_table += tc;
        if rep.differ > 0 {
            writeln!(
                notes,
                "{}: CPython differs from the point evaluator on {} point tuples, e.g.\n    {}",
                o.name,
                rep.differ,
                rep.differ_examples.join("\n    ")
            )
            .unwrap();
        }
        if rep.false_raise > 0 {
            writeln!(
                notes,
                "{}: the lowering's check fires where CPython returns a value on {} point tuples, e.g.\n    {}",
                o.name,
                rep.false_raise,
                rep.false_raise_examples.join("\n    ")
            )
            .unwrap();
        }
        for m in &rep.all {
            all_failures.push_str(m);
            all_failures.push('\n');
        }
        if rep.failures > 0 {
            failed.push(format!(
                "{}: {} failures\n  {}",
                o.name,
                rep.failures,
                rep.messages.join("\n  ")
            ));
        }
    }
    println!(
        "total: {total} cases ({total_table} table, {} random) over {} ops, {} CPython evaluations",
        total - total_table,
        ops.len(),
        lines.len()
    );
    if !notes.is_empty() {
        println!("point-semantics notes (not interval failures):\n{notes}");
    }
    let path =
        std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("interval_rules.failures");
    std::fs::write(&path, all_failures).unwrap();
    assert!(
        failed.is_empty(),
        "unsound interval rules (all failures in {}):\n{}",
        path.display(),
        failed.join("\n")
    );
    // Vacuity guard: the table checks tens of millions of cases, the random boxes
    // hundreds of thousands more.
    assert!(total_table > 10_000_000, "only {total_table} table cases");
    assert!(
        total - total_table > 200_000,
        "only {} random cases",
        total - total_table
    );
}

/// `x ** 0.0` is 1 for every x, NaN too, but `x ** nan` is NaN unless x is 1: an
/// exponent interval {0} that may be NaN gives 1 or NaN.
#[test]
fn pow_of_a_zero_exponent_that_may_be_nan() {
    let pow = |a: FloatInterval, b: FloatInterval| match interval::expr(
        &call(Fun::Pow, vec![l(0), l(1)]),
        &[AbstractValue::F(a), AbstractValue::F(b)],
    ) {
        AbstractValue::F(r) => r,
        r => panic!("{r:?}"),
    };
    let zero_or_nan = FloatInterval {
        nan: true,
        ..FloatInterval::point(0.0)
    };
    // 0.0 ** nan, (-2.0) ** nan, 3.0 ** nan are NaN.
    for base in [
        FloatInterval::point(0.0),
        FloatInterval::new(-2.0, 3.0),
        FloatInterval::point(3.0),
    ] {
        let r = pow(base, zero_or_nan);
        assert!(r.nan && r.contains(1.0), "{base:?} ** {{0, nan}} = {r:?}");
    }
    // nan ** 0.0 and 1.0 ** nan are 1.
    assert!(pow(FloatInterval::NAN, FloatInterval::point(0.0)).contains(1.0));
    assert!(pow(FloatInterval::point(1.0), zero_or_nan).contains(1.0));
    // Without a NaN exponent, x ** 0.0 is exactly 1, a NaN base too.
    let r = pow(
        FloatInterval {
            nan: true,
            ..FloatInterval::new(-2.0, 3.0)
        },
        FloatInterval::point(0.0),
    );
    assert_eq!((r.lo, r.hi, r.nan), (1.0, 1.0, false));
}

#[test]
fn hex_round_trips() {
    for v in [
        0.0,
        -0.0,
        1.0,
        -2.5,
        TINY,
        -TINY,
        f64::MIN_POSITIVE,
        MAX,
        0.1,
        1e-310,
    ] {
        assert_eq!(unhex(&hex(v)).to_bits(), v.to_bits(), "{v:e}: {}", hex(v));
    }
    assert_eq!(hex(1.0), "0x1.0000000000000p+0");
    assert_eq!(hex(TINY), "0x0.0000000000001p-1022");
}
