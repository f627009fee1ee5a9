//! The interval evaluator contains the point evaluator: for random boxes and random
//! points inside them, a Forbidden box has only forbidden points and an Allowed box
//! only allowed ones (an error point is never inside either).

use proptest::prelude::*;
use stpr_ir::interval::{eval_bounds, eval_box, BoxVerdict, ErrorPoints, Prepared};
use stpr_ir::{
    eval_predicate, BinOp, ErrKind, EvalVerdict, Expr, Fun, Func, Module, Ret, Stmt, Ty, UnOp,
};
use stpr_testkit::rng::Rng;

fn l(s: u16) -> Expr {
    Expr::Local(s)
}
fn f(v: f64) -> Expr {
    Expr::F(v)
}
fn b(op: BinOp, a: Expr, c: Expr) -> Expr {
    Expr::Bin(op, Box::new(a), Box::new(c))
}
fn u(op: UnOp, a: Expr) -> Expr {
    Expr::Un(op, Box::new(a))
}
fn c(fun: Fun, a: Vec<Expr>) -> Expr {
    Expr::Call(fun, a)
}
fn ret(e: Expr) -> Stmt {
    Stmt::Return(Ret::Value(vec![e]))
}
fn module(name: &str, locals: Vec<Ty>, body: Vec<Stmt>) -> Module {
    let mut all = vec![Ty::F64; 3];
    all.extend(locals);
    Module {
        object: name.into(),
        predicate: Func {
            params: 3,
            locals: all,
            body,
        },
        bbox: None,
    }
}

/// Hand-lowered modules in the shapes the lowering produces for the corpus.
fn corpus() -> Vec<Module> {
    use BinOp::*;
    use UnOp::*;
    vec![
        // Disk (x-1)^2 + (y-2)^2 < 1 in z < 0.5, through locals.
        module(
            "disk",
            vec![Ty::F64, Ty::F64],
            vec![
                Stmt::Set(3, b(FSub, l(0), f(1.0))),
                Stmt::Set(4, b(FSub, l(1), f(2.0))),
                ret(b(
                    BAnd,
                    b(
                        FLt,
                        b(FAdd, b(FMul, l(3), l(3)), b(FMul, l(4), l(4))),
                        f(1.0),
                    ),
                    b(FLt, l(2), f(0.5)),
                )),
            ],
        ),
        // ZeroDivision guard.
        module(
            "recip",
            vec![],
            vec![
                Stmt::If(
                    b(FEq, l(0), f(0.0)),
                    vec![Stmt::Return(Ret::Raise(ErrKind::ZeroDivision))],
                    vec![],
                ),
                ret(b(FGt, b(FDiv, f(1.0), l(0)), f(2.0))),
            ],
        ),
        // Domain guard, sqrt, sin, cos.
        module(
            "sqrt_trig",
            vec![],
            vec![
                Stmt::If(
                    b(FLt, l(0), f(0.0)),
                    vec![Stmt::Return(Ret::Raise(ErrKind::MathDomain))],
                    vec![],
                ),
                ret(b(
                    FGt,
                    b(FAdd, u(FSqrt, l(0)), c(Fun::Sin, vec![l(1)])),
                    c(Fun::Cos, vec![l(2)]),
                )),
            ],
        ),
        // Checkerboard of ints: floor, int(), //, %, overflow check.
        module(
            "checkerboard",
            vec![Ty::I64, Ty::I64],
            vec![
                Stmt::Set(3, u(FToI, u(FFloor, b(FDiv, l(0), f(0.5))))),
                Stmt::Set(4, u(FToI, c(Fun::PyFloorDiv, vec![l(1), f(0.5)]))),
                Stmt::If(
                    c(Fun::IAddOv, vec![l(3), l(4)]),
                    vec![Stmt::Return(Ret::Raise(ErrKind::IntOverflow))],
                    vec![],
                ),
                ret(b(
                    BAnd,
                    b(
                        IEq,
                        c(Fun::IMod, vec![b(IAdd, l(3), l(4)), Expr::I(2)]),
                        Expr::I(0),
                    ),
                    b(FLt, l(2), f(0.1)),
                )),
            ],
        ),
        // Blocks with exits (an unrolled loop with break) and a joined local.
        module(
            "blocks",
            vec![Ty::F64],
            vec![
                Stmt::Set(3, f(0.0)),
                Stmt::Block(vec![
                    Stmt::If(
                        b(FGt, l(0), f(0.0)),
                        vec![Stmt::Set(3, f(1.0)), Stmt::Exit(0)],
                        vec![],
                    ),
                    Stmt::Set(3, b(FAdd, l(3), l(1))),
                    Stmt::If(b(FGt, l(3), f(1.0)), vec![Stmt::Exit(0)], vec![]),
                    Stmt::Set(3, b(FMul, l(3), f(2.0))),
                ]),
                ret(b(FGe, l(3), f(1.0))),
            ],
        ),
        // A non-bool return and falling off the end.
        module(
            "notbool",
            vec![],
            vec![
                Stmt::If(
                    b(FGt, l(1), f(1.0)),
                    vec![Stmt::Return(Ret::NotBool)],
                    vec![],
                ),
                Stmt::If(b(FLt, l(0), l(1)), vec![ret(Expr::B(true))], vec![]),
                Stmt::If(
                    b(FGt, l(0), b(FAdd, l(1), f(1.0))),
                    vec![ret(Expr::B(false))],
                    vec![],
                ),
            ],
        ),
        // log with a guard, atan2, pow of a positive base.
        module(
            "transcendental",
            vec![],
            vec![
                Stmt::If(
                    b(FLe, l(1), f(0.0)),
                    vec![Stmt::Return(Ret::Raise(ErrKind::MathDomain))],
                    vec![],
                ),
                ret(b(
                    FLt,
                    b(
                        FAdd,
                        c(Fun::Log, vec![l(1)]),
                        c(Fun::Atan2, vec![l(0), l(2)]),
                    ),
                    c(Fun::Pow, vec![b(FAdd, u(FAbs, l(0)), f(0.5)), f(1.5)]),
                )),
            ],
        ),
        // The rest of the float library, a Select and NaN checks.
        module(
            "library",
            vec![Ty::F64],
            vec![
                Stmt::Set(
                    3,
                    Expr::Select(
                        Box::new(b(FLt, l(0), l(1))),
                        Box::new(c(Fun::Hypot, vec![l(0), l(1)])),
                        Box::new(c(Fun::Norm3, vec![l(0), l(1), l(2)])),
                    ),
                ),
                Stmt::If(u(FIsNan, l(3)), vec![ret(Expr::B(true))], vec![]),
                ret(b(
                    BOr,
                    b(
                        FLt,
                        b(
                            FAdd,
                            c(Fun::Fmod, vec![l(3), f(0.7)]),
                            c(Fun::PyMod, vec![l(2), f(-0.3)]),
                        ),
                        f(0.2),
                    ),
                    b(
                        BAnd,
                        b(
                            FGt,
                            c(Fun::Tan, vec![l(0)]),
                            c(Fun::Asin, vec![b(FMul, l(1), f(0.1))]),
                        ),
                        b(
                            FLt,
                            b(FCopysign, c(Fun::Exp, vec![l(2)]), l(1)),
                            c(Fun::Acos, vec![f(0.3)]),
                        ),
                    ),
                )),
            ],
        ),
        // Int comparisons with floats and int arithmetic with wrapping checks.
        module(
            "int_float",
            vec![Ty::I64],
            vec![
                Stmt::Set(3, u(FToI, u(FNearest, b(FMul, l(0), f(3.0))))),
                Stmt::If(
                    c(Fun::IMulOv, vec![l(3), l(3)]),
                    vec![Stmt::Return(Ret::Raise(ErrKind::IntOverflow))],
                    vec![],
                ),
                ret(b(
                    BEq,
                    b(
                        ILt,
                        c(Fun::ICmpF, vec![b(IMul, l(3), l(3)), l(1)]),
                        Expr::I(1),
                    ),
                    u(
                        Not,
                        b(
                            IGe,
                            c(Fun::IFloorDiv, vec![u(INeg, l(3)), Expr::I(3)]),
                            u(IAbs, u(FToI, l(2))),
                        ),
                    ),
                )),
            ],
        ),
    ]
}

fn point_ok(verdict: BoxVerdict, p: EvalVerdict) -> bool {
    match verdict {
        BoxVerdict::Forbidden => p == EvalVerdict::Forbidden,
        BoxVerdict::Allowed => p == EvalVerdict::Allowed,
        BoxVerdict::Unknown => true,
    }
}

fn boxes() -> impl Strategy<Value = ([(f64, f64); 3], Vec<[f64; 3]>)> {
    let axis = (-4.0f64..4.0, -6.0f64..1.0, 0.0f64..1.0);
    (
        [axis.clone(), axis.clone(), axis],
        proptest::collection::vec([0.0f64..=1.0, 0.0f64..=1.0, 0.0f64..=1.0], 1..24),
        any::<u8>(),
    )
        .prop_map(|(ax, fr, corners)| {
            // Width 10^e (from 1 µm to 10 m); sometimes a degenerate (point) axis.
            let bx = ax.map(|(c, e, skew)| {
                let w = 10f64.powf(e) * if skew < 0.1 { 0.0 } else { 1.0 };
                (c - w * skew, c + w * (1.0 - skew))
            });
            let mut pts: Vec<[f64; 3]> = fr
                .iter()
                .map(|t| {
                    std::array::from_fn(|i| {
                        (bx[i].0 + t[i] * (bx[i].1 - bx[i].0)).clamp(bx[i].0, bx[i].1)
                    })
                })
                .collect();
            // The corners too: where the outward rounding matters most.
            let k = corners as usize;
            pts.push(std::array::from_fn(|i| {
                if k >> i & 1 == 0 {
                    bx[i].0
                } else {
                    bx[i].1
                }
            }));
            (bx, pts)
        })
}

proptest! {
    // 3000 cases by default; PROPTEST_CASES=200000 for a long hunt.
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(3000),
        ..ProptestConfig::default()
    })]

    #[test]
    fn corpus_box_verdicts_contain_point_verdicts((bx, pts) in boxes(), which in 0usize..9) {
        let m = &corpus()[which];
        let v = eval_box(m, bx[0], bx[1], bx[2]);
        for p in &pts {
            let pv = eval_predicate(m, p[0], p[1], p[2]);
            prop_assert!(point_ok(v, pv), "{} box {:?} verdict {:?} but point {:?} gives {:?}", m.object, bx, v, p, pv);
        }
    }

    /// As planning reads boxes (an error point counts as forbidden): a Forbidden box
    /// has no point that returns False, an Allowed box only points that do, and a
    /// point past the tier's own limits (IntOverflow) is in neither.
    #[test]
    fn corpus_planning_verdicts_count_errors_as_forbidden((bx, pts) in boxes(), which in 0usize..9) {
        let m = &corpus()[which];
        let b = [bx[0].0, bx[0].1, bx[1].0, bx[1].1, bx[2].0, bx[2].1];
        let v = Prepared::new(m.clone()).verdicts([b], ErrorPoints::Forbidden).next().unwrap();
        for p in &pts {
            let pv = eval_predicate(m, p[0], p[1], p[2]);
            let ok = match v {
                BoxVerdict::Forbidden => {
                    pv != EvalVerdict::Allowed && pv != EvalVerdict::Raised(ErrKind::IntOverflow)
                }
                BoxVerdict::Allowed => pv == EvalVerdict::Allowed,
                BoxVerdict::Unknown => true,
            };
            prop_assert!(ok, "{} box {:?} verdict {:?} but point {:?} gives {:?}", m.object, bx, v, p, pv);
        }
    }

    #[test]
    fn random_float_expressions_are_contained((bx, pts) in boxes(), e1 in fexpr(), e2 in fexpr(), cmp in 0usize..6) {
        let op = [BinOp::FLt, BinOp::FLe, BinOp::FGt, BinOp::FGe, BinOp::FEq, BinOp::FNe][cmp];
        let m = module("random", vec![], vec![ret(b(op, e1, e2))]);
        let v = eval_box(&m, bx[0], bx[1], bx[2]);
        for p in &pts {
            let pv = eval_predicate(&m, p[0], p[1], p[2]);
            prop_assert!(point_ok(v, pv), "{:?} box {:?} verdict {:?} but point {:?} gives {:?}", m.predicate.body, bx, v, p, pv);
        }
    }
}

/// Random float expressions over x, y, z and constants, with every float op.
fn fexpr() -> impl Strategy<Value = Expr> {
    let leaf = prop_oneof![
        (0u16..3).prop_map(Expr::Local),
        (-3.0f64..3.0).prop_map(Expr::F),
        Just(Expr::F(0.0)),
        Just(Expr::F(2.0)),
    ];
    leaf.prop_recursive(4, 24, 3, |inner| {
        let un = [
            UnOp::FNeg,
            UnOp::FAbs,
            UnOp::FSqrt,
            UnOp::FFloor,
            UnOp::FCeil,
            UnOp::FTrunc,
            UnOp::FNearest,
        ];
        let bin = [
            BinOp::FAdd,
            BinOp::FSub,
            BinOp::FMul,
            BinOp::FDiv,
            BinOp::FCopysign,
        ];
        let f1 = [
            Fun::Exp,
            Fun::Log,
            Fun::Log2,
            Fun::Log10,
            Fun::Sin,
            Fun::Cos,
            Fun::Tan,
            Fun::Asin,
            Fun::Acos,
            Fun::Atan,
        ];
        let f2 = [
            Fun::Atan2,
            Fun::Pow,
            Fun::Fmod,
            Fun::Hypot,
            Fun::Norm2,
            Fun::PyMod,
            Fun::PyFloorDiv,
        ];
        prop_oneof![
            (0..un.len(), inner.clone()).prop_map(move |(k, a)| u(un[k], a)),
            (0..bin.len(), inner.clone(), inner.clone()).prop_map(move |(k, a, c)| b(bin[k], a, c)),
            // x * x: the square rule.
            inner.clone().prop_map(|a| b(BinOp::FMul, a.clone(), a)),
            (0..f1.len(), inner.clone()).prop_map(move |(k, a)| c(f1[k], vec![a])),
            (0..f2.len(), inner.clone(), inner.clone())
                .prop_map(move |(k, a, d)| c(f2[k], vec![a, d])),
            (inner.clone(), inner.clone(), inner.clone())
                .prop_map(|(a, d, e)| c(Fun::Norm3, vec![a, d, e])),
            (inner.clone(), inner.clone(), inner.clone(), inner).prop_map(|(p, q, a, d)| {
                Expr::Select(Box::new(b(BinOp::FLt, p, q)), Box::new(a), Box::new(d))
            }),
        ]
    })
}

#[test]
fn the_evaluator_decides_boxes_away_from_the_boundary() {
    let m = &corpus()[0];
    // Inside the disk, below z 0.5: forbidden; far outside: allowed; across: unknown.
    assert_eq!(
        eval_box(m, (0.9, 1.1), (1.9, 2.1), (0.0, 0.4)),
        BoxVerdict::Forbidden
    );
    assert_eq!(
        eval_box(m, (3.0, 4.0), (-1.0, 0.0), (0.0, 0.4)),
        BoxVerdict::Allowed
    );
    assert_eq!(
        eval_box(m, (0.9, 1.1), (1.9, 2.1), (0.6, 1.0)),
        BoxVerdict::Allowed
    );
    assert_eq!(
        eval_box(m, (0.0, 1.0), (2.0, 3.0), (0.0, 0.4)),
        BoxVerdict::Unknown
    );
}

#[test]
fn errors_and_non_bools_are_never_decided() {
    let c = corpus();
    // 1/x over a box holding 0: the raise is possible.
    assert_eq!(
        eval_box(&c[1], (-0.1, 0.1), (0.0, 0.0), (0.0, 0.0)),
        BoxVerdict::Unknown
    );
    // Away from 0 it decides: 1/x > 2 for x in [0.1, 0.4].
    assert_eq!(
        eval_box(&c[1], (0.1, 0.4), (0.0, 0.0), (0.0, 0.0)),
        BoxVerdict::Forbidden
    );
    assert_eq!(
        eval_box(&c[1], (1.0, 3.0), (0.0, 0.0), (0.0, 0.0)),
        BoxVerdict::Allowed
    );
    // sqrt of a possibly negative x raises (guarded): unknown.
    assert_eq!(
        eval_box(&c[2], (-1.0, 1.0), (0.0, 0.1), (0.0, 0.1)),
        BoxVerdict::Unknown
    );
    // Non-bool return for y > 1; falling off the end between y and y + 1.
    assert_eq!(
        eval_box(&c[5], (0.0, 0.1), (1.5, 2.0), (0.0, 0.0)),
        BoxVerdict::Unknown
    );
    assert_eq!(
        eval_box(&c[5], (0.5, 0.6), (0.0, 0.1), (0.0, 0.0)),
        BoxVerdict::Unknown
    );
    assert_eq!(
        eval_box(&c[5], (0.0, 0.1), (0.5, 0.9), (0.0, 0.0)),
        BoxVerdict::Forbidden
    );
    assert_eq!(
        eval_box(&c[5], (3.0, 4.0), (0.0, 0.9), (0.0, 0.0)),
        BoxVerdict::Allowed
    );
    // Bad boxes.
    assert_eq!(
        eval_box(&c[0], (f64::NAN, 1.0), (0.0, 0.0), (0.0, 0.0)),
        BoxVerdict::Unknown
    );
    assert_eq!(
        eval_box(&c[0], (1.0, 0.0), (0.0, 0.0), (0.0, 0.0)),
        BoxVerdict::Unknown
    );
}

#[test]
fn branches_join_and_trig_widens() {
    let c = corpus();
    // blocks: x > 0 gives acc = 1 (>= 1: True) on every point of x in [1, 2].
    assert_eq!(
        eval_box(&c[4], (1.0, 2.0), (-5.0, 5.0), (0.0, 0.0)),
        BoxVerdict::Forbidden
    );
    // x <= 0 and y in [2, 3]: acc = y > 1, exits: True.
    assert_eq!(
        eval_box(&c[4], (-2.0, 0.0), (2.0, 3.0), (0.0, 0.0)),
        BoxVerdict::Forbidden
    );
    // x <= 0, y in [0.1, 0.4]: acc = 2y < 1: False.
    assert_eq!(
        eval_box(&c[4], (-2.0, 0.0), (0.1, 0.4), (0.0, 0.0)),
        BoxVerdict::Allowed
    );
    // x across 0: both branches joined, y small: unknown.
    assert_eq!(
        eval_box(&c[4], (-1.0, 1.0), (0.1, 0.4), (0.0, 0.0)),
        BoxVerdict::Unknown
    );
    // sin(y) over a wide y reaches 1: sqrt(x)+sin(y) > cos(z) is not decided.
    assert_eq!(
        eval_box(&c[2], (0.0, 0.01), (0.0, 100.0), (3.0, 3.1)),
        BoxVerdict::Unknown
    );
    // sin(y) <= sin(0.5) < 1 = cos(0): False everywhere.
    assert_eq!(
        eval_box(&c[2], (0.0, 0.0), (0.0, 0.5), (0.0, 0.0)),
        BoxVerdict::Allowed
    );
    // z near pi: cos(z) ~ -1 < sin(y) + sqrt(x) for y in [0, 0.1].
    assert_eq!(
        eval_box(&c[2], (0.0, 0.01), (0.0, 0.1), (3.0, 3.2)),
        BoxVerdict::Forbidden
    );
}

#[test]
fn most_small_boxes_are_decided() {
    // Not vacuous: over random 1 cm boxes, the disk and the checkerboard are decided
    // on most boxes (they are undecided only near their boundaries).
    let c = corpus();
    let mut rng = Rng(0x9e3779b97f4a7c15);
    let mut next = || rng.unit();
    for m in [&c[0], &c[3]] {
        let mut decided = 0;
        for _ in 0..2000 {
            let (x, y, z) = (next() * 4.0 - 1.0, next() * 4.0, next() - 0.2);
            if eval_box(m, (x, x + 0.01), (y, y + 0.01), (z, z + 0.01)) != BoxVerdict::Unknown {
                decided += 1;
            }
        }
        assert!(decided > 1800, "{}: {decided} of 2000 decided", m.object);
    }
}

/// Random int expressions: floats of the box converted, big constants, every int op.
fn iexpr() -> impl Strategy<Value = Expr> {
    let leaf = prop_oneof![
        (
            0u16..3,
            prop_oneof![Just(1.0), Just(3.7), Just(1e18), Just(-2.5e18)]
        )
            .prop_map(|(s, k)| u(UnOp::FToI, u(UnOp::FFloor, b(BinOp::FMul, l(s), f(k))))),
        (0u16..3).prop_map(|s| u(UnOp::FToI, u(UnOp::FNearest, l(s)))),
        prop_oneof![
            Just(0i64),
            Just(1),
            Just(-1),
            Just(2),
            Just(7),
            Just(i64::MAX),
            Just(i64::MIN),
            -100i64..100
        ]
        .prop_map(Expr::I),
        (0u16..3).prop_map(|s| u(UnOp::BToI, b(BinOp::FLt, l(s), f(0.5)))),
    ];
    leaf.prop_recursive(3, 16, 2, |inner| {
        let bin = [BinOp::IAdd, BinOp::ISub, BinOp::IMul];
        let un = [UnOp::INeg, UnOp::IAbs];
        let fun = [Fun::IFloorDiv, Fun::IMod];
        prop_oneof![
            (0..bin.len(), inner.clone(), inner.clone()).prop_map(move |(k, a, c)| b(bin[k], a, c)),
            (0..un.len(), inner.clone()).prop_map(move |(k, a)| u(un[k], a)),
            // The lowering guards `MIN // -1` (IDivOv) before every `//`; so do we.
            (0..fun.len(), inner.clone(), inner.clone()).prop_map(move |(k, a, d)| {
                let is_min = b(BinOp::IEq, a.clone(), Expr::I(i64::MIN));
                let safe = Expr::Select(Box::new(is_min), Box::new(Expr::I(0)), Box::new(a));
                c(fun[k], vec![safe, d])
            }),
            (inner.clone(), 0u16..3)
                .prop_map(|(a, s)| c(Fun::ICmpF, vec![a, b(BinOp::FMul, l(s), f(1e18))])),
            (inner, 0u16..3)
                .prop_map(|(a, s)| u(UnOp::FToI, b(BinOp::FAdd, u(UnOp::IToF, a), l(s)))),
        ]
    })
}

fn bexpr() -> impl Strategy<Value = Expr> {
    let cmp = [
        BinOp::IEq,
        BinOp::INe,
        BinOp::ILt,
        BinOp::ILe,
        BinOp::IGt,
        BinOp::IGe,
    ];
    let ov = [Fun::IAddOv, Fun::ISubOv, Fun::IMulOv, Fun::IDivOv];
    let atom = prop_oneof![
        (0..cmp.len(), iexpr(), iexpr()).prop_map(move |(k, a, d)| b(cmp[k], a, d)),
        (0..ov.len(), iexpr(), iexpr()).prop_map(move |(k, a, d)| c(ov[k], vec![a, d])),
        (0u16..3).prop_map(|s| u(UnOp::FIsFinite, b(BinOp::FDiv, f(1.0), l(s)))),
    ];
    atom.prop_recursive(2, 8, 2, |inner| {
        prop_oneof![
            (inner.clone(), inner.clone()).prop_map(|(a, d)| b(BinOp::BAnd, a, d)),
            (inner.clone(), inner.clone()).prop_map(|(a, d)| b(BinOp::BOr, a, d)),
            (inner.clone(), inner.clone()).prop_map(|(a, d)| b(BinOp::BEq, a, d)),
            inner.prop_map(|a| u(UnOp::Not, a)),
        ]
    })
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(3000),
        ..ProptestConfig::default()
    })]

    #[test]
    fn random_int_expressions_are_contained((bx, pts) in boxes(), guard in bexpr(), e in bexpr()) {
        // A guard that raises, then a bool: raising points must keep boxes undecided.
        let m = module("ints", vec![], vec![
            Stmt::If(guard, vec![Stmt::Return(Ret::Raise(ErrKind::IntOverflow))], vec![]),
            ret(e),
        ]);
        let v = eval_box(&m, bx[0], bx[1], bx[2]);
        for p in &pts {
            let pv = eval_predicate(&m, p[0], p[1], p[2]);
            prop_assert!(point_ok(v, pv), "{:?} box {:?} verdict {:?} but point {:?} gives {:?}", m.predicate.body, bx, v, p, pv);
        }
    }
}

#[test]
fn python_and_is_decided_when_its_second_operand_is_false() {
    use BinOp::*;
    // x in [0, 2] makes `x < 1` unknown; y in [0, 1] makes `y > 5` False.
    let x_lt_1 = || b(FLt, l(0), f(1.0));
    let y_gt_5 = || b(FGt, l(1), f(5.0));
    // `t = x < 1 and y > 5` as a value: t = a; if t: t = b.
    let value = module(
        "and_value",
        vec![Ty::Bool],
        vec![
            Stmt::Set(3, x_lt_1()),
            Stmt::If(l(3), vec![Stmt::Set(3, y_gt_5())], vec![]),
            ret(l(3)),
        ],
    );
    // `return x < 1 and y > 5`: if a: return b else: return a.
    let returned = module(
        "and_return",
        vec![],
        vec![Stmt::If(x_lt_1(), vec![ret(y_gt_5())], vec![ret(x_lt_1())])],
    );
    // `or` the other way round: if not a: return b else: return a.
    let or = module(
        "or_return",
        vec![],
        vec![Stmt::If(
            u(UnOp::Not, x_lt_1()),
            vec![ret(y_gt_5())],
            vec![ret(x_lt_1())],
        )],
    );
    for m in [&value, &returned] {
        assert_eq!(
            eval_box(m, (0.0, 2.0), (0.0, 1.0), (0.0, 0.0)),
            BoxVerdict::Allowed,
            "{}",
            m.object
        );
        // With y > 5 unknown too, the answer is unknown.
        assert_eq!(
            eval_box(m, (0.0, 2.0), (0.0, 10.0), (0.0, 0.0)),
            BoxVerdict::Unknown
        );
    }
    // x < 1 or y > 5 with x in [0, 2], y in [0, 1]: True for x < 1, False else.
    assert_eq!(
        eval_box(&or, (0.0, 2.0), (0.0, 1.0), (0.0, 0.0)),
        BoxVerdict::Unknown
    );
    assert_eq!(
        eval_box(&or, (0.0, 0.5), (0.0, 10.0), (0.0, 0.0)),
        BoxVerdict::Forbidden
    );
    // A fact dies when what it read changes: t = x < 1; x2 = ...; the refinement of
    // `t` must not survive a new value of the slot it was computed from.
    let stale = module(
        "stale",
        vec![Ty::Bool, Ty::F64],
        vec![
            Stmt::Set(4, l(0)),
            Stmt::Set(3, b(FLt, l(4), f(1.0))),
            Stmt::Set(4, f(5.0)),
            Stmt::If(
                b(FLt, l(4), f(1.0)),
                vec![ret(Expr::B(true))],
                vec![ret(l(3))],
            ),
        ],
    );
    // 5 < 1 is False, so the else branch returns t = x < 1: unknown on x in [0, 2].
    assert_eq!(
        eval_box(&stale, (0.0, 2.0), (0.0, 1.0), (0.0, 0.0)),
        BoxVerdict::Unknown
    );
}

/// Bool expressions over float comparisons of the parameters and bool locals 3..6.
fn bool_prog_expr() -> impl Strategy<Value = Expr> {
    let atom = prop_oneof![
        (0u16..3, -2.0f64..2.0).prop_map(|(s, c)| b(BinOp::FLt, l(s), f(c))),
        (3u16..6).prop_map(l),
    ];
    atom.prop_recursive(2, 6, 2, |inner| {
        prop_oneof![
            (inner.clone(), inner.clone()).prop_map(|(a, d)| b(BinOp::BAnd, a, d)),
            (inner.clone(), inner.clone()).prop_map(|(a, d)| b(BinOp::BOr, a, d)),
            inner.prop_map(|a| u(UnOp::Not, a)),
        ]
    })
}

/// Statements that set bool locals under nested ifs, and sometimes return.
fn bool_prog_stmts() -> impl Strategy<Value = Vec<Stmt>> {
    let leaf = prop_oneof![
        (3u16..6, bool_prog_expr()).prop_map(|(s, e)| Stmt::Set(s, e)),
        bool_prog_expr().prop_map(ret),
    ];
    let stmt = leaf.prop_recursive(3, 16, 3, |inner| {
        (
            bool_prog_expr(),
            prop::collection::vec(inner.clone(), 0..3),
            prop::collection::vec(inner, 0..3),
        )
            .prop_map(|(c, a, d)| Stmt::If(c, a, d))
    });
    prop::collection::vec(stmt, 1..5)
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(3000),
        ..ProptestConfig::default()
    })]

    #[test]
    fn path_facts_keep_boxes_sound((bx, pts) in boxes(), mut body in bool_prog_stmts(), last in bool_prog_expr()) {
        // Branch facts and locals refined by them: never a verdict a point contradicts.
        body.push(ret(last));
        let m = module("facts", vec![Ty::Bool, Ty::Bool, Ty::Bool], body);
        let v = eval_box(&m, bx[0], bx[1], bx[2]);
        for p in &pts {
            let pv = eval_predicate(&m, p[0], p[1], p[2]);
            prop_assert!(point_ok(v, pv), "{:?} box {:?} verdict {:?} but point {:?} gives {:?}", m.predicate.body, bx, v, p, pv);
        }
    }
}

#[test]
fn a_prepared_predicate_answers_exactly_as_the_plain_one() {
    use BinOp::*;
    // A camera-like prefix of constants (trig of constants), then the box-dependent part.
    let cam = module(
        "cam",
        vec![Ty::F64, Ty::F64, Ty::F64],
        vec![
            Stmt::Set(3, c(Fun::Cos, vec![f(0.7)])),
            Stmt::Set(4, b(FMul, l(3), c(Fun::Sin, vec![f(0.3)]))),
            Stmt::Set(5, b(FAdd, b(FMul, l(0), l(3)), b(FMul, l(1), l(4)))),
            ret(b(FLt, l(5), f(1.0))),
        ],
    );
    let p = Prepared::new(cam.clone());
    assert_eq!(p.hoisted(), 2, "cos(0.7) and sin(0.3) are evaluated once");
    let mut modules = corpus();
    modules.push(cam);
    let mut rng = Rng(0x2545_F491_4F6C_DD1D);
    let mut unit = || rng.unit();
    for m in modules {
        let p = Prepared::new(m.clone());
        let mut boxes = Vec::new();
        for _ in 0..2000 {
            let mut bx = [0.0; 6];
            for a in 0..3 {
                let lo = -4.0 + 8.0 * unit();
                bx[2 * a] = lo;
                bx[2 * a + 1] = lo + 3.0 * unit() * unit();
            }
            assert_eq!(
                p.eval_bounds(bx),
                eval_bounds(&m, bx),
                "{} {bx:?}",
                m.object
            );
            boxes.push(bx);
        }
        // A batch reuses the evaluator's buffers from box to box: nothing of one box
        // may reach the next.
        for (bx, v) in boxes
            .iter()
            .zip(p.verdicts(boxes.iter().copied(), ErrorPoints::Unknown))
        {
            assert_eq!(v, eval_bounds(&m, *bx), "{} {bx:?} in a batch", m.object);
        }
    }
}

#[test]
fn a_fact_about_zero_is_not_a_fact_about_minus_zero() {
    use BinOp::*;
    // `if atan2(0.0, x) > 0: return atan2(-0.0, x) > 0 else: return True` with x < 0:
    // the condition is pi > 0, the returned value -pi > 0, so every point is allowed.
    // The two expressions differ only in the sign of a zero, which a value comparison
    // of the constants does not see: taking the first's fact for the second made the
    // box Forbidden (intervals do not track a zero's sign: the condition is unknown).
    let cond = |zero: f64| b(FGt, c(Fun::Atan2, vec![f(zero), l(0)]), f(0.0));
    let m = module(
        "signed_zero",
        vec![],
        vec![Stmt::If(
            cond(0.0),
            vec![ret(cond(-0.0))],
            vec![ret(Expr::B(true))],
        )],
    );
    let bx = [(-2.0, -1.0), (0.0, 1.0), (0.0, 1.0)];
    let v = eval_box(&m, bx[0], bx[1], bx[2]);
    for x in [-2.0, -1.5, -1.0] {
        let p = eval_predicate(&m, x, 0.5, 0.5);
        assert_eq!(p, EvalVerdict::Allowed);
        assert!(
            point_ok(v, p),
            "box says {v:?}, the point ({x}, 0.5, 0.5) {p:?}"
        );
    }
}

/// `copysign(1, x + 0.0) * copysign(1, x + -0.0)` is -1 at x = -0.0: not a square, so
/// `>= 0` is not proved on a box that holds -0.0 (the derived `==` on expressions
/// says `F(0.0) == F(-0.0)`; squares are recognised by `Expr::same`).
#[test]
fn a_product_of_zeros_of_two_signs_is_not_a_square() {
    use stpr_ir::{BinOp, Expr, Func, Module, Ret, Stmt, Ty};
    let sign = |z: f64| {
        Expr::Bin(
            BinOp::FCopysign,
            Box::new(Expr::F(1.0)),
            Box::new(Expr::Bin(
                BinOp::FAdd,
                Box::new(Expr::Local(0)),
                Box::new(Expr::F(z)),
            )),
        )
    };
    let product = Expr::Bin(BinOp::FMul, Box::new(sign(0.0)), Box::new(sign(-0.0)));
    let m = Module {
        object: "z".into(),
        predicate: Func {
            params: 3,
            locals: vec![Ty::F64; 3],
            body: vec![Stmt::Return(Ret::Value(vec![Expr::Bin(
                BinOp::FGe,
                Box::new(product),
                Box::new(Expr::F(0.0)),
            )]))],
        },
        bbox: None,
    };
    assert_eq!(
        stpr_ir::eval_predicate(&m, -0.0, 0.0, 0.0),
        stpr_ir::EvalVerdict::Allowed
    );
    let v = stpr_ir::interval::eval_box(&m, (-1.0, 1.0), (0.0, 0.0), (0.0, 0.0));
    assert_eq!(v, stpr_ir::interval::BoxVerdict::Unknown);
}

/// A box on which every point raises is Forbidden for planning and Unknown for the
/// exact reading; a box where some point returns False stays Unknown in both; a box
/// where the only error is the tier's own (an int past i64) is never Forbidden.
#[test]
fn error_barriers_are_forbidden_only_when_no_point_returns_false() {
    use BinOp::*;
    // return 1.0 / x > 5.0, with the lowering's ZeroDivisionError check.
    let zerodiv = module(
        "zerodiv",
        vec![],
        vec![
            Stmt::If(
                b(FEq, l(0), f(0.0)),
                vec![Stmt::Return(Ret::Raise(ErrKind::ZeroDivision))],
                vec![],
            ),
            ret(b(FGt, b(FDiv, f(1.0), l(0)), f(5.0))),
        ],
    );
    let planning = |m: &Module, bx: [f64; 6]| {
        Prepared::new(m.clone())
            .verdicts([bx], ErrorPoints::Forbidden)
            .next()
            .unwrap()
    };
    let on_the_line = [0.0, 0.0, -1.0, 1.0, 0.0, 1.0];
    assert_eq!(planning(&zerodiv, on_the_line), BoxVerdict::Forbidden);
    assert_eq!(eval_bounds(&zerodiv, on_the_line), BoxVerdict::Unknown);
    // 1/x > 5 on x in [0.01, 0.1]: every point returns True, in both readings.
    let near = [0.01, 0.1, -1.0, 1.0, 0.0, 1.0];
    assert_eq!(planning(&zerodiv, near), BoxVerdict::Forbidden);
    assert_eq!(eval_bounds(&zerodiv, near), BoxVerdict::Forbidden);
    // Across the line: negative x returns False.
    assert_eq!(
        planning(&zerodiv, [-0.1, 0.1, -1.0, 1.0, 0.0, 1.0]),
        BoxVerdict::Unknown
    );
    // Only the tier's own limit: never read as Python's answer.
    let overflow = module(
        "overflow",
        vec![],
        vec![Stmt::Return(Ret::Raise(ErrKind::IntOverflow))],
    );
    assert_eq!(planning(&overflow, on_the_line), BoxVerdict::Unknown);
}

/// A box that straddles atan2's branch cut gets the two narrow angle ranges near -pi
/// and pi, not all of [-pi, pi]: a sector test away from the cut is decided there, as
/// the points say (checked on a grid that includes y = +0.0 and -0.0), and a sector
/// that holds the cut's angle stays undecided or forbidden, never allowed.
#[test]
fn boxes_across_the_atan2_cut_are_decided_from_both_sides() {
    use BinOp::*;
    let pi = std::f64::consts::PI;
    // a = atan2(y, x); return lo <= a <= hi, and the same with the angle normalised
    // to [0, 2 pi) as LLMs write it: (a + 2 pi) % (2 pi).
    let sector = |lo: f64, hi: f64, normalise: bool| {
        let a = c(Fun::Atan2, vec![l(1), l(0)]);
        let a = if normalise {
            c(Fun::PyMod, vec![b(FAdd, a, f(2.0 * pi)), f(2.0 * pi)])
        } else {
            a
        };
        module(
            "sector",
            vec![Ty::F64],
            vec![
                Stmt::Set(3, a),
                ret(b(BAnd, b(FLe, f(lo), l(3)), b(FLe, l(3), f(hi)))),
            ],
        )
    };
    let bx = [-2.0, -1.0, -0.01, 0.01, 0.0, 0.0];
    let points: Vec<[f64; 3]> = (0..=20)
        .flat_map(|i| {
            [-0.01, -1e-300, -0.0, 0.0, 1e-300, 0.01]
                .into_iter()
                .map(move |y| [-2.0 + i as f64 * 0.05, y, 0.0])
        })
        .collect();
    for (m, want) in [
        (sector(0.0, pi / 2.0, false), BoxVerdict::Allowed),
        (sector(0.0, pi / 2.0, true), BoxVerdict::Allowed),
        (sector(-pi / 2.0, 0.0, false), BoxVerdict::Allowed),
        (
            sector(pi / 2.0, 3.0 * pi / 2.0, true),
            BoxVerdict::Forbidden,
        ),
        (sector(3.0, 4.0, false), BoxVerdict::Unknown),
    ] {
        let v = eval_bounds(&m, bx);
        assert_eq!(v, want, "{:?}", m.predicate.body);
        for p in &points {
            let pv = eval_predicate(&m, p[0], p[1], p[2]);
            assert!(point_ok(v, pv), "{v:?} but {p:?} gives {pv:?}");
        }
    }
}

/// Past libm's overflow threshold `exp` is +inf at every point, so a box there is
/// certain to overflow (the lowering's OverflowError check is then certain), while a box
/// reaching below the threshold is not.
#[test]
fn exp_past_the_overflow_threshold_is_infinite_on_the_whole_box() {
    use BinOp::*;
    let m = module(
        "exp",
        vec![],
        vec![ret(b(FEq, c(Fun::Exp, vec![l(0)]), f(f64::INFINITY)))],
    );
    assert_eq!(
        eval_bounds(&m, [709.79, 800.0, 0.0, 0.0, 0.0, 0.0]),
        BoxVerdict::Forbidden
    );
    assert_eq!(
        eval_bounds(&m, [709.0, 800.0, 0.0, 0.0, 0.0, 0.0]),
        BoxVerdict::Unknown
    );
    for x in [709.79, 750.0, 800.0] {
        assert_eq!(
            eval_predicate(&m, x, 0.0, 0.0),
            EvalVerdict::Forbidden,
            "{x}"
        );
    }
    assert_eq!(eval_predicate(&m, 709.78, 0.0, 0.0), EvalVerdict::Allowed);
}
