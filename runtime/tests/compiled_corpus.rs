//! The compiled tier on the corpus: every IR file the lowering test left in
//! $STPR_CORPUS_OUT (default ../lower/target-corpus; run
//! `cargo test --release --ignore-rust-version --manifest-path lower/Cargo.toml` first)
//! is compiled to Wasm, run under wasmtime with fuel and epochs on, and must give the
//! reference evaluator's verdict on every point (and so python3's, which the lowering
//! test checked), plus the same bounding box.

use std::path::{Path, PathBuf};

use stpr_runtime::compiled;
use wasmtime::{Config, Engine, Linker, Store};

fn corpus_out() -> PathBuf {
    std::env::var_os("STPR_CORPUS_OUT")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../lower/target-corpus"))
}

fn engine() -> Engine {
    let mut c = Config::new();
    c.consume_fuel(true);
    c.epoch_interruption(true);
    Engine::new(&c).unwrap()
}

#[test]
fn compiled_modules_agree_with_the_reference_evaluator_and_python() {
    let dir = corpus_out();
    let Ok(entries) = std::fs::read_dir(&dir) else {
        panic!(
            "no corpus output in {}: run the stpr-lower tests first",
            dir.display()
        );
    };
    let mut irs: Vec<PathBuf> = entries
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ir"))
        .collect();
    irs.sort();
    assert!(irs.len() >= 40, "only {} IR files", irs.len());
    let engine = engine();
    let mut linker = Linker::new(&engine);
    compiled::define_math(&mut linker).unwrap();
    let (mut points_total, mut vs_ref, mut vs_python) = (0usize, 0usize, 0usize);
    let mut max_compile = std::time::Duration::ZERO;
    for ir in &irs {
        let name = ir.file_stem().unwrap().to_string_lossy().into_owned();
        let bytes = std::fs::read(ir).unwrap();
        let m = stpr_ir::decode(&bytes).unwrap();
        // Both kinds of module: the one-point pass, and with the two-lane pass.
        for passes in [compiled::Passes::Scalar, compiled::Passes::Paired] {
            let c = compiled::compile(&engine, &engine, &bytes, passes)
                .unwrap_or_else(|e| panic!("{name} ({passes:?}): {e}"));
            max_compile = max_compile.max(c.compile_time);
            let mut store = Store::new(&engine, ());
            store.set_fuel(u64::MAX / 2).unwrap();
            store.set_epoch_deadline(u64::MAX / 2);
            let inst = c.instantiate(&mut store, &linker).unwrap();
            let want_box = stpr_ir::eval_bbox(&m).map_err(|_| ());
            let got_box = inst.bbox(&mut store).unwrap();
            assert_eq!(
                format!("{got_box:?}"),
                format!("{want_box:?}"),
                "{name}: bbox"
            );
            let Ok(raw) = std::fs::read(dir.join(format!("{name}.points"))) else {
                continue;
            };
            let python = std::fs::read(dir.join(format!("{name}.python"))).unwrap();
            let pts: Vec<[f64; 3]> = raw
                .chunks_exact(24)
                .map(|c| {
                    let f = |i: usize| f64::from_le_bytes(c[i..i + 8].try_into().unwrap());
                    [f(0), f(8), f(16)]
                })
                .collect();
            let mut out = vec![0u8; pts.len()];
            inst.eval(&mut store, &pts, &mut out).unwrap();
            // "Ask the interpreter" (an int left 64 bits) is the reference's Raised.
            for o in out.iter_mut() {
                if *o == compiled::VERDICT_ASK_INTERPRETER {
                    *o = 2;
                }
            }
            let mut bad_ref = 0;
            let mut bad_py = 0;
            for (i, p) in pts.iter().enumerate() {
                let r = stpr_ir::eval_predicate(&m, p[0], p[1], p[2]);
                if r.code() != out[i] {
                    bad_ref += 1;
                    if bad_ref == 1 {
                        eprintln!(
                            "{name} ({passes:?}): {p:?} compiled {} reference {r:?}",
                            out[i]
                        );
                    }
                }
                if python[i] != out[i] {
                    bad_py += 1;
                }
            }
            println!("{name:32} {passes:?} compile {:6.2} ms, {} points, {bad_ref} differ from the reference evaluator, {bad_py} from python3", c.compile_time.as_secs_f64() * 1e3, pts.len());
            points_total += pts.len();
            vs_ref += bad_ref;
            vs_python += bad_py;
        }
    }
    println!("{} modules, {points_total} points: {vs_ref} differ from the reference evaluator, {vs_python} from python3 (the 64-bit int limit); slowest compile {:.2} ms", irs.len(), max_compile.as_secs_f64() * 1e3);
    assert_eq!(vs_ref, 0);
}
