//! Sandbox throughput on the paper's fireplace predicate: ns per point over a batch of
//! 10,000 points, plus the fixed cost of one `evaluate` call and of a fresh instance.
//! `cargo run --release -p stpr-runtime --example throughput` (RUNS=, N= to change).
//! Run two builds back to back on an idle machine to compare them: the numbers move
//! by several percent with other load.

use std::time::{Duration, Instant};

const FIREPLACE: &str = include_str!("../../examples/predicates/fireplace.py");

fn env_or(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn main() -> anyhow::Result<()> {
    let n = env_or("N", 10_000);
    let runs = env_or("RUNS", 9);
    let sandbox = stpr_runtime::Sandbox::new()?;
    println!(
        "sandbox ready in {:?} ({:?})",
        sandbox.setup_time(),
        sandbox.origin()
    );

    let fresh: Vec<f64> = (0..200)
        .map(|_| sandbox.time_fresh_instance().map(|d| d.as_secs_f64() * 1e6))
        .collect::<Result<_, _>>()?;
    println!("fresh instance: median {:.1} us", median(fresh));

    let t = Instant::now();
    let mut p = sandbox.load(FIREPLACE, None)?;
    println!("load: {:?}", t.elapsed());

    // The same grid as `stpr bench sandbox`: a 100 x (n/100) sweep of the plane z = 0.
    let points: Vec<[f64; 3]> = (0..n)
        .map(|i| {
            [
                (i % 100) as f64 * 0.05 - 2.0,
                (i / 100) as f64 * 0.05 - 1.0,
                0.0,
            ]
        })
        .collect();
    let mut per_point = Vec::new();
    let mut forbidden = 0;
    for _ in 0..runs {
        let t = Instant::now();
        let e = p.evaluate(&points);
        let dt = t.elapsed();
        assert_eq!(e.outcome, stpr_runtime::Outcome::Ok, "{:?}", e.message);
        forbidden = e.count(|v| *v == stpr_runtime::Verdict::Forbidden);
        per_point.push(dt.as_nanos() as f64 / n as f64);
    }
    let min = per_point.iter().cloned().fold(f64::INFINITY, f64::min);
    println!(
        "{n} points x {runs} runs: median {:.0} ns/point, best {min:.0} ns/point ({forbidden} forbidden)",
        median(per_point)
    );

    // The fixed cost of one call: many one-point batches.
    let calls = 200;
    let mut total = Duration::ZERO;
    for _ in 0..calls {
        let t = Instant::now();
        let e = p.evaluate(&points[..1]);
        total += t.elapsed();
        assert_eq!(e.outcome, stpr_runtime::Outcome::Ok);
    }
    println!(
        "one-point evaluate call: {:.1} us each ({calls} calls)",
        total.as_secs_f64() * 1e6 / calls as f64
    );
    // An empty call runs no guest code: what is left is the worker thread and the
    // bookkeeping around it.
    let t = Instant::now();
    for _ in 0..calls {
        std::hint::black_box(p.evaluate(&[]));
    }
    println!(
        "empty evaluate call: {:.1} us each",
        t.elapsed().as_secs_f64() * 1e6 / calls as f64
    );
    let a = p.audit();
    println!(
        "fuel per point: p50 {} max {}; instances {}",
        a.fuel.p50, a.fuel.max, a.instances
    );
    Ok(())
}
