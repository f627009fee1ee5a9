//! Box queries natively, for a profiler and for checking that a change to the interval
//! evaluator keeps its answers: `cargo run --release -p stpr-ir --example box_eval --
//! DIR [write|check] FILE` evaluates every `DIR/*.ir` (encoded IR, e.g. saved from
//! `Predicate::compiled_ir`) on 20,000 boxes of 0.1 mm to 2 m around its bounding box,
//! prints ns per box, and writes the verdicts to FILE or checks them against it.
use std::time::Instant;

use stpr_ir::interval::{BoxVerdict, ErrorPoints, Prepared};

// splitmix64: boxes that are the same on every machine and build.
use stpr_testkit::rng::SplitMix64 as Rng;

fn main() {
    let mut args = std::env::args().skip(1);
    let dir = args.next().expect("a directory of .ir files");
    let mode = args.next().unwrap_or_default();
    let file = args.next();
    let mut paths: Vec<_> = std::fs::read_dir(&dir)
        .expect("the directory")
        .map(|e| e.expect("an entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "ir"))
        .collect();
    paths.sort();
    let mut all = Vec::new();
    let (mut total_ns, mut total_boxes) = (0.0, 0usize);
    for p in &paths {
        let m = stpr_ir::decode(&std::fs::read(p).expect("the file")).expect("IR");
        let bb = match stpr_ir::eval_bbox(&m) {
            Ok(Some(b)) if b.iter().all(|v| v.is_finite()) => b,
            _ => [-2.0, 2.0, -2.0, 2.0, -2.0, 2.0],
        };
        let prepared = Prepared::new(m);
        let mut rng = Rng(0x5eed);
        let boxes: Vec<[f64; 6]> = (0..20_000)
            .map(|_| {
                let mut q = [0.0; 6];
                for a in 0..3 {
                    let (lo, hi) = (bb[2 * a], bb[2 * a + 1]);
                    let w = (hi - lo).max(0.1);
                    let c = lo - 0.5 * w + 2.0 * w * rng.unit();
                    // Half-sides log-uniform in 0.05 mm .. 1 m; one in eight a point.
                    let h = if rng.unit() < 0.125 {
                        0.0
                    } else {
                        5e-5 * (2e4f64).powf(rng.unit())
                    };
                    q[2 * a] = c - h;
                    q[2 * a + 1] = c + h;
                }
                q
            })
            .collect();
        let t = Instant::now();
        let v: Vec<BoxVerdict> = prepared
            .verdicts(boxes.iter().copied(), ErrorPoints::Forbidden)
            .collect();
        let ns = t.elapsed().as_secs_f64() * 1e9;
        total_ns += ns;
        total_boxes += boxes.len();
        let name = p.file_stem().unwrap().to_string_lossy();
        println!("{name:40} {:8.0} ns/box", ns / boxes.len() as f64);
        all.extend(v.iter().map(|v| match v {
            BoxVerdict::Allowed => b'a',
            BoxVerdict::Forbidden => b'f',
            BoxVerdict::Unknown => b'u',
        }));
    }
    println!(
        "all {:.0} ns/box over {total_boxes} boxes",
        total_ns / total_boxes as f64
    );
    match (mode.as_str(), file) {
        ("write", Some(f)) => std::fs::write(f, &all).expect("written"),
        ("check", Some(f)) => {
            let old = std::fs::read(f).expect("the verdicts");
            let diff = old.iter().zip(&all).filter(|(a, b)| a != b).count();
            println!("{diff} verdicts differ of {}", all.len());
            assert!(old.len() == all.len() && diff == 0, "verdicts changed");
        }
        _ => {}
    }
}
