//! Box queries of one predicate, in the sandbox and natively (the same evaluator, for
//! a profiler): `cargo run --release -p stpr-runtime --example interval_hot -- FILE.py`.
use std::time::Instant;

fn main() {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "tests/corpus/paper_fireplace.py".into());
    let src = std::fs::read_to_string(&path).expect("a predicate file");
    let sb = stpr_runtime::Sandbox::new().expect("a sandbox");
    let mut p = sb.load(&src, None).expect("it loads");
    let ir = p.compiled_ir().expect("it compiles").to_vec();
    let b = p.info().bbox.unwrap_or([-1.0, 1.0, -1.0, 1.0, -1.0, 1.0]);
    // Boxes of 1 cm to 1 m around points of the bounding box grown by half.
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut u = || rng.random::<f64>();
    let boxes: Vec<[f64; 6]> = (0..4000)
        .map(|_| {
            let mut q = [0.0; 6];
            for a in 0..3 {
                let (lo, hi) = (b[2 * a], b[2 * a + 1]);
                let c = lo - 0.5 * (hi - lo) + 2.0 * (hi - lo) * u();
                let h = 0.005 + 0.5 * u();
                q[2 * a] = c - h;
                q[2 * a + 1] = c + h;
            }
            q
        })
        .collect();
    let m = stpr_ir::decode(&ir).expect("the IR decodes");
    let prepared = stpr_ir::interval::Prepared::new(m);
    if std::env::var_os("NATIVE_ONLY").is_some() {
        // For a profiler: the native evaluator alone, long enough to sample.
        let mut n = 0usize;
        for _ in 0..200 {
            n += prepared
                .verdicts(
                    boxes.iter().copied(),
                    stpr_ir::interval::ErrorPoints::Forbidden,
                )
                .filter(|v| *v == stpr_ir::interval::BoxVerdict::Allowed)
                .count();
        }
        println!("{n}");
        return;
    }
    for _ in 0..3 {
        let t = Instant::now();
        let e = p.classify_boxes(&boxes);
        let sandboxed = t.elapsed().as_secs_f64() / boxes.len() as f64;
        let t = Instant::now();
        // A batch, as the guest runs it.
        let native_verdicts: Vec<_> = prepared
            .verdicts(
                boxes.iter().copied(),
                stpr_ir::interval::ErrorPoints::Forbidden,
            )
            .collect();
        let agree = native_verdicts
            .iter()
            .zip(&e.verdicts)
            .filter(|(a, b)| a == b)
            .count();
        let native = t.elapsed().as_secs_f64() / boxes.len() as f64;
        println!(
            "sandboxed {:.0} ns/box, native {:.0} ns/box, {agree}/{} agree",
            sandboxed * 1e9,
            native * 1e9,
            boxes.len()
        );
    }
}
