//! The compiled tier: a predicate lowered to stpr-ir (by the guest's lowering, from the
//! same AST RustPython runs) becomes a small Wasm module of straight f64 code, run
//! under the same Engine (fuel, epochs) as the interpreted guest, ~100x faster.
//!
//! Trust: the IR bytes are untrusted (they come out of the guest). They are decoded
//! (never panics), validated (sizes, depth, slots, types), turned into Wasm, and the
//! Wasm is validated by wasmparser before wasmtime compiles it. The module imports
//! only pure `math` functions and has its own 256 KiB memory.

pub mod codegen;

use std::time::{Duration, Instant};

use stpr_ir::mathlib;
use wasmtime::{Engine, Linker, Memory, Module, Store, TypedFunc};

pub use codegen::{MAX_BATCH, POINTS_OFFSET, VERDICTS_OFFSET, VERDICT_ASK_INTERPRETER};

/// Why IR bytes did not become a module.
#[derive(Debug, thiserror::Error)]
pub enum CompileError {
    /// The bytes are not an encoded IR module.
    #[error(transparent)]
    Decode(#[from] stpr_ir::DecodeError),
    /// The IR decoded but is too large, too deep or ill-typed.
    #[error(transparent)]
    Invalid(#[from] stpr_ir::ValidateError),
    /// Our own codegen emitted invalid Wasm.
    #[error("generated Wasm failed validation (a codegen bug): {0}")]
    Wasm(String),
    /// Cranelift refused the module.
    #[error("wasmtime could not compile the module: {0}")]
    Engine(String),
    /// The module is larger than a load's compile may be (a compile cannot be
    /// interrupted, and Cranelift's time grows with the size of the one function).
    #[error("the predicate's code has {operators} Wasm operators, over the compile cap of {cap} (what the load's time left can pay for)")]
    TooLarge {
        /// Operators of the point loop.
        operators: u64,
        /// The most this compile could take.
        cap: u64,
    },
}

/// Most bytes of encoded IR the host accepts (checked before decoding).
pub const MAX_IR_BYTES: usize = 4 << 20;

/// Most operators the point loop may have for Cranelift to compile it; larger
/// predicates run on the interpreter.
pub const MAX_COMPILED_OPERATORS: u64 = 40_000;

/// What a load budgets for compiling one operator: Cranelift took 15-20 us per operator
/// of `exp`-heavy straight-line code on a loaded 2-core machine (so the cap's compile
/// is about a second at worst).
pub const COMPILE_NANOS_PER_OPERATOR: u64 = 40_000;

/// A predicate compiled for one Engine.
pub struct CompiledPredicate {
    /// The `<obj>` of `is_in_constraints_<obj>`.
    pub object: String,
    /// The generated module.
    pub wasm: Vec<u8>,
    module: Module,
    /// Decode + validate + codegen + wasmparser + Cranelift.
    pub compile_time: Duration,
    /// Most fuel one point can use: `eval` is one loop over the points around the
    /// inlined predicate, which is straight-line code (the IR has no loops or calls
    /// other than `math` imports, whose host code uses no fuel), so one iteration
    /// executes each of the function's operators at most once.
    pub point_fuel_bound: u64,
    /// sha256 of the IR bytes (with the passes, the in-memory cache's key).
    pub ir_sha256: [u8; 32],
    /// The IR bytes (decoded and validated): the interval evaluator gets them too.
    pub ir: Vec<u8>,
    /// Compiled for the engine that canonicalises NaNs: the module could observe a
    /// NaN's sign ([`observes_nan_bits`]).
    pub canonical_nans: bool,
    /// The predicate allows a two-lane pass ([`Passes::Paired`]).
    pub pairable: bool,
    /// This module has one.
    pub paired: bool,
}

/// Whether a NaN's sign or payload could change what the module answers. The IR has
/// no bit casts; comparisons, `select`, the math functions and the float-to-int
/// conversion (checked for NaN first) see only whether a value is NaN. The one
/// operation that reads a sign bit is `copysign`'s second operand, whose NaN signs
/// differ between CPUs unless the engine canonicalises them.
pub fn observes_nan_bits(m: &stpr_ir::Module) -> bool {
    let mut seen = false;
    for f in std::iter::once(&m.predicate).chain(m.bbox.as_ref()) {
        stpr_ir::visit_stmts(&f.body, &mut |e| {
            seen |= matches!(e, stpr_ir::Expr::Bin(stpr_ir::BinOp::FCopysign, ..));
        });
    }
    seen
}

/// Which loops a compiled module has: the one-point pass only, or also the two-lane
/// pass where the predicate allows it (see `codegen::pairable`): faster per point
/// (1.3-1.5x on the fireplace), but about a load's worth more Cranelift time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Passes {
    /// One point per loop iteration.
    Scalar,
    /// Two points per iteration while two are left, where the predicate allows it.
    Paired,
}

/// IR bytes → a compiled module, for `canonical` or, when it cannot observe a NaN's
/// bits, for `fast` (the same engine configuration without NaN canonicalisation).
/// The bytes are untrusted: size-capped, decoded, validated, and the Wasm validated
/// again before Cranelift sees it.
pub fn compile(
    canonical: &Engine,
    fast: &Engine,
    ir: &[u8],
    passes: Passes,
) -> Result<CompiledPredicate, CompileError> {
    compile_within(canonical, fast, ir, passes, MAX_COMPILED_OPERATORS)
}

/// [`compile`] of a module whose point loop has at most `max_operators` operators
/// (checked before Cranelift runs: the cost of a compile is bounded before it starts).
pub fn compile_within(
    canonical: &Engine,
    fast: &Engine,
    ir: &[u8],
    passes: Passes,
    max_operators: u64,
) -> Result<CompiledPredicate, CompileError> {
    use sha2::Digest;
    let t0 = Instant::now();
    if ir.len() > MAX_IR_BYTES {
        return Err(CompileError::Invalid(stpr_ir::ValidateError {
            func: "module",
            what: format!("{} bytes of IR (the cap is {MAX_IR_BYTES})", ir.len()),
        }));
    }
    let mut m = stpr_ir::decode(ir)?;
    stpr_ir::validate(&m, &stpr_ir::Limits::default())?;
    stpr_ir::prune::prune(&mut m.predicate);
    let pairable = codegen::pairable(&m.predicate);
    let wasm = codegen::generate(&m, passes == Passes::Paired);
    wasmparser::Validator::new()
        .validate_all(&wasm)
        .map_err(|e| CompileError::Wasm(e.to_string()))?;
    let point_fuel_bound = eval_operators(&wasm).map_err(CompileError::Wasm)?;
    let cap = max_operators.min(MAX_COMPILED_OPERATORS);
    if point_fuel_bound > cap {
        return Err(CompileError::TooLarge {
            operators: point_fuel_bound,
            cap,
        });
    }
    let canonical_nans = observes_nan_bits(&m);
    let engine = if canonical_nans { canonical } else { fast };
    let module = Module::new(engine, &wasm).map_err(|e| CompileError::Engine(e.to_string()))?;
    crate::sandbox::build_memory_image(&module).map_err(|e| CompileError::Engine(e.to_string()))?;
    Ok(CompiledPredicate {
        object: m.object,
        wasm,
        module,
        compile_time: t0.elapsed(),
        point_fuel_bound,
        ir_sha256: sha2::Sha256::digest(ir).into(),
        ir: ir.to_vec(),
        canonical_nans,
        pairable,
        paired: passes == Passes::Paired && pairable,
    })
}

/// Operators in `eval` (the first code entry, see codegen), counted by wasmparser in
/// the emitted bytes, and a check that its one loop (over the points) is the only one.
fn eval_operators(wasm: &[u8]) -> Result<u64, String> {
    use wasmparser::{Operator, Parser, Payload};
    for payload in Parser::new(0).parse_all(wasm) {
        if let Payload::CodeSectionEntry(body) = payload.map_err(|e| e.to_string())? {
            let mut ops = body.get_operators_reader().map_err(|e| e.to_string())?;
            let (mut n, mut loops) = (0u64, 0);
            while !ops.eof() {
                if let Operator::Loop { .. } = ops.read().map_err(|e| e.to_string())? {
                    loops += 1;
                }
                n += 1;
            }
            if loops != 1 {
                return Err(format!(
                    "eval has {loops} loops, not the one over the points: its fuel per point is not bounded"
                ));
            }
            return Ok(n);
        }
    }
    Err("the module has no eval function".into())
}

/// Defines the `math` imports every compiled module may ask for: the same functions
/// (stpr_ir::mathlib) the reference evaluator uses, so results match to the bit.
pub fn define_math<T: 'static>(linker: &mut Linker<T>) -> wasmtime::Result<()> {
    use stpr_ir::Fun;
    let m = "math";
    for f in Fun::ALL {
        let name = f.import_name();
        match f {
            Fun::Atan2
            | Fun::Pow
            | Fun::Fmod
            | Fun::Hypot
            | Fun::Norm2
            | Fun::PyMod
            | Fun::PyFloorDiv => {
                linker.func_wrap(m, name, move |a: f64, b: f64| mathlib::call_f(f, &[a, b]))?;
            }
            Fun::Norm3 => {
                linker.func_wrap(m, name, |a: f64, b: f64, c: f64| mathlib::norm(&[a, b, c]))?;
            }
            Fun::Norm4 => {
                linker.func_wrap(m, name, |a: f64, b: f64, c: f64, d: f64| {
                    mathlib::norm(&[a, b, c, d])
                })?;
            }
            Fun::IFloorDiv | Fun::IMod => {
                linker.func_wrap(m, name, move |a: i64, b: i64| {
                    match stpr_ir::eval::call(f, &[stpr_ir::Val::I(a), stpr_ir::Val::I(b)]) {
                        stpr_ir::Val::I(v) => v,
                        _ => 0,
                    }
                })?;
            }
            Fun::IAddOv | Fun::ISubOv | Fun::IMulOv | Fun::IDivOv => {
                linker.func_wrap(m, name, move |a: i64, b: i64| {
                    matches!(
                        stpr_ir::eval::call(f, &[stpr_ir::Val::I(a), stpr_ir::Val::I(b)]),
                        stpr_ir::Val::B(true)
                    ) as i32
                })?;
            }
            Fun::ICmpF => {
                linker.func_wrap(m, name, |a: i64, b: f64| mathlib::i_cmp_f(a, b))?;
            }
            _ => {
                linker.func_wrap(m, name, move |a: f64| mathlib::call_f(f, &[a]))?;
            }
        }
    }
    Ok(())
}

/// The points as the module reads them: little-endian f64 triples. On a
/// little-endian host that is their own memory, copied at once.
fn write_points(dst: &mut [u8], points: &[[f64; 3]]) {
    if cfg!(target_endian = "little") {
        dst.copy_from_slice(bytemuck::cast_slice(points));
    } else {
        for (d, p) in dst.chunks_exact_mut(24).zip(points) {
            for (b, v) in d.chunks_exact_mut(8).zip(p) {
                b.copy_from_slice(&v.to_le_bytes());
            }
        }
    }
}

/// One instance of a compiled predicate in a store.
pub struct CompiledInstance {
    memory: Memory,
    eval: TypedFunc<(u32, u32, u32), u32>,
    bbox: TypedFunc<u32, i32>,
}

impl CompiledPredicate {
    /// A new instance in `store`, its imports taken from `linker` (see [`define_math`]).
    pub fn instantiate<T: 'static>(
        &self,
        store: &mut Store<T>,
        linker: &Linker<T>,
    ) -> wasmtime::Result<CompiledInstance> {
        let instance = linker.instantiate(&mut *store, &self.module)?;
        let memory = instance
            .get_memory(&mut *store, "memory")
            .ok_or_else(|| wasmtime::format_err!("no memory export"))?;
        Ok(CompiledInstance {
            memory,
            eval: instance.get_typed_func(&mut *store, "eval")?,
            bbox: instance.get_typed_func(&mut *store, "bbox")?,
        })
    }
}

impl CompiledInstance {
    /// Verdict bytes for `points` (codes as the guest's: 0 allowed, 1 forbidden, 2
    /// raised, 3 not a bool; and [`VERDICT_ASK_INTERPRETER`] where an int left 64
    /// bits), in batches of [`MAX_BATCH`]. Returns the count of codes >= 2.
    /// A trap (fuel, deadline) ends the call; the instance must then be dropped. The
    /// verdict bytes of the points before the trap are in `out` even then, and the
    /// others are 0xFF (never a verdict code): that is how far the call got.
    pub fn eval<T>(
        &self,
        store: &mut Store<T>,
        points: &[[f64; 3]],
        out: &mut [u8],
    ) -> wasmtime::Result<u32> {
        let mut errors = 0;
        out.fill(0xFF);
        for (chunk, outs) in points.chunks(MAX_BATCH).zip(out.chunks_mut(MAX_BATCH)) {
            let mem = self.memory.data_mut(&mut *store);
            let dst = &mut mem[POINTS_OFFSET as usize..POINTS_OFFSET as usize + 24 * chunk.len()];
            write_points(dst, chunk);
            mem[VERDICTS_OFFSET as usize..VERDICTS_OFFSET as usize + chunk.len()].fill(0xFF);
            let r = self.eval.call(
                &mut *store,
                (POINTS_OFFSET, chunk.len() as u32, VERDICTS_OFFSET),
            );
            let mem = self.memory.data(&*store);
            outs.copy_from_slice(
                &mem[VERDICTS_OFFSET as usize..VERDICTS_OFFSET as usize + chunk.len()],
            );
            errors += r?;
        }
        Ok(errors)
    }

    /// `Ok(None)`: no bounding-box function; `Err` when it raised. The six values are
    /// not yet checked for finiteness and order (the caller does, as for the guest).
    pub fn bbox<T>(&self, store: &mut Store<T>) -> wasmtime::Result<Result<Option<[f64; 6]>, ()>> {
        let status = self.bbox.call(&mut *store, codegen::BBOX_OFFSET)?;
        Ok(match status {
            0 => Ok(None),
            1 => {
                let mem = self.memory.data(&*store);
                let mut out = [0.0; 6];
                for (i, o) in out.iter_mut().enumerate() {
                    let at = codegen::BBOX_OFFSET as usize + 8 * i;
                    let mut b = [0u8; 8];
                    b.copy_from_slice(&mem[at..at + 8]);
                    *o = f64::from_le_bytes(b);
                }
                Ok(Some(out))
            }
            _ => Err(()),
        })
    }
}
