//! Median wall time of fresh compiled loads of the fireplace predicate: 80 loads in
//! one warmed-up sandbox, each with a different constant, so that every load validates,
//! lowers and compiles (no kept load, no cached module). For comparing two builds side
//! by side (run their binaries alternately); the planning benches are `stpr-bench`.
//!
//! `cargo run --release -p stpr-runtime --example fresh_loads` (from the repository root)
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let sb = stpr_runtime::Sandbox::new()?;
    sb.warm_up()?;
    let src = std::fs::read_to_string("examples/predicates/fireplace.py")?;
    let (mut wall, mut lower_compile) = (Vec::new(), Vec::new());
    for i in 0..80 {
        let s = src.replace(
            "50.0, 0.5\n",
            &format!("50.0, {:?}\n", 0.5 + i as f64 * 1e-9),
        );
        let t = Instant::now();
        let p = sb.load(&s, None).map_err(|r| anyhow::anyhow!("{r}"))?;
        wall.push(t.elapsed().as_secs_f64() * 1e3);
        let compiled = p
            .compile_time()
            .ok_or_else(|| anyhow::anyhow!("not compiled"))?;
        lower_compile.push(compiled.as_secs_f64() * 1e3);
    }
    wall.sort_by(f64::total_cmp);
    lower_compile.sort_by(f64::total_cmp);
    println!(
        "fresh compiled load {:.3} ms, of which lowering + compiling {:.3} ms (medians of 80)",
        wall[40], lower_compile[40]
    );
    Ok(())
}
