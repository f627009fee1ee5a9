//! The load's translation check: a compiled module that answers a probe point
//! differently from the interpreter is never used, and the reason names the point.

use stpr_ir::{BinOp, Expr, Func, Module, Ret, Stmt, Ty};
use stpr_runtime::{Limits, Tier, TierUsed, Verdict};

mod common;
use common::test_sandbox;

const SOURCE: &str = "def is_in_constraints_edge(x, y, z):\n    return x > 0.0\n";

/// `x <op> 0.0` as a compiled predicate named like SOURCE's.
fn translation(op: BinOp) -> Vec<u8> {
    stpr_ir::encode(&Module {
        object: "edge".into(),
        predicate: Func {
            params: 3,
            locals: vec![Ty::F64; 3],
            body: vec![Stmt::Return(Ret::Value(vec![Expr::Bin(
                op,
                Box::new(Expr::Local(0)),
                Box::new(Expr::F(0.0)),
            )]))],
        },
        bbox: None,
    })
}

#[test]
fn a_translation_that_differs_at_a_probe_point_runs_interpreted() {
    let sb = test_sandbox(Limits::default(), Tier::Auto);
    // `>=` differs from `>` only at x = 0 (both zeros): the probes hold the box's
    // centre line and 0.0 / -0.0 on every axis.
    let mut p = sb
        .load_with_translation(SOURCE, None, &translation(BinOp::FGe))
        .unwrap();
    assert_eq!(p.tier(), TierUsed::Interpreted);
    let why = p.tier_reason().unwrap_or_default().to_owned();
    assert!(
        why.contains("differ at (0, ") || why.contains("differ at (-0, "),
        "{why}"
    );
    assert!(
        why.contains("compiled Forbidden, interpreted Allowed"),
        "{why}"
    );
    assert!(p.translation_check_time().is_some());
    // The interpreter answers, and it is CPython's answer.
    let e = p.evaluate(&[[0.0, 1.0, 1.0], [-0.0, 1.0, 1.0], [0.5, 0.0, 0.0]]);
    assert_eq!(
        e.verdicts,
        [Verdict::Allowed, Verdict::Allowed, Verdict::Forbidden]
    );
    assert_eq!(p.audit().points, 3, "the probes are not counted");

    // The faithful translation passes the check and stays compiled.
    let ok = sb
        .load_with_translation(SOURCE, None, &translation(BinOp::FGt))
        .unwrap();
    assert_eq!(ok.tier(), TierUsed::Compiled, "{:?}", ok.tier_reason());
    assert_eq!(ok.audit().points, 0);
    // And a wrong translation is not kept for the next load of the same source.
    let again = sb.load(SOURCE, None).unwrap();
    assert_eq!(again.tier(), TierUsed::Compiled);
}
