//! The generated code's shape: branches and calls left in `eval`.

use super::*;
use stpr_ir::{BinOp, Expr, Fun, Func, Module, Ret, Stmt, Ty, UnOp};

/// Operators of `eval` (the first code entry, the predicate inlined) that `pick`s.
fn ops_in_eval(wasm: &[u8], pick: fn(&wasmparser::Operator) -> bool) -> usize {
    use wasmparser::{Parser, Payload};
    for p in Parser::new(0).parse_all(wasm) {
        if let Payload::CodeSectionEntry(body) = p.unwrap() {
            let mut ops = body.get_operators_reader().unwrap();
            let mut n = 0;
            while !ops.eof() {
                n += pick(&ops.read().unwrap()) as usize;
            }
            return n;
        }
    }
    0
}

fn calls_in_predicate(wasm: &[u8]) -> usize {
    ops_in_eval(wasm, |o| matches!(o, wasmparser::Operator::Call { .. }))
}

/// Branches in the loop of `eval` (`if`, `br_if`) other than the loop's exit and
/// the choice of the two-lane pass.
fn branches_in_loop(wasm: &[u8]) -> usize {
    use wasmparser::Operator;
    let two_lanes = ops_in_eval(wasm, |o| matches!(o, Operator::V128Load { .. })) > 0;
    ops_in_eval(wasm, |o| {
        matches!(o, Operator::If { .. } | Operator::BrIf { .. })
    }) - 1
        - two_lanes as usize
}

/// The camera-cone shape: `ok = a or b` (an assignment-only `if`), an early
/// `return False`, an error check, and a two-way return.
#[test]
fn early_returns_and_short_circuits_compile_without_branches() {
    let (x, y) = (|| Expr::Local(0), || Expr::Local(1));
    let lt = |a: Expr, v: f64| Expr::Bin(BinOp::FLt, Box::new(a), Box::new(Expr::F(v)));
    let body = vec![
        Stmt::Set(3, lt(x(), 0.3)),
        Stmt::If(
            Expr::Un(UnOp::Not, Box::new(Expr::Local(3))),
            vec![Stmt::Set(3, lt(Expr::Un(UnOp::FNeg, Box::new(x())), -9.0))],
            vec![],
        ),
        Stmt::If(
            Expr::Local(3),
            vec![Stmt::Return(Ret::Value(vec![Expr::B(false)]))],
            vec![],
        ),
        Stmt::If(
            lt(y(), -100.0),
            vec![Stmt::Return(Ret::Raise(stpr_ir::ErrKind::MathDomain))],
            vec![],
        ),
        Stmt::If(
            lt(y(), 1.0),
            vec![Stmt::Return(Ret::Value(vec![lt(x(), 2.0)]))],
            vec![Stmt::Return(Ret::Value(vec![Expr::Local(3)]))],
        ),
    ];
    let m = |body: Vec<Stmt>| Module {
        object: "o".into(),
        predicate: Func {
            params: 3,
            locals: vec![Ty::F64, Ty::F64, Ty::F64, Ty::Bool],
            body,
        },
        bbox: None,
    };
    assert_eq!(branches_in_loop(&generate(&m(body.clone()), true)), 0);
    // A loop label keeps its branches (the exit is a branch by nature).
    let mut looped = vec![Stmt::Block(vec![Stmt::If(
        lt(x(), 0.0),
        vec![Stmt::Exit(0)],
        vec![],
    )])];
    looped.extend(body);
    assert!(branches_in_loop(&generate(&m(looped), true)) > 0);
}

#[test]
fn squaring_is_a_multiply_and_other_powers_call_pow() {
    let pred = |y: f64| Module {
        object: "o".into(),
        predicate: Func {
            params: 3,
            locals: vec![Ty::F64; 3],
            body: vec![Stmt::Return(Ret::Value(vec![Expr::Bin(
                BinOp::FGt,
                Box::new(Expr::Call(Fun::Pow, vec![Expr::Local(0), Expr::F(y)])),
                Box::new(Expr::F(1.0)),
            )]))],
        },
        bbox: None,
    };
    assert_eq!(calls_in_predicate(&generate(&pred(2.0), true)), 0);
    // A call out of the module: no two-lane pass, one call.
    assert_eq!(calls_in_predicate(&generate(&pred(3.0), true)), 1);
    // The equality the shortcut rests on, at the awkward values.
    for x in [
        0.0,
        -0.0,
        1.0,
        -1.0,
        1e200,
        -1e-200,
        5e-324,
        f64::INFINITY,
        f64::NEG_INFINITY,
        1.1,
        -3.7,
    ] {
        assert_eq!(
            stpr_ir::mathlib::pow(x, 2.0).to_bits(),
            (x * x).to_bits(),
            "{x}"
        );
    }
    assert!(stpr_ir::mathlib::pow(f64::NAN, 2.0).is_nan());
}
