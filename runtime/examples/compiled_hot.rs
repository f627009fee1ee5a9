//! Compiled-tier hot loop on the fireplace predicate, for profiling:
//! `cargo run --release --example compiled_hot -- [points] [rounds]`.
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(100_000);
    let rounds: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(20);
    let src = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../examples/predicates/fireplace.py"
    ))
    .unwrap();
    let sb = stpr_runtime::Sandbox::new().unwrap();
    let mut p = sb
        .load_with_tier(&src, None, stpr_runtime::Tier::Compiled)
        .unwrap();
    let pts: Vec<[f64; 3]> = (0..n)
        .map(|i| {
            [
                (i % 97) as f64 * 0.1 - 4.0,
                (i % 89) as f64 * 0.1 - 4.0,
                (i % 7) as f64 * 0.1,
            ]
        })
        .collect();
    // One point per call: the fixed cost of a call (worker thread, fresh store and
    // instance, audit) on each tier.
    let mut i = sb
        .load_with_tier(&src, None, stpr_runtime::Tier::Interpreted)
        .unwrap();
    for (name, q) in [("compiled", &mut p), ("interpreted", &mut i)] {
        let t = Instant::now();
        for k in 0..200 {
            std::hint::black_box(q.evaluate(&pts[k..k + 1]));
        }
        println!(
            "{name}: {:.1} us per one-point call",
            t.elapsed().as_secs_f64() * 1e6 / 200.0
        );
    }
    for _ in 0..rounds {
        let t = Instant::now();
        let e = p.evaluate(&pts);
        println!(
            "{:.1} ns/point ({} forbidden)",
            t.elapsed().as_secs_f64() * 1e9 / n as f64,
            e.count(|v| *v == stpr_runtime::Verdict::Forbidden)
        );
    }
}
