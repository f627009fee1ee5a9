//! Compiled-tier hot loop on the fireplace predicate, for profiling:
//! `cargo run --release --example compiled_hot -- [points] [rounds] [file.py]`.
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(100_000);
    let rounds: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(20);
    let file = args.next().unwrap_or_else(|| {
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../examples/predicates/fireplace.py"
        )
        .into()
    });
    let src = std::fs::read_to_string(file).unwrap();
    let sb = stpr_runtime::Sandbox::new().unwrap();
    let mut p = sb
        .load_with_tier(&src, None, stpr_runtime::Tier::Compiled)
        .unwrap();
    // Uniform in the declared box (as the benchmark draws them), from a fixed LCG.
    let b = p.info().bbox.unwrap_or([-5.0, 5.0, -5.0, 5.0, 0.0, 2.0]);
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut unit = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let pts: Vec<[f64; 3]> = (0..n)
        .map(|_| {
            let mut q = [0.0; 3];
            for (k, v) in q.iter_mut().enumerate() {
                *v = b[2 * k] + (b[2 * k + 1] - b[2 * k]) * unit();
            }
            q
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
    println!("instances made: {}", p.audit().instances);
}
