//! stpr-ir → one WebAssembly module per predicate.
//!
//! Layout: imports only the `math` functions the IR calls (host-defined, see
//! [`super::define_math`]) except `exp`, which is emitted inline (the operations of
//! `stpr_ir::exp`, one for one, with its table at [`EXP_TABLE_OFFSET`]); one memory of
//! [`MEMORY_PAGES`] pages, exported as `memory`, holding the points at
//! [`POINTS_OFFSET`] and the verdicts at [`VERDICTS_OFFSET`]; exports
//! `eval(points, n, out) -> errors` (one verdict byte per point, the guest's codes) and
//! `bbox(out) -> status` (0 none, 1 six f64 written at `out`, 2 raised).
//!
//! The generator, by job:
//! - this file: the module's layout (the constants below) and [`generate`], which
//!   assembles the sections;
//! - `emit`: `Gen`, the statement emitter, with `eval`'s loop over the
//!   points and its two-lane pass;
//! - `straight`: statements run as straight code, their verdicts picked by selects;
//! - `expr`: expressions, in one lane or two;
//! - `exp`: the inline `exp`, in one lane or two;
//! - `analysis`: what may run without branches or in two lanes ([`pairable`]), and
//!   the node costs that bound it;
//! - `ops`: the Wasm forms of the IR's operators and the `v128` helpers.

mod analysis;
mod emit;
mod exp;
mod expr;
mod ops;
mod straight;
#[cfg(test)]
mod tests;

pub use analysis::pairable;

use emit::Gen;
use stpr_ir::exp as E;
use stpr_ir::{Fun, Module, Ty};
use wasm_encoder::{
    CodeSection, ConstExpr, DataSection, ExportKind, ExportSection, Function, FunctionSection,
    ImportSection, MemorySection, MemoryType, TypeSection, ValType,
};

/// Pages of the module's own memory (fixed: it never grows).
pub const MEMORY_PAGES: u64 = 4;
/// Most points per `eval` call: 24 bytes of input and 1 of output each fit in memory.
pub const MAX_BATCH: usize = 10_000;
/// Where `eval` reads the points (24 bytes each).
pub const POINTS_OFFSET: u32 = 0;
/// Where `eval` writes one verdict byte per point.
pub const VERDICTS_OFFSET: u32 = (MAX_BATCH * 24) as u32;
/// Where `bbox` writes its six f64.
pub const BBOX_OFFSET: u32 = VERDICTS_OFFSET + MAX_BATCH as u32;
/// Where the inline `exp` finds its table of 2^(j/128) (16 bytes an entry).
pub const EXP_TABLE_OFFSET: u32 = (MEMORY_PAGES as u32) * 65536 - 4096;

const VERDICT_RAISED: i32 = 2;
const VERDICT_NOT_BOOL: i32 = 3;
/// Not a verdict: an int left 64 bits, where Python would go on with a big int. The
/// host asks the interpreted tier about these points (see [`VERDICT_ASK_INTERPRETER`]).
const VERDICT_INT_OVERFLOW: i32 = VERDICT_ASK_INTERPRETER as i32;
/// The byte `eval` writes for a point only the interpreted tier can answer.
pub const VERDICT_ASK_INTERPRETER: u8 = 16;
/// Not a verdict, never written: straight code in front of a guarded rest pushes it
/// where the rest must run (see [`guarded_split`]).
///
/// [`guarded_split`]: analysis::guarded_split
const VERDICT_RUN_REST: i32 = 255;

fn val_type(t: Ty) -> ValType {
    match t {
        Ty::F64 => ValType::F64,
        Ty::I64 => ValType::I64,
        Ty::Bool => ValType::I32,
    }
}

/// The module's bytes. `m` must have passed `stpr_ir::validate`. With `pairs`, a
/// predicate that [`pairable`] accepts also gets the two-lane pass (see `Gen::eval`).
pub fn generate(m: &Module, pairs: bool) -> Vec<u8> {
    // Functions called out of the module; exp is inline.
    let used = m.funs_used();
    let inline_exp = used.contains(&Fun::Exp);
    let funs: Vec<Fun> = used.into_iter().filter(|f| *f != Fun::Exp).collect();
    let mut types = TypeSection::new();
    let mut imports = ImportSection::new();
    for (i, f) in funs.iter().enumerate() {
        let (params, result) = f.signature();
        types
            .ty()
            .function(params.iter().map(|t| val_type(*t)), [val_type(result)]);
        imports.import(
            "math",
            f.import_name(),
            wasm_encoder::EntityType::Function(i as u32),
        );
    }
    let base = funs.len() as u32;
    let (t_eval, t_bbox) = (base, base + 1);
    types.ty().function([ValType::I32; 3], [ValType::I32]);
    types.ty().function([ValType::I32], [ValType::I32]);
    let (f_eval, f_bbox) = (base, base + 1);

    // `eval` first: the fuel bound reads the first code entry (see super::compile).
    let mut functions = FunctionSection::new();
    functions.function(t_eval).function(t_bbox);
    let mut memory = MemorySection::new();
    memory.memory(MemoryType {
        minimum: MEMORY_PAGES,
        maximum: Some(MEMORY_PAGES),
        memory64: false,
        shared: false,
        page_size_log2: None,
    });
    let mut exports = ExportSection::new();
    exports.export("memory", ExportKind::Memory, 0);
    exports.export("eval", ExportKind::Func, f_eval);
    exports.export("bbox", ExportKind::Func, f_bbox);

    let mut code = CodeSection::new();
    code.function(&Gen::eval(
        &m.predicate,
        &funs,
        pairs && pairable(&m.predicate),
    ));
    match &m.bbox {
        Some(b) => code.function(&Gen::function(b, &funs, Kind::BBox)),
        None => {
            let mut f = Function::new([]);
            f.instructions().i32_const(0).end();
            code.function(&f)
        }
    };

    // The inline exp's table, only in modules that call exp: a data segment makes
    // wasmtime build a memory image for the module.
    let mut data = DataSection::new();
    if inline_exp {
        data.active(
            0,
            &ConstExpr::i32_const(EXP_TABLE_OFFSET as i32),
            E::TABLE
                .iter()
                .flat_map(|w| w.to_le_bytes())
                .collect::<Vec<u8>>(),
        );
    }

    let mut module = wasm_encoder::Module::new();
    module
        .section(&types)
        .section(&imports)
        .section(&functions)
        .section(&memory)
        .section(&exports)
        .section(&code)
        .section(&data);
    module.finish()
}

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Predicate,
    BBox,
}

#[derive(Clone, Copy, PartialEq)]
enum Label {
    If,
    Block,
}

/// How many points one pass of the generated code answers: one (scalar Wasm), or two
/// at once in `v128` lanes (f64x2; bools as all-ones/all-zeros 64-bit lanes, verdict
/// codes as i64 lanes), see [`Gen::eval`].
#[derive(Clone, Copy, PartialEq)]
enum Lanes {
    One,
    Two,
}
