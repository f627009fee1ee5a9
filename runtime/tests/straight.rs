//! The code generator runs a predicate's early returns, assignment-only `if`s and
//! final two-way return without branches (selects, see codegen's `straight_verdict`).
//! Random programs of exactly those shapes, compiled and run under wasmtime, must
//! answer every point as the reference evaluator does: the first return in program
//! order wins, each side of an `if` sees what it would have seen, errors stay errors,
//! and only error checks that cannot fire are dropped (`stpr_ir::prune`).

mod common;

use stpr_ir::{BinOp, ErrKind, Expr, Fun, Func, Module, Ret, Stmt, Ty, UnOp};
use stpr_runtime::compiled;
use stpr_testkit::rng::Rng;
use wasmtime::{Config, Engine, Linker, Store};

/// Slots: x, y, z (0-2), then F64 slots 3..3+F, then Bool slots.
const F: u16 = 4;
const B: u16 = 3;
/// Then I64 slots.
const I: u16 = 2;

fn f_slot(r: &mut Rng) -> u16 {
    (r.next_u64() % (3 + F as u64)) as u16
}
fn b_slot(r: &mut Rng) -> u16 {
    3 + F + (r.next_u64() % B as u64) as u16
}
fn i_slot(r: &mut Rng) -> u16 {
    3 + F + B + (r.next_u64() % I as u64) as u16
}

fn f_expr(r: &mut Rng, depth: u32) -> Expr {
    if depth == 0 || r.next_u64().is_multiple_of(3) {
        return match r.next_u64() % 3 {
            0 => Expr::F((r.unit() - 0.5) * 4.0),
            _ => Expr::Local(f_slot(r)),
        };
    }
    // Math calls and int/float conversions keep a program off the two-lane pass:
    // only in some programs.
    let k = r.next_u64() % 15;
    let k = if k >= 12 && !CALLS.get() { k - 3 } else { k };
    match k {
        // The operations the two-lane pass writes otherwise than as one f64x2 op.
        9 => Expr::Bin(
            BinOp::FDiv,
            Box::new(f_expr(r, depth - 1)),
            Box::new(f_expr(r, depth - 1)),
        ),
        10 => Expr::Bin(
            BinOp::FCopysign,
            Box::new(f_expr(r, depth - 1)),
            Box::new(f_expr(r, depth - 1)),
        ),
        11 => {
            let op = [UnOp::FFloor, UnOp::FNearest, UnOp::FCeil, UnOp::FTrunc]
                [(r.next_u64() % 4) as usize];
            Expr::Un(op, Box::new(f_expr(r, depth - 1)))
        }
        12 => {
            let fun = [Fun::Atan2, Fun::Hypot][(r.next_u64() % 2) as usize];
            Expr::Call(fun, vec![f_expr(r, depth - 1), f_expr(r, depth - 1)])
        }
        13 => Expr::Call(Fun::Sin, vec![f_expr(r, depth - 1)]),
        14 => {
            let to_int = |e: Expr| Expr::Un(UnOp::FToI, Box::new(e));
            let op = [BinOp::IAdd, BinOp::IMul][(r.next_u64() % 2) as usize];
            let sum = Expr::Bin(
                op,
                Box::new(to_int(f_expr(r, depth - 1))),
                Box::new(to_int(f_expr(r, depth - 1))),
            );
            Expr::Un(UnOp::IToF, Box::new(sum))
        }
        0 => Expr::Un(UnOp::FAbs, Box::new(f_expr(r, depth - 1))),
        5 => Expr::Un(UnOp::FSqrt, Box::new(f_expr(r, depth - 1))),
        6 => Expr::Un(UnOp::FNeg, Box::new(f_expr(r, depth - 1))),
        7 => Expr::Call(Fun::Exp, vec![f_expr(r, depth - 1)]),
        8 => Expr::Call(Fun::Pow, vec![f_expr(r, depth - 1), Expr::F(2.0)]),
        1 => Expr::Select(
            Box::new(b_expr(r, depth - 1)),
            Box::new(f_expr(r, depth - 1)),
            Box::new(f_expr(r, depth - 1)),
        ),
        k => {
            let op = [BinOp::FAdd, BinOp::FSub, BinOp::FMul][k as usize - 2];
            Expr::Bin(
                op,
                Box::new(f_expr(r, depth - 1)),
                Box::new(f_expr(r, depth - 1)),
            )
        }
    }
}

fn b_expr(r: &mut Rng, depth: u32) -> Expr {
    if depth == 0 || r.next_u64().is_multiple_of(3) {
        return match r.next_u64() % 6 {
            0 => Expr::B(r.next_u64().is_multiple_of(2)),
            _ => Expr::Local(b_slot(r)),
        };
    }
    match r.next_u64() % 9 {
        8 => Expr::Select(
            Box::new(b_expr(r, depth - 1)),
            Box::new(b_expr(r, depth - 1)),
            Box::new(b_expr(r, depth - 1)),
        ),
        6 => {
            let op = comparison(r, Ty::I64);
            Expr::Bin(
                op,
                Box::new(i_expr(r, depth - 1)),
                Box::new(i_expr(r, depth - 1)),
            )
        }
        7 => {
            let op = [UnOp::FIsFinite, UnOp::FIsInf][(r.next_u64() % 2) as usize];
            Expr::Un(op, Box::new(f_expr(r, depth - 1)))
        }
        4 => Expr::Un(UnOp::FIsNan, Box::new(f_expr(r, depth - 1))),
        5 => Expr::Bin(
            BinOp::BEq,
            Box::new(b_expr(r, depth - 1)),
            Box::new(b_expr(r, depth - 1)),
        ),
        0 => Expr::Un(UnOp::Not, Box::new(b_expr(r, depth - 1))),
        1 => Expr::Bin(
            [BinOp::BAnd, BinOp::BOr][(r.next_u64() % 2) as usize],
            Box::new(b_expr(r, depth - 1)),
            Box::new(b_expr(r, depth - 1)),
        ),
        _ => {
            let op = comparison(r, Ty::F64);
            Expr::Bin(
                op,
                Box::new(f_expr(r, depth - 1)),
                Box::new(f_expr(r, depth - 1)),
            )
        }
    }
}

/// One of the comparisons of `t`s, at random.
fn comparison(r: &mut Rng, t: Ty) -> BinOp {
    let ops: Vec<BinOp> = BinOp::ALL
        .into_iter()
        .filter(|o| o.signature() == (t, Ty::Bool))
        .collect();
    ops[(r.next_u64() % ops.len() as u64) as usize]
}

/// Ints made without a float conversion (which would keep a program off the two-lane
/// pass): small and extreme constants and bools as ints, under wrapping `+ - *`,
/// negation and abs.
fn i_expr(r: &mut Rng, depth: u32) -> Expr {
    if depth == 0 || r.next_u64().is_multiple_of(3) {
        return match r.next_u64() % 4 {
            0 => Expr::I([-3, -1, 0, 2, 5, i64::MAX, i64::MIN][(r.next_u64() % 7) as usize]),
            1 => Expr::Local(i_slot(r)),
            _ => Expr::Un(UnOp::BToI, Box::new(b_expr(r, 0))),
        };
    }
    match r.next_u64() % 6 {
        5 => Expr::Select(
            Box::new(b_expr(r, depth - 1)),
            Box::new(i_expr(r, depth - 1)),
            Box::new(i_expr(r, depth - 1)),
        ),
        0 => Expr::Un(UnOp::INeg, Box::new(i_expr(r, depth - 1))),
        1 => Expr::Un(UnOp::IAbs, Box::new(i_expr(r, depth - 1))),
        k => {
            let op = [BinOp::IAdd, BinOp::ISub, BinOp::IMul][k as usize - 2];
            Expr::Bin(
                op,
                Box::new(i_expr(r, depth - 1)),
                Box::new(i_expr(r, depth - 1)),
            )
        }
    }
}

thread_local! {
    /// Whether the program being drawn may use math calls and conversions.
    static CALLS: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

fn set(r: &mut Rng) -> Stmt {
    match r.next_u64() % 5 {
        0 | 1 => Stmt::Set(3 + (r.next_u64() % F as u64) as u16, f_expr(r, 2)),
        2 => Stmt::Set(i_slot(r), i_expr(r, 2)),
        _ => Stmt::Set(b_slot(r), b_expr(r, 2)),
    }
}

fn sets(r: &mut Rng, n: u64) -> Vec<Stmt> {
    (0..r.next_u64() % n).map(|_| set(r)).collect()
}

fn ret(r: &mut Rng) -> Ret {
    match r.next_u64() % 6 {
        0 => Ret::Raise(ErrKind::Overflow),
        1 => Ret::NotBool,
        2 if r.next_u64().is_multiple_of(3) => Ret::Raise(ErrKind::IntOverflow),
        _ => Ret::Value(vec![b_expr(r, 2)]),
    }
}

/// Assignments, early returns and assignment-only `if`s, then a final return or
/// two-way return.
fn program(r: &mut Rng) -> Module {
    let mut body = Vec::new();
    for _ in 0..2 + r.next_u64() % 8 {
        body.push(match r.next_u64() % 4 {
            0 => set(r),
            1 => Stmt::If(b_expr(r, 2), vec![Stmt::Return(ret(r))], vec![]),
            // The checks the lowering writes (a domain error, an overflow), which the
            // code generator drops where the slot's sign says they cannot fire.
            2 => {
                let v = Box::new(Expr::Local(3 + (r.next_u64() % F as u64) as u16));
                let c = if r.next_u64().is_multiple_of(2) {
                    Expr::Bin(BinOp::FLt, v, Box::new(Expr::F(0.0)))
                } else {
                    Expr::Un(UnOp::FIsInf, v)
                };
                Stmt::If(
                    c,
                    vec![Stmt::Return(Ret::Raise(ErrKind::MathDomain))],
                    vec![],
                )
            }
            _ => Stmt::If(b_expr(r, 2), sets(r, 3), sets(r, 3)),
        });
    }
    if r.next_u64().is_multiple_of(5) {
        // The same shape nested in an `if` that falls through when not taken: the
        // guarded rest's own returns leave the point, its fall-through goes on.
        let mut rest = sets(r, 3);
        rest.push(Stmt::If(b_expr(r, 2), vec![Stmt::Return(ret(r))], vec![]));
        let inner = vec![
            Stmt::If(b_expr(r, 2), vec![Stmt::Return(ret(r))], vec![]),
            set(r),
            Stmt::If(b_expr(r, 2), vec![Stmt::Return(ret(r))], rest),
        ];
        body.push(Stmt::If(b_expr(r, 2), inner, vec![]));
    }
    body.push(if r.next_u64().is_multiple_of(4) {
        // A fast path in front of a rest (the shape stpr_ir::guard makes): the rest
        // runs, in the one-point pass, only where the fast return does not apply.
        let mut rest = sets(r, 3);
        if r.next_u64().is_multiple_of(2) {
            rest.push(Stmt::If(b_expr(r, 2), vec![Stmt::Return(ret(r))], vec![]));
        }
        rest.push(Stmt::Return(ret(r)));
        Stmt::If(b_expr(r, 2), vec![Stmt::Return(ret(r))], rest)
    } else if r.next_u64().is_multiple_of(2) {
        Stmt::Return(ret(r))
    } else {
        let mut a = sets(r, 3);
        a.push(Stmt::Return(ret(r)));
        let mut b = sets(r, 3);
        b.push(Stmt::Return(ret(r)));
        Stmt::If(b_expr(r, 2), a, b)
    });
    let locals = (0..3 + F)
        .map(|_| Ty::F64)
        .chain((0..B).map(|_| Ty::Bool))
        .chain((0..I).map(|_| Ty::I64))
        .collect();
    Module {
        object: "p".into(),
        predicate: Func {
            params: 3,
            locals,
            body,
        },
        bbox: None,
    }
}

/// The sandbox's engine settings that matter here (fuel, epochs), and the `math`
/// imports.
fn engine() -> (Engine, Linker<()>) {
    let mut c = Config::new();
    c.consume_fuel(true).epoch_interruption(true);
    let engine = Engine::new(&c).unwrap();
    let mut linker = Linker::new(&engine);
    compiled::define_math(&mut linker).unwrap();
    (engine, linker)
}

/// `m` compiled and instantiated, with fuel and a deadline that never run out, and
/// whether it has the two-lane pass.
fn instance(
    engine: &Engine,
    linker: &Linker<()>,
    m: &Module,
    passes: compiled::Passes,
) -> (Store<()>, compiled::CompiledInstance, bool) {
    let c = compiled::compile(engine, engine, &stpr_ir::encode(m), passes).unwrap();
    let mut store = Store::new(engine, ());
    store.set_fuel(u64::MAX / 2).unwrap();
    store.set_epoch_deadline(u64::MAX / 2);
    let inst = c.instantiate(&mut store, linker).unwrap();
    (store, inst, has_two_lane_pass(&c.wasm))
}

/// Whether the module reads points two at a time (codegen's two-lane pass).
fn has_two_lane_pass(wasm: &[u8]) -> bool {
    use wasmparser::{Operator, Parser, Payload};
    Parser::new(0).parse_all(wasm).any(|p| match p {
        Ok(Payload::CodeSectionEntry(body)) => {
            let mut ops = body.get_operators_reader().unwrap();
            std::iter::from_fn(|| (!ops.eof()).then(|| ops.read().unwrap()))
                .any(|o| matches!(o, Operator::V128Load { .. }))
        }
        _ => false,
    })
}

/// The two-lane `exp` gives the scalar `exp`'s bits in either lane, whatever the
/// other lane holds: each value below is paired with every kind of neighbour (its
/// special cases are selects there, branches in the scalar form).
#[test]
fn exp_in_two_lanes_gives_the_bits_of_exp() {
    let (engine, linker) = engine();
    // return exp(x) == y or (isnan(exp(x)) and isnan(y))
    let e = || Expr::Call(Fun::Exp, vec![Expr::Local(0)]);
    let y = || Box::new(Expr::Local(1));
    let same = Expr::Bin(
        BinOp::BOr,
        Box::new(Expr::Bin(BinOp::FEq, Box::new(e()), y())),
        Box::new(Expr::Bin(
            BinOp::BAnd,
            Box::new(Expr::Un(UnOp::FIsNan, Box::new(e()))),
            Box::new(Expr::Un(UnOp::FIsNan, y())),
        )),
    );
    let m = Module {
        object: "exp".into(),
        predicate: Func {
            params: 3,
            locals: vec![Ty::F64; 3],
            body: vec![Stmt::Return(Ret::Value(vec![same]))],
        },
        bbox: None,
    };
    let (mut store, inst, paired) = instance(&engine, &linker, &m, compiled::Passes::Paired);
    assert!(paired, "the exp test's module has no two-lane pass");
    let mut xs = vec![
        f64::NAN,
        -f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        0.0,
        -0.0,
        1e-300,
        -1e-300,
        709.0,
        709.78,
        709.79,
        709.8,
        710.0,
        710.5,
        -708.39,
        -708.4,
        -720.0,
        -744.4,
        -745.13,
        -745.2,
        -746.0,
        -746.5,
        f64::MAX,
        f64::MIN,
    ];
    let mut r = Rng(0xE4F0_2A5E);
    xs.extend((0..200).map(|_| (r.unit() - 0.5) * 1500.0));
    let n = xs.len();
    // Orderings by strides prime to n (each visits every value, beside other
    // neighbours), each once as it is and once a point later (in the other lane).
    let strides = [1, 3, 11];
    for s in strides {
        assert!(
            (2..=s).all(|d| s % d != 0 || n % d != 0),
            "{s} shares a factor with {n}"
        );
    }
    for (stride, lead) in strides.into_iter().flat_map(|s| [(s, 0), (s, 1)]) {
        let pts: Vec<[f64; 3]> = (0..lead)
            .map(|_| [0.0, 1.0, 0.0])
            .chain((0..n).map(|i| {
                let x = xs[(i * stride) % n];
                [x, stpr_ir::exp::exp(x), 0.0]
            }))
            .collect();
        let n = pts.len();
        let mut out = vec![0u8; n];
        inst.eval(&mut store, &pts, &mut out).unwrap();
        for (p, v) in pts.iter().zip(&out) {
            assert_eq!(*v, 1, "exp({:e}) in two lanes is not {:e}", p[0], p[1]);
        }
    }
}

#[test]
fn branchless_code_answers_as_the_reference_evaluator() {
    let (engine, linker) = engine();
    let mut r = Rng(0x0005_EED0_F1F5);
    let (mut programs, mut pruning, mut two_lanes, mut guarded, mut nested) = (0, 0, 0, 0, 0);
    let mut verdicts = [0usize; 17];
    for case in 0..800 {
        CALLS.set(case % 3 == 0);
        let m = program(&mut r);
        if stpr_ir::validate(&m, &stpr_ir::Limits::default()).is_err() {
            continue;
        }
        programs += 1;
        let mut pruned = m.predicate.clone();
        stpr_ir::prune::prune(&mut pruned);
        pruning += (pruned != m.predicate) as usize;
        let (mut store, inst, paired) = instance(&engine, &linker, &m, compiled::Passes::Paired);
        two_lanes += paired as usize;
        let nested_guard = |st: &Stmt| match st {
            Stmt::If(_, inner, b) if b.is_empty() && inner.len() == 3 => {
                matches!(inner.last(), Some(Stmt::If(_, a, rest)) if a.len() == 1 && !rest.is_empty())
            }
            _ => false,
        };
        nested += m.predicate.body.iter().any(nested_guard) as usize;
        if let Some(Stmt::If(_, a, rest)) = m.predicate.body.last() {
            // With an `if` in the rest it is no two-way return: paired only guarded.
            let rest_if = rest.iter().any(|st| matches!(st, Stmt::If(..)));
            guarded += (paired && a.len() == 1 && rest_if) as usize;
        }
        let (mut one_store, one_point, _) =
            instance(&engine, &linker, &m, compiled::Passes::Scalar);
        // An odd count: pairs in the two-lane pass, the last point in the scalar one.
        let pts: Vec<[f64; 3]> = (0..201)
            .map(|_| {
                [
                    (r.unit() - 0.5) * 4.0,
                    (r.unit() - 0.5) * 4.0,
                    (r.unit() - 0.5) * 4.0,
                ]
            })
            .collect();
        let mut out = vec![0u8; pts.len()];
        inst.eval(&mut store, &pts, &mut out).unwrap();
        // The one-point pass: the module a load compiles, and the tail of the other.
        let mut alone = vec![0u8; pts.len()];
        one_point.eval(&mut one_store, &pts, &mut alone).unwrap();
        assert_eq!(
            alone, out,
            "case {case}: the one-point and two-lane modules differ"
        );
        for (p, &paired) in pts.iter().zip(&out).take(16) {
            let mut one = [0u8];
            inst.eval(&mut store, std::slice::from_ref(p), &mut one)
                .unwrap();
            assert_eq!(one[0], paired, "case {case} at {p:?}: alone and in a pair");
        }
        for (p, &got) in pts.iter().zip(&out) {
            // An int outside 64 bits is handed to the interpreter (code 16).
            let want = match stpr_ir::eval_predicate(&m, p[0], p[1], p[2]) {
                stpr_ir::EvalVerdict::Raised(ErrKind::IntOverflow) => {
                    compiled::VERDICT_ASK_INTERPRETER
                }
                v => v.code(),
            };
            assert_eq!(
                got, want,
                "case {case} at {p:?}: compiled {got}, reference {want}\n{:#?}",
                m.predicate.body
            );
            verdicts[want as usize] += 1;
        }
    }
    println!("{programs} programs, {two_lanes} with two lanes, {guarded} guarded, {nested} nested");
    assert!(programs > 600, "only {programs} random programs validated");
    assert!(pruning > 20, "only {pruning} programs lost a check");
    assert!(
        two_lanes > 200,
        "only {two_lanes} programs ran two points at a time"
    );
    assert!(
        guarded > 40,
        "only {guarded} programs ran a guarded rest beside two lanes"
    );
    assert!(
        nested > 80,
        "only {nested} programs had a guarded rest in an if"
    );
    // Every kind of answer was met, so none of the select paths went untested.
    assert!(
        verdicts[..4].iter().all(|&n| n > 1000) && verdicts[16] > 100,
        "{verdicts:?}"
    );
}
