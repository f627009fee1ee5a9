//! Random programs against CPython, on both tiers and in box queries.
//!
//! `tests/oracle/gen.py` writes seeded random predicates from a grammar of what the
//! lowering compiles (int/float mixing, tuples and lists, `in`, comprehensions,
//! any/all/min/max/sum/len, chained comparisons, ternaries, early returns, unrolled
//! loops, helpers, lambdas, try/except, module constants, math functions, special
//! values), points in and around each program's range plus edge points, boxes (small,
//! large, degenerate, unbounded, with special ends) with points sampled inside each,
//! and CPython's answer at every point. Each program is then loaded on the interpreted
//! tier and on the auto tier (compiled when the lowering accepts it), and:
//! * every point: compiled verdict == interpreted verdict == CPython's (an exception is
//!   an error verdict); the kind of error agrees where a tier can say it (the
//!   interpreted tier's message names the exception of the first erroring point of a
//!   call; the compiled module's IR, run by stpr-ir's reference evaluator, names an
//!   `ErrKind` at every point, and must give the compiled module's verdict too);
//! * the two tiers agree with each other at every point both answer;
//! * a point where the platform decides CPython's answer is counted and shown in the
//!   summary, not failed, where stpr differs there: README's two documented platform
//!   differences (gen.py marks the points where CPython's own answer or exception
//!   changes when its libm results move one ulp, all up, all down or alternating, or
//!   when copysign reads a NaN's sign the other way);
//! * every box (compiled only): Forbidden means CPython returned True or raised (or
//!   returned a non-bool) at every sample of the box, never False: stpr counts an
//!   error as forbidden; Allowed means it returned False at every one.
//!
//! Every disagreement is reported with the program and the point or box; failing
//! programs are written to `target/tmp/oracle-failures/seed-S/` (source plus what
//! disagreed). The default run is CI-sized. A longer one, or a replay of saved programs:
//!
//! ```text
//! STPR_ORACLE_SEED=7 STPR_ORACLE_PROGRAMS=5000 cargo test --release --workspace --test oracle -- --nocapture
//! STPR_ORACLE_SOURCES=target/tmp/oracle-failures/seed-7 STPR_ORACLE_SEED=7 cargo test --release --workspace --test oracle -- --nocapture
//! ```
//!
//! (a replay uses the same seed, so each saved program gets the same points and boxes).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use stpr_ir::{ErrKind, EvalVerdict};
use stpr_runtime::{
    BoxVerdict, PointError, Predicate, Sandbox, SandboxOptions, Tier, TierUsed, Verdict,
};

mod common;
use common::verdict_code as code;

const DEFAULT_SEED: u64 = 1;
const DEFAULT_PROGRAMS: usize = 500;

fn env_num(name: &str, default: u64) -> u64 {
    match std::env::var(name) {
        Ok(v) => v
            .parse()
            .unwrap_or_else(|_| panic!("{name}={v} is not a number")),
        Err(_) => default,
    }
}

struct Program {
    name: String,
    src: String,
    /// The points, then every box's samples.
    pts: Vec<[f64; 3]>,
    /// How many of `pts` are points (the rest are box samples).
    direct: usize,
    boxes: Vec<[f64; 6]>,
    /// Each box's samples: `pts[direct + start..][..count]`.
    spans: Vec<(usize, usize)>,
    /// CPython's verdict codes and exception type names (`-`: none), one per point.
    cpy: Vec<u8>,
    exc: Vec<String>,
}

fn f64s(bytes: &[u8]) -> Vec<f64> {
    bytes
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

fn read_program(dir: &Path, name: &str) -> Program {
    let file = |ext: &str| dir.join(format!("{name}.{ext}"));
    let src = std::fs::read_to_string(file("py")).unwrap();
    let pts: Vec<[f64; 3]> = f64s(&std::fs::read(file("pts")).unwrap())
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    let boxes: Vec<[f64; 6]> = f64s(&std::fs::read(file("box")).unwrap())
        .chunks_exact(6)
        .map(|c| c.try_into().unwrap())
        .collect();
    let meta = std::fs::read_to_string(file("meta")).unwrap();
    let mut lines = meta.lines();
    let direct: usize = lines
        .next()
        .and_then(|l| l.strip_prefix("points "))
        .and_then(|n| n.parse().ok())
        .expect("meta: points line");
    let spans: Vec<(usize, usize)> = lines
        .map(|l| {
            let (a, b) = l.split_once(' ').expect("meta: box line");
            (a.parse().unwrap(), b.parse().unwrap())
        })
        .collect();
    let cpy = std::fs::read(file("cpy")).unwrap();
    let exc: Vec<String> = std::fs::read_to_string(file("exc"))
        .unwrap()
        .lines()
        .map(str::to_owned)
        .collect();
    assert_eq!(boxes.len(), spans.len(), "{name}: boxes and spans");
    assert_eq!(cpy.len(), pts.len(), "{name}: CPython answers");
    assert_eq!(exc.len(), pts.len(), "{name}: exception names");
    Program {
        name: name.to_owned(),
        src,
        pts,
        direct,
        boxes,
        spans,
        cpy,
        exc,
    }
}

fn code_name(c: u8) -> &'static str {
    match c {
        0 => "False",
        1 => "True",
        2 => "raised",
        3 => "not a bool",
        _ => "a limit or trap",
    }
}

/// A point as Python would write it back exactly.
fn show(p: &[f64]) -> String {
    let one = |v: f64| {
        if v.is_nan() {
            "nan".to_owned()
        } else if v.is_infinite() {
            if v > 0.0 { "inf" } else { "-inf" }.to_owned()
        } else {
            format!("{v:?}")
        }
    };
    format!(
        "({})",
        p.iter().map(|v| one(*v)).collect::<Vec<_>>().join(", ")
    )
}

/// The exception class a guest message names: its last line's `Name: ...` or `Name`.
fn exception_in(message: &str) -> Option<&str> {
    let last = message.lines().rev().find(|l| !l.trim().is_empty())?;
    let name = last.split(':').next()?.trim();
    let ident = !name.is_empty() && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    ident.then_some(name)
}

/// Whether CPython's exception `cls` is one the IR's error kind stands for.
fn kind_matches(kind: ErrKind, cls: &str) -> bool {
    match kind {
        ErrKind::ZeroDivision => cls == "ZeroDivisionError",
        ErrKind::MathDomain => cls == "ValueError",
        ErrKind::Value => cls == "ValueError" || cls == "IndexError",
        ErrKind::Overflow => cls == "OverflowError",
        ErrKind::Type => cls == "TypeError",
        // A raise, an assert, a NameError...: any class.
        ErrKind::Explicit | ErrKind::IntOverflow | ErrKind::BadBox => true,
    }
}

#[derive(Default)]
struct Tally {
    programs: usize,
    compiled: usize,
    /// Programs with two or more different CPython answers over their points.
    decided: usize,
    points: usize,
    compiled_points: usize,
    error_kinds: usize,
    /// Points where stpr differs from CPython where the platform decides CPython's own
    /// answer (README's documented platform differences).
    platform_points: usize,
    boxes: usize,
    /// Programs whose box queries hit a limit (fuel, deadline).
    box_limits: usize,
    boxes_decided: usize,
    box_samples: usize,
    refusals: BTreeMap<String, usize>,
    findings: Vec<(String, &'static str, String)>,
}

impl Tally {
    fn add(&mut self, u: Tally) {
        self.programs += u.programs;
        self.compiled += u.compiled;
        self.decided += u.decided;
        self.points += u.points;
        self.compiled_points += u.compiled_points;
        self.error_kinds += u.error_kinds;
        self.platform_points += u.platform_points;
        self.boxes += u.boxes;
        self.box_limits += u.box_limits;
        self.boxes_decided += u.boxes_decided;
        self.box_samples += u.box_samples;
        for (k, n) in u.refusals {
            *self.refusals.entry(k).or_default() += n;
        }
        self.findings.extend(u.findings);
    }
}

struct Ctx<'a> {
    sandbox: &'a Sandbox,
    failures: &'a Path,
    /// gen.py's output: the programs and their points.
    dir: &'a Path,
}

/// Per point of `ks`: does the platform decide CPython's answer there (gen.py
/// --platform: libm results moved one ulp, NaN signs read the other way)?
fn platform_decides(cx: &Ctx, prog: &Program, ks: &[usize]) -> Vec<bool> {
    if ks.is_empty() {
        return Vec::new();
    }
    let list: Vec<String> = ks.iter().map(|k| k.to_string()).collect();
    let out = Command::new("python3")
        .arg(gen_py())
        .arg("--out")
        .arg(cx.dir)
        .args(["--platform", &prog.name, "--points", &list.join(",")])
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "gen.py --platform: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let flags: Vec<bool> = String::from_utf8_lossy(&out.stdout)
        .split_whitespace()
        .map(|w| w == "1")
        .collect();
    assert_eq!(
        flags.len(),
        ks.len(),
        "gen.py --platform answered every point"
    );
    flags
}

fn gen_py() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/oracle/gen.py")
}

fn evaluate(p: &mut Predicate, pts: &[[f64; 3]]) -> stpr_runtime::Evaluation {
    p.evaluate(pts)
}

fn check_program(cx: &Ctx, prog: &Program, t: &mut Tally) {
    let mut found: Vec<(&'static str, String)> = Vec::new();
    t.programs += 1;
    let distinct: std::collections::BTreeSet<u8> =
        prog.cpy[..prog.direct].iter().copied().collect();
    if distinct.len() > 1 {
        t.decided += 1;
    }
    let interp = cx
        .sandbox
        .load_with_tier(&prog.src, None, Tier::Interpreted);
    let auto = cx.sandbox.load(&prog.src, None);
    let (mut interp, mut auto) = match (interp, auto) {
        (Ok(i), Ok(a)) => (i, a),
        (i, a) => {
            let why = |r: &Result<Predicate, stpr_runtime::Rejected>| match r {
                Ok(_) => "loaded".to_owned(),
                Err(e) => e.to_string(),
            };
            found.push((
                "load",
                format!(
                    "CPython runs the module; interpreted: {}; auto: {}",
                    why(&i),
                    why(&a)
                ),
            ));
            record(cx, prog, found, t);
            return;
        }
    };
    assert_eq!(interp.tier(), TierUsed::Interpreted);
    let compiled = auto.tier() == TierUsed::Compiled;
    if compiled {
        t.compiled += 1;
    } else {
        let reason = auto.tier_reason().unwrap_or("?");
        // The load's own pairing check saw the tiers differ: one of them is wrong.
        if reason.contains("tiers differ") {
            found.push(("tier pairing at load", reason.to_owned()));
        }
        // "line 12: a while loop ..." -> "a while loop ...", counted by kind.
        let kind = reason.split_once(": ").map_or(reason, |r| r.1);
        let kind: String = kind.chars().take(70).collect();
        *t.refusals.entry(kind).or_default() += 1;
    }

    // Points: every tier against CPython.
    let ie = evaluate(&mut interp, &prog.pts);
    t.points += prog.pts.len();
    let ce = compiled.then(|| evaluate(&mut auto, &prog.pts));
    // The IR the module was compiled from, by the reference evaluator.
    let reference: Vec<EvalVerdict> = match compiled {
        true => {
            let ir = auto.compiled_ir().expect("a compiled predicate has its IR");
            let module = stpr_ir::decode(ir).expect("the IR decodes");
            prog.pts
                .iter()
                .map(|p| stpr_ir::eval_predicate(&module, p[0], p[1], p[2]))
                .collect()
        }
        false => Vec::new(),
    };
    let kind_differs = |i: usize| match reference.get(i) {
        Some(EvalVerdict::Raised(kind)) => prog.cpy[i] == 2 && !kind_matches(*kind, &prog.exc[i]),
        _ => false,
    };
    let ir_differs = |i: usize| match (&ce, reference.get(i)) {
        (Some(ce), Some(r)) => {
            *r != EvalVerdict::Raised(ErrKind::IntOverflow) && r.code() != code(&ce.verdicts[i])
        }
        _ => false,
    };
    // Where anything differs, ask whether the platform decides CPython's answer there.
    let candidates: Vec<usize> = (0..prog.pts.len())
        .filter(|&i| {
            code(&ie.verdicts[i]) != prog.cpy[i]
                || ce
                    .as_ref()
                    .is_some_and(|c| code(&c.verdicts[i]) != prog.cpy[i])
                || ir_differs(i)
                || kind_differs(i)
        })
        .collect();
    let mut platform = vec![false; prog.pts.len()];
    for (k, d) in candidates
        .iter()
        .zip(platform_decides(cx, prog, &candidates))
    {
        platform[*k] = d;
    }
    let first_bad = |tier: &str,
                     verdicts: &[Verdict],
                     found: &mut Vec<(&'static str, String)>,
                     platform_points: &mut usize| {
        let differs: Vec<usize> = (0..prog.pts.len())
            .filter(|&i| code(&verdicts[i]) != prog.cpy[i])
            .collect();
        *platform_points += differs.iter().filter(|&&i| platform[i]).count();
        let bad: Vec<usize> = differs.into_iter().filter(|&i| !platform[i]).collect();
        if let Some(&i) = bad.first() {
            found.push((
                if tier == "interpreted" {
                    "interpreted point"
                } else {
                    "compiled point"
                },
                format!(
                    "{} of {} points differ; first at {}: {tier} {}, CPython {}{}",
                    bad.len(),
                    prog.pts.len(),
                    show(&prog.pts[i]),
                    code_name(code(&verdicts[i])),
                    code_name(prog.cpy[i]),
                    if prog.exc[i] != "-" {
                        format!(" ({})", prog.exc[i])
                    } else {
                        String::new()
                    }
                ),
            ));
        }
    };
    first_bad(
        "interpreted",
        &ie.verdicts,
        &mut found,
        &mut t.platform_points,
    );
    // The kind of error: the message names the first erroring point's exception; then
    // one more call for each other class CPython raised, at its first point.
    let mut asked = std::collections::BTreeSet::new();
    let check_message =
        |at: usize, message: Option<&str>, found: &mut Vec<(&'static str, String)>| {
            if prog.cpy[at] != 2 {
                return;
            }
            let Some(m) = message else { return };
            let cls = exception_in(m);
            if cls != Some(prog.exc[at].as_str()) && !platform_decides(cx, prog, &[at])[0] {
                found.push((
                    "interpreted error kind",
                    format!(
                        "at {}: CPython raised {}, the interpreted tier said {:?}",
                        show(&prog.pts[at]),
                        prog.exc[at],
                        m.lines().last().unwrap_or("")
                    ),
                ));
            }
        };
    if let Some(at) = ie
        .verdicts
        .iter()
        .position(|v| matches!(v, Verdict::Error(_)))
    {
        if ie.verdicts[at] == Verdict::Error(PointError::Raised) {
            asked.insert(prog.exc[at].clone());
            check_message(at, ie.message.as_deref(), &mut found);
        }
    }
    for at in 0..prog.pts.len() {
        if prog.cpy[at] == 2 && code(&ie.verdicts[at]) == 2 && asked.insert(prog.exc[at].clone()) {
            let e = evaluate(&mut interp, &[prog.pts[at]]);
            check_message(at, e.message.as_deref(), &mut found);
        }
    }

    if let Some(ce) = &ce {
        t.compiled_points += prog.pts.len();
        first_bad("compiled", &ce.verdicts, &mut found, &mut t.platform_points);
        // The tiers agree bit for bit, libm included: they share one.
        let answered = |v: &Verdict| code(v) != 9;
        if let Some(i) = (0..prog.pts.len()).find(|&i| {
            answered(&ce.verdicts[i])
                && answered(&ie.verdicts[i])
                && ce.verdicts[i] != ie.verdicts[i]
        }) {
            found.push((
                "compiled vs interpreted",
                format!(
                    "at {}: compiled {:?}, interpreted {:?}",
                    show(&prog.pts[i]),
                    ce.verdicts[i],
                    ie.verdicts[i]
                ),
            ));
        }
        // The reference evaluator: the same verdicts (the host's NaNs are not canonical:
        // where a NaN's sign decides, it may differ), and error kinds that are CPython's
        // exceptions.
        if let Some(i) = (0..prog.pts.len()).find(|&i| ir_differs(i) && !platform[i]) {
            found.push((
                "IR vs compiled",
                format!(
                    "at {}: reference evaluator {:?}, compiled {:?}",
                    show(&prog.pts[i]),
                    reference[i],
                    ce.verdicts[i]
                ),
            ));
        }
        t.error_kinds += (0..prog.pts.len())
            .filter(|&i| prog.cpy[i] == 2 && matches!(reference[i], EvalVerdict::Raised(_)))
            .count();
        if let Some(i) = (0..prog.pts.len()).find(|&i| kind_differs(i) && !platform[i]) {
            found.push((
                "compiled error kind",
                format!(
                    "at {}: CPython raised {}, the IR raises {:?}",
                    show(&prog.pts[i]),
                    prog.exc[i],
                    reference[i]
                ),
            ));
        }

        // Boxes: a decided box holds CPython's answer at every sample inside it.
        let be = auto.classify_boxes(&prog.boxes);
        assert_eq!(be.verdicts.len(), prog.boxes.len());
        // A limit leaves boxes Unknown (never decided): counted, not failed.
        if be.outcome != stpr_runtime::Outcome::Ok {
            t.box_limits += 1;
        }
        let mut wrong = 0;
        let mut first = None;
        for (k, (b, v)) in prog.boxes.iter().zip(&be.verdicts).enumerate() {
            t.boxes += 1;
            // Forbidden: never False (True, or an error, which stpr counts as forbidden).
            let holds = |code: u8| match v {
                BoxVerdict::Forbidden => code != 0,
                BoxVerdict::Allowed => code == 0,
                BoxVerdict::Unknown => true,
            };
            if *v == BoxVerdict::Unknown {
                continue;
            }
            t.boxes_decided += 1;
            let (start, count) = prog.spans[k];
            t.box_samples += count;
            let at = prog.direct + start;
            if let Some(j) = (at..at + count).find(|&j| !holds(prog.cpy[j])) {
                wrong += 1;
                first.get_or_insert(format!(
                    "box [{}, {}] x [{}, {}] x [{}, {}] is {v:?}, but CPython at {} says {}{}",
                    show(&b[0..1]),
                    show(&b[1..2]),
                    show(&b[2..3]),
                    show(&b[3..4]),
                    show(&b[4..5]),
                    show(&b[5..6]),
                    show(&prog.pts[j]),
                    code_name(prog.cpy[j]),
                    if prog.exc[j] != "-" {
                        format!(" ({})", prog.exc[j])
                    } else {
                        String::new()
                    }
                ));
            }
        }
        if let Some(f) = first {
            found.push((
                "box",
                format!("{wrong} of {} boxes wrong; first: {f}", prog.boxes.len()),
            ));
        }
    }
    record(cx, prog, found, t);
}

fn record(cx: &Ctx, prog: &Program, found: Vec<(&'static str, String)>, t: &mut Tally) {
    if found.is_empty() {
        return;
    }
    std::fs::create_dir_all(cx.failures).unwrap();
    std::fs::write(cx.failures.join(format!("{}.py", prog.name)), &prog.src).unwrap();
    let text: String = found.iter().map(|(k, d)| format!("{k}: {d}\n")).collect();
    std::fs::write(cx.failures.join(format!("{}.txt", prog.name)), text).unwrap();
    for (k, d) in found {
        t.findings.push((prog.name.clone(), k, d));
    }
}

#[test]
fn random_programs_agree_with_cpython_on_both_tiers_and_in_boxes() {
    let seed = env_num("STPR_ORACLE_SEED", DEFAULT_SEED);
    let count = env_num("STPR_ORACLE_PROGRAMS", DEFAULT_PROGRAMS as u64) as usize;
    let sources = std::env::var("STPR_ORACLE_SOURCES").ok();
    let tmp = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    // Per process: another run of this test (the whole suite) may go on beside it.
    let dir = tmp.join(format!("oracle/seed-{seed}-{}", std::process::id()));
    let failures = tmp.join(format!("oracle-failures/seed-{seed}"));
    let _ = std::fs::remove_dir_all(&dir);
    if sources.is_none() {
        let _ = std::fs::remove_dir_all(&failures);
    }
    std::fs::create_dir_all(&dir).unwrap();
    let mut cmd = Command::new("python3");
    cmd.arg(gen_py())
        .arg("--seed")
        .arg(seed.to_string())
        .arg("--out")
        .arg(&dir);
    match &sources {
        Some(s) => cmd.arg("--sources").arg(s),
        None => cmd.arg("--count").arg(count.to_string()),
    };
    let started = std::time::Instant::now();
    let out = cmd
        .output()
        .expect("python3 runs (the oracle needs CPython)");
    assert!(
        out.status.success(),
        "gen.py failed: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    println!(
        "gen.py ({:.1} s): {}",
        started.elapsed().as_secs_f64(),
        String::from_utf8_lossy(&out.stdout).trim()
    );
    let names: Vec<String> = std::fs::read_to_string(dir.join("manifest"))
        .unwrap()
        .lines()
        .map(str::to_owned)
        .collect();

    let sandbox = Sandbox::with_options(SandboxOptions {
        cache_dir: Some(tmp.join("stpr-cache")),
        tier: Tier::Auto,
        ..Default::default()
    })
    .unwrap();
    let cx = Ctx {
        sandbox: &sandbox,
        failures: &failures,
        dir: &dir,
    };
    let threads = env_num("STPR_ORACLE_THREADS", 2).max(1) as usize;
    let next = AtomicUsize::new(0);
    let tallies = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| {
                let mut t = Tally::default();
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(name) = names.get(i) else { break };
                    let prog = read_program(&dir, name);
                    // A panic (in the host's code a predicate reaches) is a finding too.
                    let mut u = Tally::default();
                    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        check_program(&cx, &prog, &mut u)
                    }));
                    if let Err(e) = r {
                        let msg = e
                            .downcast_ref::<String>()
                            .cloned()
                            .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                            .unwrap_or_default();
                        u.programs = 1;
                        record(&cx, &prog, vec![("panic", msg)], &mut u);
                    }
                    t.add(u);
                }
                tallies.lock().unwrap().push(t);
            });
        }
    });
    let mut t = Tally::default();
    for u in tallies.into_inner().unwrap() {
        t.add(u);
    }
    let _ = std::fs::remove_dir_all(&dir);
    t.findings.sort_by(|a, b| a.0.cmp(&b.0));
    let mut refusals: Vec<(usize, String)> =
        t.refusals.iter().map(|(k, n)| (*n, k.clone())).collect();
    refusals.sort_by(|a, b| b.cmp(a));
    for (n, why) in refusals.iter().take(12) {
        println!("  interpreted x{n}: {why}");
    }
    println!(
        "oracle (seed {seed}, {:.1} s): {} programs ({} with more than one answer), {} compiled; \
         {} points per tier ({} compiled), {} compiled error kinds checked; {} boxes, {} decided \
         ({} samples checked), {} programs' box queries stopped by a limit; {} points where the platform decides; {} disagreements",
        started.elapsed().as_secs_f64(),
        t.programs,
        t.decided,
        t.compiled,
        t.points,
        t.compiled_points,
        t.error_kinds,
        t.boxes,
        t.boxes_decided,
        t.box_samples,
        t.box_limits,
        t.platform_points,
        t.findings.len()
    );
    let mut by_kind: BTreeMap<&str, usize> = BTreeMap::new();
    for (_, k, _) in &t.findings {
        *by_kind.entry(k).or_default() += 1;
    }
    let report: Vec<String> = t
        .findings
        .iter()
        .take(60)
        .map(|(p, k, d)| format!("{p} {k}: {d}"))
        .collect();
    assert!(
        t.findings.is_empty(),
        "{} disagreements {by_kind:?} (programs saved in {}):\n{}",
        t.findings.len(),
        failures.display(),
        report.join("\n")
    );
    if sources.is_none() {
        // Not vacuous: most programs compile and decide something, boxes get decided.
        assert_eq!(t.programs, count);
        assert!(
            t.compiled * 10 >= count * 6,
            "only {} of {count} compiled",
            t.compiled
        );
        assert!(
            t.decided * 10 >= count * 7,
            "only {} of {count} decide",
            t.decided
        );
        assert!(t.points >= count * 500, "{} points", t.points);
        assert!(
            t.boxes_decided * 5 >= t.boxes,
            "{} of {} boxes decided",
            t.boxes_decided,
            t.boxes
        );
        assert!(t.error_kinds >= count, "{} error kinds", t.error_kinds);
    }
}
