use std::time::Instant;
fn main() -> anyhow::Result<()> {
    let t = Instant::now();
    let sb = stpr_runtime::Sandbox::new()?;
    println!("sandbox: {:?} {:?}", t.elapsed(), sb.origin());
    let src = std::fs::read_to_string(std::env::args().nth(1).unwrap())?;
    let t = Instant::now();
    let p = sb.load(&src, None);
    println!("load: {:?}", t.elapsed());
    let mut p = match p {
        Ok(p) => p,
        Err(r) => {
            println!("{r}\n{:#?}", r.audit);
            return Ok(());
        }
    };
    println!("{:?}", p.info());
    let n: usize = std::env::var("N")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10000);
    let pts: Vec<[f64; 3]> = (0..n)
        .map(|i| {
            [
                (i % 100) as f64 * 0.05 - 2.0,
                (i / 100) as f64 * 0.05 - 1.0,
                0.0,
            ]
        })
        .collect();
    let t = Instant::now();
    let e = p.evaluate(&pts);
    let dt = t.elapsed();
    println!(
        "eval: {:?} ({:.0} ns/pt) outcome {} msg {:?}",
        dt,
        dt.as_nanos() as f64 / pts.len() as f64,
        e.outcome,
        e.message
    );
    println!(
        "forbidden {} errors {}",
        e.count(|v| *v == stpr_runtime::Verdict::Forbidden),
        e.count(|v| matches!(v, stpr_runtime::Verdict::Error(_)))
    );
    println!("{:#?}", p.audit());
    println!("output: {:?}", p.output());
    Ok(())
}
