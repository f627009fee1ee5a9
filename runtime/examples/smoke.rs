//! Loads a predicate file, evaluates it on a grid of points, prints what it cost.
//! `cargo run --release -p stpr-runtime --example smoke -- PREDICATE.py` (N=points).

use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let file = std::env::args()
        .nth(1)
        .ok_or_else(|| anyhow::anyhow!("usage: smoke PREDICATE.py"))?;
    let t = Instant::now();
    let sandbox = stpr_runtime::Sandbox::new()?;
    println!("sandbox: {:?} ({:?})", t.elapsed(), sandbox.origin());
    let source = std::fs::read_to_string(&file)?;
    let mut predicate = match sandbox.load(&source, None) {
        Ok(p) => p,
        Err(rejected) => {
            println!("{rejected}");
            return Ok(());
        }
    };
    println!("{:?}", predicate.info());
    let n: usize = std::env::var("N")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10_000);
    let points: Vec<[f64; 3]> = (0..n)
        .map(|i| {
            [
                (i % 100) as f64 * 0.05 - 2.0,
                (i / 100) as f64 * 0.05 - 1.0,
                0.0,
            ]
        })
        .collect();
    let t = Instant::now();
    let e = predicate.evaluate(&points);
    let dt = t.elapsed();
    println!(
        "{} points in {dt:?} ({:.0} ns/point), outcome {}",
        n,
        dt.as_nanos() as f64 / n.max(1) as f64,
        e.outcome
    );
    println!("{:#?}", predicate.audit());
    Ok(())
}
