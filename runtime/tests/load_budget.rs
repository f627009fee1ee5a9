//! Limits that must hold inside a load and inside one call: a compile the load cannot
//! afford falls back to the interpreter, and points a compiled call hands to the
//! interpreter share that call's deadline and are timed once.

use std::time::{Duration, Instant};

use stpr_runtime::compiled::{COMPILE_NANOS_PER_OPERATOR, MAX_COMPILED_OPERATORS};
use stpr_runtime::{Limits, Sandbox, Tier, TierUsed, Verdict};

mod common;

fn sandbox(limits: Limits) -> Sandbox {
    common::test_sandbox(limits, Tier::Auto)
}

/// `terms` straight-line `math.exp` terms: the shape of a predicate Cranelift takes
/// seconds to compile as one function.
fn exp_terms(terms: usize) -> String {
    let mut src = String::from("import math\ndef is_in_constraints_heat(x, y, z):\n    s = 0.0\n");
    for k in 0..terms {
        src.push_str(&format!(
            "    s += math.exp(x - {}.{:03})\n",
            k / 100,
            k % 1000
        ));
    }
    src.push_str("    return s > 1.5\n");
    src
}

#[test]
fn a_predicate_too_large_to_compile_runs_interpreted_and_says_why() {
    let tight = sandbox(Limits {
        deadline: Duration::from_millis(1000),
        ..Limits::default()
    });
    let roomy = sandbox(Limits {
        deadline: Duration::from_secs(60),
        predicate_time: Duration::from_secs(120),
        // 1,300 calls of math.exp a point on the interpreter.
        fuel_per_point: 2_000_000_000,
        fuel_per_batch: 4_000_000_000,
        ..Limits::default()
    });
    let src = exp_terms(1300);
    assert!(src.len() > 35_000);
    let mut p = roomy.load(&src, None).expect("loads");
    assert_eq!(p.tier(), TierUsed::Interpreted);
    let why = p.tier_reason().unwrap_or_default().to_owned();
    assert!(why.contains("compile cap"), "{why}");
    // It still answers, on the interpreter: the terms at x = 0 sum to over 1.5.
    let e = p.evaluate(&[[0.0, 0.0, 0.0], [-50.0, 0.0, 0.0]]);
    assert_eq!(e.verdicts, [Verdict::Forbidden, Verdict::Allowed]);

    // The cap is what the load's time left can pay for: a predicate of about 30,000
    // operators compiles within a 60 s deadline, never within 1 s (at most 25,000).
    let middle = exp_terms(200);
    let c = roomy.load(&middle, None).unwrap();
    assert_eq!(c.tier(), TierUsed::Compiled, "{:?}", c.tier_reason());
    let i = tight.load(&middle, None).unwrap();
    assert_eq!(i.tier(), TierUsed::Interpreted);
    let why = i.tier_reason().unwrap_or_default();
    if why.contains("deadline passed") {
        // The lowering alone used the second up (a very loaded machine): no compile.
        return;
    }
    assert!(why.contains("compile cap"), "{why}");
    let cap: u64 = why
        .split("compile cap of ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|n| n.parse().ok())
        .expect("the cap is named");
    // What one second pays for, below the fixed cap.
    assert!(cap <= 1_000_000_000 / COMPILE_NANOS_PER_OPERATOR, "{why}");
    assert!(cap < MAX_COMPILED_OPERATORS, "{why}");
}

#[test]
fn points_handed_to_the_interpreter_are_timed_once() {
    let sb = sandbox(Limits::default());
    // Where |int(x)| >= 2 the product leaves 64 bits: the interpreter answers.
    let src = "def is_in_constraints_big(x, y, z):\n    return int(x) * 2 ** 62 > y\n";
    let mut p = sb.load(src, None).unwrap();
    assert_eq!(p.tier(), TierUsed::Compiled, "{:?}", p.tier_reason());
    let pts: Vec<[f64; 3]> = (0..4000)
        .map(|i| [f64::from(i % 17) - 8.0, f64::from(i % 5), 0.0])
        .collect();
    let before = p.audit().wall_seconds;
    let t0 = Instant::now();
    let e = p.evaluate(&pts);
    let took = t0.elapsed().as_secs_f64();
    let counted = p.audit().wall_seconds - before;
    assert!(e.verdicts.iter().all(|v| !matches!(v, Verdict::Error(_))));
    // The audit cannot have spent more time than passed (it counted the interpreter's
    // part twice when the nested run kept its own clock).
    assert!(
        counted <= took + 1e-3,
        "audit {counted} s, the call took {took} s"
    );
    assert!(counted > 0.0);
}
