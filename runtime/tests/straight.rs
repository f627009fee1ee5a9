//! The code generator runs a predicate's early returns, assignment-only `if`s and
//! final two-way return without branches (selects, see codegen's `straight_verdict`).
//! Random programs of exactly those shapes, compiled and run under wasmtime, must
//! answer every point as the reference evaluator does: the first return in program
//! order wins, each side of an `if` sees what it would have seen, errors stay errors,
//! and only error checks that cannot fire are dropped (codegen's `prune`).

mod common;

use common::Rng;
use stpr_ir::{BinOp, ErrKind, Expr, Fun, Func, Module, Ret, Stmt, Ty, UnOp};
use stpr_runtime::compiled;
use wasmtime::{Config, Engine, Linker, Store};

/// Slots: x, y, z (0-2), then F64 slots 3..3+F, then Bool slots.
const F: u16 = 4;
const B: u16 = 3;

fn f_slot(r: &mut Rng) -> u16 {
    (r.next() % (3 + F as u64)) as u16
}
fn b_slot(r: &mut Rng) -> u16 {
    3 + F + (r.next() % B as u64) as u16
}

fn f_expr(r: &mut Rng, depth: u32) -> Expr {
    if depth == 0 || r.next().is_multiple_of(3) {
        return match r.next() % 3 {
            0 => Expr::F((r.unit() - 0.5) * 4.0),
            _ => Expr::Local(f_slot(r)),
        };
    }
    match r.next() % 9 {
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
    if depth == 0 || r.next().is_multiple_of(3) {
        return Expr::Local(b_slot(r));
    }
    match r.next() % 4 {
        0 => Expr::Un(UnOp::Not, Box::new(b_expr(r, depth - 1))),
        1 => Expr::Bin(
            [BinOp::BAnd, BinOp::BOr][(r.next() % 2) as usize],
            Box::new(b_expr(r, depth - 1)),
            Box::new(b_expr(r, depth - 1)),
        ),
        _ => Expr::Bin(
            [BinOp::FLt, BinOp::FGe, BinOp::FGt][(r.next() % 3) as usize],
            Box::new(f_expr(r, depth - 1)),
            Box::new(f_expr(r, depth - 1)),
        ),
    }
}

fn set(r: &mut Rng) -> Stmt {
    if r.next().is_multiple_of(2) {
        Stmt::Set(3 + (r.next() % F as u64) as u16, f_expr(r, 2))
    } else {
        Stmt::Set(b_slot(r), b_expr(r, 2))
    }
}

fn sets(r: &mut Rng, n: u64) -> Vec<Stmt> {
    (0..r.next() % n).map(|_| set(r)).collect()
}

fn ret(r: &mut Rng) -> Ret {
    match r.next() % 5 {
        0 => Ret::Raise(ErrKind::Overflow),
        1 => Ret::NotBool,
        _ => Ret::Value(vec![b_expr(r, 2)]),
    }
}

/// Assignments, early returns and assignment-only `if`s, then a final return or
/// two-way return.
fn program(r: &mut Rng) -> Module {
    let mut body = Vec::new();
    for _ in 0..2 + r.next() % 8 {
        body.push(match r.next() % 4 {
            0 => set(r),
            1 => Stmt::If(b_expr(r, 2), vec![Stmt::Return(ret(r))], vec![]),
            // The checks the lowering writes (a domain error, an overflow), which the
            // code generator drops where the slot's sign says they cannot fire.
            2 => {
                let v = Box::new(Expr::Local(3 + (r.next() % F as u64) as u16));
                let c = if r.next().is_multiple_of(2) {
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
    body.push(if r.next().is_multiple_of(2) {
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

#[test]
fn branchless_code_answers_as_the_reference_evaluator() {
    let mut c = Config::new();
    c.consume_fuel(true).epoch_interruption(true);
    let engine = Engine::new(&c).unwrap();
    let mut linker = Linker::new(&engine);
    compiled::define_math(&mut linker).unwrap();
    let mut r = Rng(0x0005_EED0_F1F5);
    let (mut programs, mut pruning, mut verdicts) = (0, 0, [0usize; 4]);
    for case in 0..400 {
        let m = program(&mut r);
        if stpr_ir::validate(&m, &stpr_ir::Limits::default()).is_err() {
            continue;
        }
        programs += 1;
        let mut pruned = m.predicate.clone();
        compiled::prune::prune(&mut pruned);
        pruning += (pruned != m.predicate) as usize;
        let bytes = stpr_ir::encode(&m);
        let c = compiled::compile(&engine, &engine, &bytes).unwrap();
        let mut store = Store::new(&engine, ());
        store.set_fuel(u64::MAX / 2).unwrap();
        store.set_epoch_deadline(u64::MAX / 2);
        let inst = c.instantiate(&mut store, &linker).unwrap();
        let pts: Vec<[f64; 3]> = (0..200)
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
        for (p, &got) in pts.iter().zip(&out) {
            let want = stpr_ir::eval_predicate(&m, p[0], p[1], p[2]).code();
            assert_eq!(
                got, want,
                "case {case} at {p:?}: compiled {got}, reference {want}\n{:#?}",
                m.predicate.body
            );
            verdicts[want as usize] += 1;
        }
    }
    assert!(programs > 300, "only {programs} random programs validated");
    assert!(pruning > 20, "only {pruning} programs lost a check");
    // Every kind of answer was met, so none of the select paths went untested.
    assert!(verdicts.iter().all(|&n| n > 1000), "{verdicts:?}");
}
