//! Proved fast paths (`stpr_ir::guard`): a predicate with one answers exactly as without
//! it, at every point the rest could be given, most of all next to where its answer
//! changes; its box queries decide at least as much; and the fireplace, whose
//! thresholds can be solved by hand, gets one.

use std::path::Path;

use stpr_ir::guard::{add_fast_path, rest_verdict, FastPath};
use stpr_ir::interval::{eval_bounds, BoxVerdict};
use stpr_ir::{eval_predicate, Func, Module};

use stpr_testkit::corpus::files as corpus_files;
use stpr_testkit::edge::EDGES;
use stpr_testkit::rng::Rng;

fn lower(src: &str, fast_paths: bool) -> Module {
    let opts = stpr_lower::Options {
        fast_paths,
        ..Default::default()
    };
    stpr_lower::lower_source(src, "", &opts).unwrap_or_else(|e| panic!("{e}"))
}

fn steps(v: f64, n: i64) -> f64 {
    let mut v = v;
    for _ in 0..n.unsigned_abs() {
        v = if n > 0 { v.next_up() } else { v.next_down() };
    }
    v
}

/// Values of `u` to compare the rest with and without its fast path at: every ulp
/// within 300 of each end of each proved range, then ever farther steps, special
/// values, and random bit patterns.
fn probe_values(fp: &FastPath, seed: u64) -> Vec<f64> {
    let mut us = vec![
        0.0,
        -0.0,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NAN,
        f64::MAX,
        -f64::MAX,
    ];
    for p in &fp.pieces {
        for end in [p.lo, p.hi] {
            for k in -300..=300 {
                us.push(steps(end, k));
            }
            let mut d = 1.0e-12;
            while d < 1.0e6 {
                us.extend([end + d, end - d, end * (1.0 + d), end * (1.0 - d)]);
                d *= 1.7;
            }
        }
    }
    let mut rng = Rng(seed | 1);
    for _ in 0..20_000 {
        us.push(f64::from_bits(rng.next_u64()));
        // Magnitudes where predicates live: 1e-3 to 1e3.
        let m = rng.unit();
        us.push(10f64.powf(m * 6.0 - 3.0) * if rng.next_u64() & 1 == 0 { 1.0 } else { -1.0 });
    }
    us
}

/// Fails with the first `u` where the guarded rest answers otherwise than the plain one.
fn check_rest(name: &str, plain: &Func, guarded: &Func, fp: &FastPath) {
    for u in probe_values(fp, fp.start as u64 + 17) {
        let want = rest_verdict(plain, fp.start, fp.slot, u);
        let got = rest_verdict(guarded, fp.start, fp.slot, u);
        assert_eq!(
            got.code(),
            want.code(),
            "{name}: u = {u:e} ({:#x})",
            u.to_bits()
        );
    }
}

#[test]
fn every_fast_path_in_the_corpus_answers_as_the_rest_it_guards() {
    let files = corpus_files();
    let mut with = Vec::new();
    for f in &files {
        let src = std::fs::read_to_string(f).unwrap();
        let opts = stpr_lower::Options {
            fast_paths: false,
            ..Default::default()
        };
        let Ok(plain) = stpr_lower::lower_source(&src, "", &opts) else {
            continue;
        };
        let name = f.file_stem().unwrap().to_string_lossy().into_owned();
        let guarded = lower(&src, true);
        let mut again = plain.predicate.clone();
        let Some(fp) = add_fast_path(&mut again) else {
            assert_eq!(stpr_ir::encode(&guarded), stpr_ir::encode(&plain), "{name}");
            continue;
        };
        // What the lowering emitted is this fast path.
        assert_eq!(again, guarded.predicate, "{name}");
        check_rest(&name, &plain.predicate, &guarded.predicate, &fp);
        // And the whole predicate: every combination of edge values, then random points.
        let mut rng = Rng(0xfa57 + with.len() as u64);
        let edges = EDGES
            .iter()
            .flat_map(|&a| EDGES.iter().flat_map(move |&b| EDGES.map(|c| [a, b, c])));
        let random = std::iter::repeat_with(|| std::array::from_fn(|_| rng.unit() * 16.0 - 8.0));
        let points: Vec<[f64; 3]> = edges.chain(random.take(20_000)).collect();
        for p in points {
            let (a, b) = (
                eval_predicate(&plain, p[0], p[1], p[2]),
                eval_predicate(&guarded, p[0], p[1], p[2]),
            );
            assert_eq!(a.code(), b.code(), "{name} at {p:?}");
        }
        // Box queries: the fast path may decide more boxes, never fewer, and never
        // the other way (its ranges were proved with this evaluator).
        let (mut gained, mut boxes) = (0, 0);
        for _ in 0..20_000 {
            let c: [f64; 3] = std::array::from_fn(|_| rng.unit() * 16.0 - 8.0);
            let h = 10f64.powf(rng.unit() * 4.0 - 3.5);
            let b = [c[0] - h, c[0] + h, c[1] - h, c[1] + h, c[2] - h, c[2] + h];
            let (p, g) = (eval_bounds(&plain, b), eval_bounds(&guarded, b));
            assert!(
                p == BoxVerdict::Unknown || g == p,
                "{name} on {b:?}: {p:?} -> {g:?}"
            );
            gained += (p != g) as usize;
            boxes += 1;
        }
        println!("{name}: {gained} of {boxes} boxes decided by the fast path only");
        with.push(name);
    }
    println!("fast paths in {} files: {with:?}", with.len());
    assert!(
        with.iter().any(|n| n.contains("fireplace")),
        "no fireplace file got a fast path: {with:?}"
    );
}

/// The fireplace: forbidden where `1000 exp(-d/2) > 50` or `d < 0.5`, `d` the distance to
/// (0.5, 1.1, 0), i.e. where `d < 2 ln 20`. Its rest depends on the sum of squares `s =
/// d * d` only; the fast path must cut the line of `s` at `(2 ln 20)^2` (True below,
/// False above) leaving a gap of a few ulps, and leave negative `s` (a math domain
/// error, which the rest raises) to the rest.
#[test]
fn the_fireplace_fast_path_cuts_where_the_heat_equals_the_limit() {
    let src = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/predicates/fireplace.py"),
    )
    .unwrap();
    let plain = lower(&src, false);
    let guarded = lower(&src, true);
    let mut again = plain.predicate.clone();
    let fp = add_fast_path(&mut again).expect("the fireplace gets a fast path");
    let cut = (2.0 * 20f64.ln()).powi(2);
    let t = fp
        .pieces
        .iter()
        .find(|p| p.forbidden)
        .expect("a True range");
    let f = fp
        .pieces
        .iter()
        .find(|p| !p.forbidden)
        .expect("a False range");
    assert_eq!(fp.pieces.len(), 2, "{fp:?}");
    assert_eq!(t.lo, 0.0, "{fp:?}");
    assert!(t.hi < cut && f.lo > cut, "{fp:?} vs {cut}");
    assert!((f.lo - t.hi) / cut < 1e-12, "a wide gap: {fp:?}");
    assert_eq!(f.hi, f64::MAX, "{fp:?}");
    check_rest("fireplace", &plain.predicate, &guarded.predicate, &fp);
    // Points a few ulps either side of the cut radius, along x.
    let r = 2.0 * 20f64.ln();
    for k in -2000..=2000 {
        let x = steps(0.5 + r, k);
        for (y, z) in [(1.1, 0.0), (1.1, -0.0)] {
            assert_eq!(
                eval_predicate(&plain, x, y, z),
                eval_predicate(&guarded, x, y, z),
                "x = {x:e}"
            );
        }
    }
}

/// A rest whose answer changes often on a short range (a sine of the distance) gets no
/// fast path it could not prove; and one that needs no costly call gets none at all.
#[test]
fn no_fast_path_where_none_is_proved_or_worth_it() {
    let wavy = "import math\ndef is_in_constraints_a(x, y, z):\n    d = x * x + y * y\n    return math.sin(40.0 * math.sqrt(d)) > 0.5\n";
    let plain = lower(wavy, false);
    let mut f = plain.predicate.clone();
    if let Some(fp) = add_fast_path(&mut f) {
        check_rest("wavy", &plain.predicate, &f, &fp);
    }
    let cheap = "def is_in_constraints_a(x, y, z):\n    d = x * x + y * y\n    return d < 4.0\n";
    let plain = lower(cheap, false);
    let mut f = plain.predicate.clone();
    assert!(add_fast_path(&mut f).is_none());
    assert_eq!(f, plain.predicate);
}
