//! Writes a predicate's compiled module (with the two-lane pass where it has one) as
//! Wasm, its IR, and wasmtime's machine code (an ELF object: `objdump -d`), for
//! reading what the code generator emits. The machine code comes from an engine with
//! the sandbox's main settings (fuel, epochs, optimised for speed, no NaN
//! canonicalisation), not from the sandbox's own engine:
//! `cargo run --release --example dump_compiled -- FILE.py OUT_PREFIX`.
fn main() {
    let mut args = std::env::args().skip(1);
    let file = args.next().expect("a predicate file");
    let out = args.next().unwrap_or_else(|| "/tmp/pred".into());
    let src = std::fs::read_to_string(&file).unwrap();
    let sb = stpr_runtime::Sandbox::new().unwrap();
    let p = sb
        .load_with_tier(&src, None, stpr_runtime::Tier::Compiled)
        .unwrap();
    let ir_bytes = p.compiled_ir().expect("compiled");
    let ir = stpr_ir::decode(ir_bytes).unwrap();
    std::fs::write(format!("{out}.ir"), format!("{:#?}", ir.predicate.body)).unwrap();
    let mut config = wasmtime::Config::new();
    config
        .consume_fuel(true)
        .epoch_interruption(true)
        .cranelift_opt_level(wasmtime::OptLevel::Speed);
    let engine = wasmtime::Engine::new(&config).unwrap();
    // With the two-lane pass where the predicate allows one (what a busy predicate runs).
    let passes = stpr_runtime::compiled::Passes::Paired;
    let c = stpr_runtime::compiled::compile(&engine, &engine, ir_bytes, passes).unwrap();
    let wasm = &c.wasm;
    std::fs::write(format!("{out}.wasm"), wasm).unwrap();
    let m = wasmtime::Module::new(&engine, wasm).unwrap();
    std::fs::write(format!("{out}.cwasm"), m.serialize().unwrap()).unwrap();
}
