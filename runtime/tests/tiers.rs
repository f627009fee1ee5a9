//! The two tiers against each other and against CPython, on the whole corpus
//! (tests/corpus/*.py): each file is loaded on the interpreted tier and on the default
//! (auto) tier, whose IR comes from the sandbox's own lowering inside the guest, and
//! both are run on 100,000 random points plus the edge points. Every verdict must be
//! the same, error vs no error included; with python3 on the machine, CPython's too.

use std::path::{Path, PathBuf};

use stpr_runtime::compiled::Passes;
use stpr_runtime::{PointError, Sandbox, SandboxOptions, Tier, TierUsed, Verdict};

mod common;
use common::verdict_code as code;
use stpr_testkit::points::corpus_points as points;
use stpr_testkit::python::{self, run_on_points};
use stpr_testkit::rng::Rng;

fn sandbox(tier: Tier) -> Sandbox {
    common::test_sandbox(stpr_runtime::Limits::default(), tier)
}

/// The verdicts of `pts`, asked 10,000 at a time.
fn in_calls(p: &mut stpr_runtime::Predicate, pts: &[[f64; 3]]) -> Vec<Verdict> {
    pts.chunks(10_000)
        .flat_map(|c| p.evaluate(c).verdicts)
        .collect()
}

#[test]
fn both_tiers_and_python_agree_on_the_corpus() {
    let files = stpr_testkit::corpus::files();
    assert!(files.len() >= 40);
    let python = python::available();
    // numpy files are compared with CPython only where numpy is installed.
    let numpy = python && python::has_numpy();
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("tiers");
    std::fs::create_dir_all(&out).unwrap();
    let auto = sandbox(Tier::Auto);
    let (mut compiled, mut points_total, mut mismatches, mut py_mismatches) =
        (0, 0usize, 0usize, 0usize);
    let mut failures = Vec::new();
    for (k, f) in files.iter().enumerate() {
        let name = f.file_stem().unwrap().to_string_lossy().into_owned();
        let src = std::fs::read_to_string(f).unwrap();
        let expect_compiled = src
            .lines()
            .next()
            .unwrap_or("")
            .contains("expect: compiled");
        let interp = auto.load_with_tier(&src, None, Tier::Interpreted);
        let comp = auto.load(&src, None);
        let (mut interp, mut comp) = match (interp, comp) {
            (Ok(i), Ok(c)) => (i, c),
            (Err(a), Err(b)) => {
                println!(
                    "{name:32} loads on neither tier: {}",
                    a.audit
                        .message
                        .clone()
                        .unwrap_or_default()
                        .lines()
                        .last()
                        .unwrap_or("")
                );
                assert_eq!(a.audit.outcome, b.audit.outcome, "{name}");
                continue;
            }
            (i, c) => {
                failures.push(format!(
                    "{name}: loads on one tier only: interpreted {:?}, auto {:?}",
                    i.err(),
                    c.err()
                ));
                continue;
            }
        };
        assert_eq!(interp.tier(), TierUsed::Interpreted);
        if comp.tier() != TierUsed::Compiled {
            println!(
                "{name:32} interpreted: {}",
                comp.tier_reason().unwrap_or("")
            );
            if expect_compiled {
                failures.push(format!(
                    "{name}: expected to compile: {:?}",
                    comp.tier_reason()
                ));
            }
            continue;
        }
        compiled += 1;
        assert_eq!(
            interp.info(),
            comp.info(),
            "{name}: load info (bounding box included)"
        );
        let pts = points(0x5eed + k as u64, 100_000);
        // In calls of 10,000 points, as the planner asks: numpy code on the interpreted
        // tier (~420k fuel a point) would run out of one call's fuel on all of them.
        let (a, b) = (in_calls(&mut interp, &pts), in_calls(&mut comp, &pts));
        let mut bad = 0;
        let mut first = None;
        for (i, (va, vb)) in a.iter().zip(&b).enumerate() {
            if va != vb {
                bad += 1;
                first.get_or_insert(format!("{:?}: interpreted {va:?}, compiled {vb:?}", pts[i]));
            }
        }
        let mut py_bad = 0;
        if python && (numpy || !src.contains("import numpy")) {
            let (pfile, vfile) = (
                out.join(format!("{name}.points")),
                out.join(format!("{name}.python")),
            );
            let want = run_on_points(&name, f, &pts, &pfile, &vfile).codes;
            for (i, v) in b.iter().enumerate() {
                if code(v) != want[i] {
                    py_bad += 1;
                    first
                        .get_or_insert(format!("{:?}: compiled {v:?}, python {}", pts[i], want[i]));
                }
            }
        }
        println!(
            "{name:32} compiled ({:.2} ms): {} points, {bad} tier mismatches, {py_bad} vs python3 {}",
            comp.compile_time().map_or(0.0, |t| t.as_secs_f64() * 1e3),
            pts.len(),
            first.unwrap_or_default()
        );
        assert_eq!(comp.audit().tier, TierUsed::Compiled);
        points_total += pts.len();
        mismatches += bad;
        py_mismatches += py_bad;
        if bad + py_bad > 0 {
            failures.push(format!(
                "{name}: {bad} tier mismatches, {py_bad} vs python3"
            ));
        }
    }
    println!(
        "tiers: {} files, {compiled} compiled; {points_total} points per tier, {mismatches} tier mismatches, {py_mismatches} vs python3 (python3 {}, numpy {})",
        files.len(),
        if python { "compared" } else { "not installed" },
        if numpy { "compared" } else { "not installed" }
    );
    assert!(compiled >= 45, "only {compiled} corpus files compiled");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn hostile_ir_is_refused_without_a_crash() {
    use stpr_runtime::compiled::{compile, CompileError, MAX_IR_BYTES};
    let engine = wasmtime::Engine::default();
    let mut rng = Rng(0x1234_5678);
    let mut refused = 0;
    for len in (0..2000).step_by(7) {
        let bytes: Vec<u8> = (0..len).map(|_| rng.next_u64() as u8).collect();
        refused += compile(&engine, &engine, &bytes, Passes::Paired).is_err() as usize;
    }
    assert_eq!(refused, 286, "random bytes compiled");
    // A valid module with one byte changed, at every offset: decoded, validated and
    // compiled or refused, never a panic; and what compiles still runs.
    use stpr_ir::{BinOp, Expr, Fun, Func, Module, Ret, Stmt, Ty};
    let m = Module {
        object: "o".into(),
        predicate: Func {
            params: 3,
            locals: vec![Ty::F64; 4],
            body: vec![
                Stmt::Set(3, Expr::Call(Fun::Exp, vec![Expr::Local(0)])),
                Stmt::If(
                    Expr::Bin(BinOp::FGt, Box::new(Expr::Local(3)), Box::new(Expr::F(2.0))),
                    vec![Stmt::Return(Ret::Value(vec![Expr::B(true)]))],
                    vec![],
                ),
                Stmt::Return(Ret::Value(vec![Expr::Bin(
                    BinOp::FLt,
                    Box::new(Expr::Local(1)),
                    Box::new(Expr::Local(2)),
                )])),
            ],
        },
        bbox: None,
    };
    let good = stpr_ir::encode(&m);
    assert!(compile(&engine, &engine, &good, Passes::Paired).is_ok());
    let mut linker = wasmtime::Linker::new(&engine);
    stpr_runtime::compiled::define_math(&mut linker).unwrap();
    let (mut ok, mut bad) = (0, 0);
    for at in 0..good.len() {
        for v in [0u8, 1, 0x7f, 0xff, rng.next_u64() as u8] {
            let mut b = good.clone();
            b[at] = v;
            // Both kinds of module; the same answers when they compile.
            let mut answers = Vec::new();
            for passes in [Passes::Scalar, Passes::Paired] {
                match compile(&engine, &engine, &b, passes) {
                    Ok(c) => {
                        ok += 1;
                        let mut store = wasmtime::Store::new(&engine, ());
                        let inst = c.instantiate(&mut store, &linker).unwrap();
                        let mut out = [0u8; 3];
                        let pts = [[0.5, 1.0, 2.0], [f64::NAN, 0.0, -0.0], [1e308, -1.0, 0.0]];
                        let ran = inst.eval(&mut store, &pts, &mut out).map(|_| out);
                        answers.push(ran.map_err(|_| ()));
                    }
                    Err(_) => bad += 1,
                }
            }
            if let [a, b] = &answers[..] {
                assert_eq!(
                    a, b,
                    "mutant at byte {at} = {v}: the passes answer otherwise"
                );
            }
        }
    }
    assert!(ok > 0 && bad > 0, "{ok} mutants compiled, {bad} refused");
    let huge = vec![0u8; MAX_IR_BYTES + 1];
    assert!(matches!(
        compile(&engine, &engine, &huge, Passes::Paired),
        Err(CompileError::Invalid(_))
    ));
}

#[test]
fn the_compiled_tier_refuses_what_does_not_compile_and_auto_says_why() {
    // A while loop whose iterations depend on the point cannot be unrolled.
    let src = "def is_in_constraints_w(x, y, z):\n    n = 0\n    while n < x:\n        n += 1\n    return n > 3\n";
    let sb = sandbox(Tier::Compiled);
    let err = sb
        .load(src, None)
        .err()
        .expect("a point-dependent while loop does not compile");
    let msg = err.audit.message.clone().unwrap_or_default();
    assert!(msg.contains("compiled tier was asked for"), "{msg}");
    let p = sb.load_with_tier(src, None, Tier::Auto).unwrap();
    assert_eq!(p.tier(), TierUsed::Interpreted);
    assert!(
        p.tier_reason().is_some_and(|r| r.contains("line")),
        "{:?}",
        p.tier_reason()
    );
    let json = serde_json::to_string(&p.audit()).unwrap();
    assert!(
        json.contains("\"tier\":\"interpreted\"") && json.contains("\"tier_reason\":"),
        "{json}"
    );
}

#[test]
fn a_refusal_quoting_a_long_name_keeps_its_line_and_its_reason() {
    // The lowering's reason names the helper; a name longer than a guest message is
    // cut in its middle in the guest, so the reply still fits and says why.
    let name = format!("h{}", "a".repeat(6000));
    let src = format!(
        "def {name}(x):\n    if x > 0:\n        return 1.0\n    return True\n\n\
         def is_in_constraints_long(x, y, z):\n    return {name}(x) == 1.0\n"
    );
    let p = sandbox(Tier::Auto).load(&src, None).unwrap();
    assert_eq!(p.tier(), TierUsed::Interpreted);
    let why = p.tier_reason().unwrap_or_default();
    assert!(
        why.starts_with("line ") && why.ends_with("returns values of different types"),
        "{why:.300}"
    );
    assert!(why.len() <= 4096 + 16, "{} bytes", why.len());
}

#[test]
fn compiled_errors_carry_pythons_message_and_limits_still_hold() {
    let src = "import math\ndef is_in_constraints_s(x, y, z):\n    return math.sqrt(x) > 1.0\n";
    let sb = sandbox(Tier::Compiled);
    let mut p = sb.load(src, None).unwrap();
    assert_eq!(p.tier(), TierUsed::Compiled);
    let e = p.evaluate(&[[4.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.5, 0.0, 0.0]]);
    assert_eq!(
        e.verdicts,
        vec![
            Verdict::Forbidden,
            Verdict::Error(PointError::Raised),
            Verdict::Allowed
        ]
    );
    let m = e.message.unwrap();
    assert!(
        m.starts_with("point 1 ") && m.contains("ValueError") && m.contains("math domain error"),
        "{m}"
    );
    let a = p.audit();
    assert_eq!(
        (a.points, a.forbidden, a.allowed, a.errors),
        (3, 1, 1, 1),
        "the interpreted re-run is not counted"
    );
    // A batch fuel budget below what the points need stops the batch, not the host.
    let tight = Sandbox::with_options(SandboxOptions {
        limits: stpr_runtime::Limits {
            fuel_per_batch: 2_000,
            ..Default::default()
        },
        tier: Tier::Compiled,
        cache_dir: Some(PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("stpr-cache")),
    })
    .unwrap();
    let mut q = tight.load(src, None).unwrap();
    let pts = vec![[4.0, 0.0, 0.0]; 50_000];
    let e = q.evaluate(&pts);
    assert_eq!(e.outcome, stpr_runtime::Outcome::OutOfFuel);
    assert!(e.verdicts[0] == Verdict::Forbidden && matches!(e.verdicts[49_999], Verdict::Error(_)));
    // A per-point fuel limit below the module's bound keeps the predicate interpreted.
    let small = Sandbox::with_options(SandboxOptions {
        limits: stpr_runtime::Limits {
            fuel_per_point: 10,
            ..Default::default()
        },
        tier: Tier::Auto,
        cache_dir: Some(PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("stpr-cache")),
    })
    .unwrap();
    let r = small.load(src, None);
    if let Ok(r) = r {
        assert_eq!(r.tier(), TierUsed::Interpreted);
        assert!(
            r.tier_reason().unwrap().contains("fuel"),
            "{:?}",
            r.tier_reason()
        );
    }
}

/// The compiled tier's inline exp (runtime/src/compiled/codegen/exp.rs) against
/// stpr_ir::mathlib::exp, which the interpreted tier's math.exp calls: the same bits
/// over the whole range, subnormal results and the overflow edge included.
#[test]
fn the_inline_exp_gives_mathlibs_bits() {
    let src = "import math\ndef is_in_constraints_e(x, y, z):\n    return math.exp(x) == y\n";
    let auto = sandbox(Tier::Auto);
    let mut p = auto.load(src, None).unwrap();
    assert_eq!(p.tier(), TierUsed::Compiled);
    let mut rng = Rng(0xe4b);
    let mut pts = Vec::new();
    for i in 0..200_000 {
        let u = rng.unit();
        let x = match i % 4 {
            0 => u * 1455.0 - 745.0,
            1 => u * 2.0 - 1.0,
            2 => -708.0 - u * 37.0,
            _ => 709.0 + u * 0.79,
        };
        pts.push([x, stpr_ir::mathlib::exp(x), 0.0]);
    }
    // Twice: the second time past PAIRING_POINTS, on the module with the two-lane pass.
    assert!(2 * pts.len() as u64 > stpr_runtime::PAIRING_POINTS + 20_000);
    for round in 0..2 {
        let got = in_calls(&mut p, &pts);
        for (pt, v) in pts.iter().zip(&got) {
            let want = if pt[1].is_infinite() {
                Verdict::Error(PointError::Raised) // math.exp's OverflowError
            } else {
                Verdict::Forbidden
            };
            assert_eq!(
                *v, want,
                "round {round}: exp({:e}): mathlib says {:e}",
                pt[0], pt[1]
            );
        }
    }
    assert_eq!(p.compiled_passes(), Some(Passes::Paired));
}

/// A predicate starts on the one-point pass and, once it has answered PAIRING_POINTS
/// points, runs on the two-lane pass, with the same answers, errors and limits.
#[test]
fn a_busy_predicate_moves_to_the_two_lane_pass_with_the_same_answers() {
    let src = concat!(
        "import math\n",
        "def is_in_constraints_f(x, y, z):\n",
        "    d = math.sqrt((x - 0.5) ** 2 + (y - 1.1) ** 2 + z ** 2)\n",
        "    if d > 3.0:\n",
        "        return False\n",
        "    return 1000.0 * math.exp(-0.5 * d) / (d - 1.0) > 50.0\n",
    );
    let auto = sandbox(Tier::Auto);
    let mut p = auto.load(src, None).unwrap();
    assert_eq!(p.tier(), TierUsed::Compiled);
    assert_eq!(p.compiled_passes(), Some(Passes::Scalar));
    // An odd count, so both passes run in one call once paired.
    let pts = points(0x7a1e, 50_001);
    // The switch is made at the start of a call: every call until one starts at or
    // past the mark runs the one-point pass.
    let first = p.evaluate(&pts).verdicts;
    let mut asked = pts.len() as u64;
    while asked < stpr_runtime::PAIRING_POINTS {
        p.evaluate(&pts);
        asked += pts.len() as u64;
    }
    assert_eq!(p.compiled_passes(), Some(Passes::Scalar));
    let again = p.evaluate(&pts).verdicts;
    assert_eq!(p.compiled_passes(), Some(Passes::Paired));
    let differ = first
        .iter()
        .zip(&again)
        .filter(|(a, b)| code(a) != code(b))
        .count();
    assert_eq!(
        differ, 0,
        "the two-lane pass answers {differ} points otherwise"
    );
    // Allowed, forbidden and raised (the edge points' `**` overflows) were all met.
    let kinds: std::collections::HashSet<u8> = again.iter().map(code).collect();
    assert!([0, 1, 2].iter().all(|k| kinds.contains(k)), "{kinds:?}");
    // Exactly 1 away: ZeroDivisionError, in a pair and alone.
    let at_one = [[1.5, 1.1, 0.0], [0.5, 1.1, 0.0], [1.5, 1.1, 0.0]];
    let v = p.evaluate(&at_one).verdicts;
    assert_eq!(v[0], Verdict::Error(PointError::Raised));
    assert_eq!(v[1], Verdict::Allowed);
    assert_eq!(v[2], Verdict::Error(PointError::Raised));
}

/// A module that reads a NaN's sign (copysign) runs on the engine that canonicalises
/// NaNs, as the interpreted tier does: inf - inf is a NaN whose sign bit x86 sets,
/// the canonical NaN's is clear. Without copysign, the fast engine.
#[test]
fn a_nan_sign_reader_runs_where_nans_are_canonical() {
    let auto = sandbox(Tier::Auto);
    let src = "import math\ndef is_in_constraints_s(x, y, z):\n    return math.copysign(1.0, x - y) > 0\n";
    let mut c = auto.load(src, None).unwrap();
    let mut i = auto.load_with_tier(src, None, Tier::Interpreted).unwrap();
    assert_eq!(c.tier(), TierUsed::Compiled);
    let inf = f64::INFINITY;
    let pts = [
        [inf, inf, 0.0],
        [0.0, 1.0, 0.0],
        [1.0, 0.0, 0.0],
        [-inf, -inf, 0.0],
    ];
    assert_eq!(c.evaluate(&pts).verdicts, i.evaluate(&pts).verdicts);
    assert_eq!(c.evaluate(&pts).verdicts[0], Verdict::Forbidden);
}

/// The fireplace's proved fast path (stpr_ir::guard: the rest after the sum of squares
/// skipped where that sum is proved to give one answer) answers as RustPython does
/// on points a few ulps either side of the heat limit, in 16 directions, in the
/// one-point pass and after the switch to two lanes (where a pair with a point in
/// the gap goes on to the one-point pass).
#[test]
fn the_fireplace_fast_path_answers_as_python_at_the_heat_limit() {
    let src = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/predicates/fireplace.py"),
    )
    .unwrap();
    let auto = sandbox(Tier::Auto);
    let mut c = auto.load(&src, None).unwrap();
    let mut i = auto.load_with_tier(&src, None, Tier::Interpreted).unwrap();
    assert_eq!(c.tier(), TierUsed::Compiled);
    // The module has the fast path: its body ends in `if <in a proved range>: return
    // <answer> else: <the rest>`.
    let ir = stpr_ir::decode(c.compiled_ir().unwrap()).unwrap();
    assert!(
        matches!(ir.predicate.body.last(), Some(stpr_ir::Stmt::If(_, fast, rest))
            if fast.len() == 1 && !rest.is_empty()),
        "no fast path"
    );
    let r = 2.0 * 20f64.ln();
    let mut pts = vec![
        [f64::NAN, 1.1, 0.0],
        [f64::INFINITY, 1.1, 0.0],
        [0.5, 1.1, 0.0],
    ];
    for d in 0..16 {
        let a = d as f64 * std::f64::consts::PI / 8.0 + 0.1;
        let (dx, dy, dz) = (a.cos() * 0.8, a.sin() * 0.8, 0.6 * (d % 3) as f64 - 0.6);
        let n = (dx * dx + dy * dy + dz * dz).sqrt();
        let mut t = r;
        for _ in 0..400 {
            t = t.next_down();
        }
        for _ in 0..800 {
            pts.push([0.5 + t * dx / n, 1.1 + t * dy / n, t * dz / n]);
            t = t.next_up();
        }
    }
    let want: Vec<u8> = i.evaluate(&pts).verdicts.iter().map(code).collect();
    assert!(
        want.contains(&0) && want.contains(&1),
        "both sides of the limit"
    );
    let mut asked = 0u64;
    for pass in [Passes::Scalar, Passes::Paired] {
        while c.compiled_passes() != Some(pass) {
            c.evaluate(&points(0xf1e, 50_000));
            asked += 50_000;
            assert!(asked < 4 * stpr_runtime::PAIRING_POINTS, "never paired");
        }
        let got: Vec<u8> = c.evaluate(&pts).verdicts.iter().map(code).collect();
        let differ: Vec<_> = (0..pts.len()).filter(|&k| got[k] != want[k]).collect();
        assert!(
            differ.is_empty(),
            "{pass:?}: {} differ, first at {:?}",
            differ.len(),
            pts[differ[0]]
        );
    }
}
