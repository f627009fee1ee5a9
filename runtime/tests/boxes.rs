//! Box queries through the sandbox: the interval guest lowers the predicate, the host
//! compiles the IR and hands it to the interval guest again, which answers boxes inside
//! wasmtime. Every Forbidden or Allowed box must agree with every point inside it
//! (asked of the same predicate's points), and no limit may decide a box.

use std::path::PathBuf;

use stpr_runtime::{BoxVerdict, Limits, Outcome, Sandbox, SandboxOptions, Tier, TierUsed, Verdict};

use stpr_testkit::rng::Rng;

fn sandbox(limits: Limits) -> Sandbox {
    Sandbox::with_options(SandboxOptions {
        limits,
        tier: Tier::Auto,
        ..Default::default()
    })
    .expect("sandbox")
}

fn corpus() -> Vec<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/corpus");
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "py"))
        .collect();
    v.sort();
    v
}

#[test]
fn box_verdicts_agree_with_every_point_inside_on_the_corpus() {
    let sb = sandbox(Limits::default());
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let (mut compiled, mut decided, mut total) = (0, 0, 0);
    for file in corpus() {
        let src = std::fs::read_to_string(&file).unwrap();
        let Ok(mut p) = sb.load(&src, None) else {
            continue;
        };
        if p.tier() != TierUsed::Compiled {
            continue;
        }
        compiled += 1;
        let mut boxes = Vec::new();
        let mut points = Vec::new();
        for _ in 0..150 {
            // Boxes from 1 mm to 4 m wide, mostly where the corpus' regions are.
            let w = 10f64.powf(-3.0 + 3.6 * rng.unit());
            let mut b = [0.0; 6];
            for a in 0..3 {
                let lo = -6.0 + 12.0 * rng.unit();
                b[2 * a] = lo;
                b[2 * a + 1] = lo + w * (0.2 + rng.unit());
            }
            for _ in 0..16 {
                points.push([
                    b[0] + (b[1] - b[0]) * rng.unit(),
                    b[2] + (b[3] - b[2]) * rng.unit(),
                    b[4] + (b[5] - b[4]) * rng.unit(),
                ]);
            }
            // The corners too: boxes are closed.
            points.push([b[0], b[2], b[4]]);
            points.push([b[1], b[3], b[5]]);
            boxes.push(b);
        }
        let e = p.classify_boxes(&boxes);
        assert_eq!(
            e.outcome,
            Outcome::Ok,
            "{}: {:?}",
            file.display(),
            e.message
        );
        let pv = p.evaluate(&points).verdicts;
        for (i, (b, v)) in boxes.iter().zip(&e.verdicts).enumerate() {
            total += 1;
            // Forbidden: every point forbidden or an error (counted as forbidden).
            let holds = |got: &Verdict| match v {
                BoxVerdict::Forbidden => got.is_forbidden_or_error(),
                BoxVerdict::Allowed => *got == Verdict::Allowed,
                BoxVerdict::Unknown => true,
            };
            if *v == BoxVerdict::Unknown {
                continue;
            }
            decided += 1;
            for (k, got) in pv[18 * i..18 * (i + 1)].iter().enumerate() {
                assert!(
                    holds(got),
                    "{}: box {b:?} is {v:?} but point {:?} is {got:?}",
                    file.display(),
                    points[18 * i + k]
                );
            }
        }
        assert_eq!(p.audit().box_queries, boxes.len() as u64);
    }
    assert!(compiled >= 30, "only {compiled} corpus predicates compiled");
    // Most boxes are decided: the evaluator is not answering Unknown to everything.
    assert!(
        decided * 2 > total,
        "only {decided} of {total} boxes were decided"
    );
}

const DISK: &str =
    "def is_in_constraints_disk(x, y, z):\n    return (x - 1.0) ** 2 + (y - 2.0) ** 2 < 1.0\n";

#[test]
fn a_disk_is_decided_away_from_its_edge_and_not_across_it() {
    let mut p = sandbox(Limits::default()).load(DISK, None).unwrap();
    assert_eq!(p.tier(), TierUsed::Compiled);
    let e = p.classify_boxes(&[
        [0.9, 1.1, 1.9, 2.1, 0.0, 1.0], // inside
        [3.0, 4.0, 3.0, 4.0, 0.0, 1.0], // far
        [1.9, 2.1, 1.9, 2.1, 0.0, 1.0], // across the edge at (2, 2)
        [5.0, 4.0, 0.0, 1.0, 0.0, 1.0], // min above max: not a box
        [f64::NAN, 1.0, 0.0, 1.0, 0.0, 1.0],
    ]);
    assert_eq!(
        e.verdicts,
        vec![
            BoxVerdict::Forbidden,
            BoxVerdict::Allowed,
            BoxVerdict::Unknown,
            BoxVerdict::Unknown,
            BoxVerdict::Unknown
        ]
    );
}

#[test]
fn interpreted_predicates_answer_no_box_queries() {
    let sb = sandbox(Limits::default());
    let mut p = sb.load_with_tier(DISK, None, Tier::Interpreted).unwrap();
    let e = p.classify_boxes(&[[3.0, 4.0, 3.0, 4.0, 0.0, 1.0]]);
    assert_eq!(e.verdicts, vec![BoxVerdict::Unknown]);
    assert!(e.message.unwrap().contains("interpreted"));
}

#[test]
fn a_limit_leaves_boxes_unknown_never_allowed() {
    let far = [[3.0, 4.0, 3.0, 4.0, 0.0, 1.0]; 8];
    // Enough fuel for a compiled point, far too little for an interval evaluation.
    let tight = Limits {
        fuel_per_point: 2_000,
        ..Limits::default()
    };
    let mut p = sandbox(tight).load(DISK, None).unwrap();
    assert_eq!(p.tier(), TierUsed::Compiled, "{:?}", p.tier_reason());
    let e = p.classify_boxes(&far);
    assert_eq!(e.outcome, Outcome::OutOfFuel, "{:?}", e.message);
    assert!(e.verdicts.iter().all(|v| *v == BoxVerdict::Unknown));
    assert_eq!(p.audit().outcome, Outcome::OutOfFuel);
    // The same boxes with room to work: all allowed, so the limit was what stopped it.
    let mut p = sandbox(Limits::default()).load(DISK, None).unwrap();
    let e = p.classify_boxes(&far);
    assert!(e.verdicts.iter().all(|v| *v == BoxVerdict::Allowed));
}

#[test]
fn box_queries_from_a_small_thread_are_safe() {
    // A 256 KiB thread cannot hold the wasm stack limit: the call moves to a thread
    // that can, and the answer is the same.
    let sb = sandbox(Limits::default());
    let handle = std::thread::Builder::new()
        .stack_size(256 << 10)
        .spawn(move || {
            let mut p = sb.load(DISK, None).unwrap();
            p.classify_boxes(&[[0.9, 1.1, 1.9, 2.1, 0.0, 1.0]]).verdicts
        })
        .unwrap();
    assert_eq!(handle.join().unwrap(), vec![BoxVerdict::Forbidden]);
}

#[test]
fn the_interval_guest_imports_nothing_but_trapping_stubs() {
    // Whatever the toolchain put in, the only imports allowed are WASI names, and the
    // host links every one of them as a trap (define_unknown_imports_as_traps).
    for payload in wasmparser::Parser::new(0).parse_all(stpr_runtime::INTERVAL_WASM) {
        if let wasmparser::Payload::ImportSection(r) = payload.unwrap() {
            for imp in r.into_imports() {
                let imp = imp.unwrap();
                assert_eq!(imp.module, "wasi_snapshot_preview1", "{imp:?}");
            }
        }
    }
}
