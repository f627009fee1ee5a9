//! ns/point of a compiled predicate under wasmtime with fuel and epochs on.
//!     cargo run --release -p stpr-runtime --example compiled_bench -- lower/target-corpus/example_fireplace.ir
use std::time::Instant;

use stpr_runtime::compiled;
use wasmtime::{Config, Engine, Linker, Store};

fn main() {
    let path = std::env::args()
        .nth(1)
        .expect("usage: compiled_bench FILE.ir");
    let bytes = std::fs::read(&path).unwrap();
    let mut config = Config::new();
    config.consume_fuel(true);
    config.epoch_interruption(true);
    let engine = Engine::new(&config).unwrap();
    let mut linker = Linker::new(&engine);
    compiled::define_math(&mut linker).unwrap();
    let mut times = Vec::new();
    let mut c = None;
    for _ in 0..20 {
        let t = compiled::compile(&engine, &engine, &bytes, compiled::Passes::Paired).unwrap();
        times.push(t.compile_time);
        c = Some(t);
    }
    times.sort();
    let c = c.unwrap();
    println!(
        "compile (decode+validate+codegen+wasmparser+cranelift): median {:.3} ms, wasm {} bytes",
        times[10].as_secs_f64() * 1e3,
        c.wasm.len()
    );
    let mut store = Store::new(&engine, ());
    store.set_fuel(u64::MAX / 2).unwrap();
    store.set_epoch_deadline(u64::MAX / 2);
    let inst = c.instantiate(&mut store, &linker).unwrap();
    let mut rng = stpr_testkit::rng::Rng(0x12345678);
    let mut rnd = || rng.unit() * 12.0 - 6.0;
    let pts: Vec<[f64; 3]> = (0..compiled::MAX_BATCH)
        .map(|_| [rnd(), rnd(), rnd()])
        .collect();
    let mut out = vec![0u8; pts.len()];
    inst.eval(&mut store, &pts, &mut out).unwrap();
    let fuel0 = store.get_fuel().unwrap();
    let rounds = 200;
    let t = Instant::now();
    for _ in 0..rounds {
        inst.eval(&mut store, &pts, &mut out).unwrap();
    }
    let ns = t.elapsed().as_secs_f64() * 1e9 / (rounds * pts.len()) as f64;
    let fuel = (fuel0 - store.get_fuel().unwrap()) as f64 / (rounds * pts.len()) as f64;
    println!(
        "{ns:.1} ns/point, {fuel:.0} fuel/point ({} points x {rounds})",
        pts.len()
    );
}
