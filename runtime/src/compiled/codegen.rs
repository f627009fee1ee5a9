//! stpr-ir → one WebAssembly module per predicate.
//!
//! Layout: imports only the `math` functions the IR calls (host-defined, see
//! [`super::define_math`]); one memory of [`MEMORY_PAGES`] pages, exported as `memory`,
//! holding the points at [`POINTS_OFFSET`] and the verdicts at [`VERDICTS_OFFSET`];
//! exports `eval(points, n, out) -> errors` (one verdict byte per point, the guest's
//! codes) and `bbox(out) -> status` (0 none, 1 six f64 written at `out`, 2 raised).

use stpr_ir::{BinOp, Expr, Fun, Func, Module, Ret, Stmt, Ty, UnOp};
use wasm_encoder::{
    BlockType, CodeSection, ExportKind, ExportSection, Function, FunctionSection, ImportSection,
    InstructionSink, MemArg, MemorySection, MemoryType, TypeSection, ValType,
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

const VERDICT_RAISED: i32 = 2;
const VERDICT_NOT_BOOL: i32 = 3;
/// Not a verdict: an int left 64 bits, where Python would go on with a big int. The
/// host asks the interpreted tier about these points (see [`VERDICT_ASK_INTERPRETER`]).
const VERDICT_INT_OVERFLOW: i32 = VERDICT_ASK_INTERPRETER as i32;
/// The byte `eval` writes for a point only the interpreted tier can answer.
pub const VERDICT_ASK_INTERPRETER: u8 = 16;

fn val_type(t: Ty) -> ValType {
    match t {
        Ty::F64 => ValType::F64,
        Ty::I64 => ValType::I64,
        Ty::Bool => ValType::I32,
    }
}

/// The module's bytes. `m` must have passed `stpr_ir::validate`.
pub fn generate(m: &Module) -> Vec<u8> {
    let funs = m.funs_used();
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
    let (t_pred, t_bbox, t_eval) = (base, base + 1, base + 2);
    types.ty().function([ValType::F64; 3], [ValType::I32]);
    types.ty().function([ValType::I32], [ValType::I32]);
    types.ty().function([ValType::I32; 3], [ValType::I32]);
    let (f_pred, f_bbox, f_eval) = (base, base + 1, base + 2);

    let mut functions = FunctionSection::new();
    functions.function(t_pred).function(t_bbox).function(t_eval);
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
    code.function(&Gen::function(&m.predicate, &funs, Kind::Predicate));
    match &m.bbox {
        Some(b) => code.function(&Gen::function(b, &funs, Kind::BBox)),
        None => {
            let mut f = Function::new([]);
            f.instructions().i32_const(0).end();
            code.function(&f)
        }
    };
    code.function(&eval_loop(f_pred));

    let mut module = wasm_encoder::Module::new();
    module
        .section(&types)
        .section(&imports)
        .section(&functions)
        .section(&memory)
        .section(&exports)
        .section(&code);
    module.finish()
}

/// `eval(points, n, out)`: calls the predicate per point, writes verdict bytes, counts
/// the errors (verdicts 2 and 3).
fn eval_loop(f_pred: u32) -> Function {
    let (points, n, out, i, errs, v, addr) = (0, 1, 2, 3, 4, 5, 6);
    let mut f = Function::new([(4, ValType::I32)]);
    let mem = |offset: u64| MemArg {
        offset,
        align: 3,
        memory_index: 0,
    };
    let mut s = f.instructions();
    s.block(BlockType::Empty).loop_(BlockType::Empty);
    s.local_get(i).local_get(n).i32_ge_u().br_if(1);
    s.local_get(points)
        .local_get(i)
        .i32_const(24)
        .i32_mul()
        .i32_add()
        .local_tee(addr);
    s.f64_load(mem(0))
        .local_get(addr)
        .f64_load(mem(8))
        .local_get(addr)
        .f64_load(mem(16));
    s.call(f_pred).local_set(v);
    s.local_get(out)
        .local_get(i)
        .i32_add()
        .local_get(v)
        .i32_store8(MemArg {
            offset: 0,
            align: 0,
            memory_index: 0,
        });
    s.local_get(errs)
        .local_get(v)
        .i32_const(VERDICT_RAISED)
        .i32_ge_u()
        .i32_add()
        .local_set(errs);
    s.local_get(i).i32_const(1).i32_add().local_set(i).br(0);
    s.end().end();
    s.local_get(errs).end();
    f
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

struct Gen<'a> {
    funs: &'a [Fun],
    kind: Kind,
    /// Wasm local of IR slot 0 (the bbox function has its `out` pointer first).
    base: u32,
    labels: Vec<Label>,
    /// Scratch locals appended after the IR's, by type.
    scratch: Vec<ValType>,
    first_scratch: u32,
}

impl<'a> Gen<'a> {
    fn function(func: &Func, funs: &'a [Fun], kind: Kind) -> Function {
        let base = if kind == Kind::BBox { 1 } else { 0 };
        let n_locals = base + func.locals.len() as u32;
        let mut g = Gen {
            funs,
            kind,
            base,
            labels: Vec::new(),
            scratch: Vec::new(),
            first_scratch: n_locals,
        };
        // Generate into a buffer first: scratch locals are only known afterwards.
        let mut body = Function::new([]);
        {
            let mut s = body.instructions();
            g.stmts(&mut s, &func.body);
            s.i32_const(if kind == Kind::Predicate {
                VERDICT_NOT_BOOL
            } else {
                VERDICT_RAISED
            });
        }
        let declared: Vec<ValType> = func.locals[func.params as usize..]
            .iter()
            .map(|t| val_type(*t))
            .chain(g.scratch.iter().copied())
            .collect();
        let mut f = Function::new_with_locals_types(declared);
        f.raw(body.into_raw_body().into_iter().skip(1));
        f.instructions().end();
        f
    }

    fn scratch(&mut self, t: ValType) -> u32 {
        self.scratch.push(t);
        self.first_scratch + self.scratch.len() as u32 - 1
    }

    fn stmts(&mut self, s: &mut InstructionSink, body: &[Stmt]) {
        for st in body {
            match st {
                Stmt::Set(slot, e) => {
                    self.expr(s, e);
                    s.local_set(self.base + *slot as u32);
                }
                Stmt::If(c, a, b) => {
                    self.expr(s, c);
                    s.if_(BlockType::Empty);
                    self.labels.push(Label::If);
                    self.stmts(s, a);
                    if !b.is_empty() {
                        s.else_();
                        self.stmts(s, b);
                    }
                    self.labels.pop();
                    s.end();
                }
                Stmt::Block(b) => {
                    s.block(BlockType::Empty);
                    self.labels.push(Label::Block);
                    self.stmts(s, b);
                    self.labels.pop();
                    s.end();
                }
                Stmt::Exit(n) => s.br(self.exit_depth(*n)).drop_nothing(),
                Stmt::Return(r) => self.ret(s, r),
            }
        }
    }

    /// Wasm branch depth of the n-th enclosing IR block (ifs are labels too in Wasm).
    fn exit_depth(&self, n: u32) -> u32 {
        let mut seen = 0;
        for (depth, l) in self.labels.iter().rev().enumerate() {
            if *l == Label::Block {
                if seen == n {
                    return depth as u32;
                }
                seen += 1;
            }
        }
        0 // unreachable for validated IR
    }

    fn ret(&mut self, s: &mut InstructionSink, r: &Ret) {
        match (r, self.kind) {
            (Ret::Value(es), Kind::Predicate) => {
                // true (1) is Forbidden, false (0) Allowed: the verdict codes.
                self.expr(s, &es[0]);
            }
            (Ret::Value(es), Kind::BBox) => {
                for (i, e) in es.iter().enumerate() {
                    s.local_get(0);
                    self.expr(s, e);
                    s.f64_store(MemArg {
                        offset: 8 * i as u64,
                        align: 3,
                        memory_index: 0,
                    });
                }
                s.i32_const(1);
            }
            (Ret::NotBool, _) => {
                s.i32_const(VERDICT_NOT_BOOL);
            }
            (Ret::Raise(stpr_ir::ErrKind::IntOverflow), Kind::Predicate) => {
                s.i32_const(VERDICT_INT_OVERFLOW);
            }
            (Ret::Raise(_), _) => {
                s.i32_const(VERDICT_RAISED);
            }
        }
        s.return_();
    }

    fn expr(&mut self, s: &mut InstructionSink, e: &Expr) {
        match e {
            Expr::F(v) => {
                s.f64_const((*v).into());
            }
            Expr::I(v) => {
                s.i64_const(*v);
            }
            Expr::B(b) => {
                s.i32_const(*b as i32);
            }
            Expr::Local(l) => {
                s.local_get(self.base + *l as u32);
            }
            Expr::Un(op, a) => self.unop(s, *op, a),
            Expr::Bin(op, a, b) => {
                self.expr(s, a);
                self.expr(s, b);
                binop(s, *op);
            }
            // libm's pow returns x * x for y == 2 (after its 1 and NaN cases, which
            // x * x gives too): the same value without the call.
            Expr::Call(Fun::Pow, args)
                if args.len() == 2
                    && matches!(args[1], Expr::F(y) if y.to_bits() == 2f64.to_bits()) =>
            {
                let t = self.scratch(ValType::F64);
                self.expr(s, &args[0]);
                s.local_tee(t).local_get(t).f64_mul();
            }
            Expr::Call(f, args) => {
                for a in args {
                    self.expr(s, a);
                }
                let idx = self.funs.iter().position(|g| g == f).unwrap_or(0);
                s.call(idx as u32);
            }
            Expr::Select(c, a, b) => {
                self.expr(s, a);
                self.expr(s, b);
                self.expr(s, c);
                s.select();
            }
        }
    }

    fn unop(&mut self, s: &mut InstructionSink, op: UnOp, a: &Expr) {
        if op == UnOp::INeg {
            s.i64_const(0);
            self.expr(s, a);
            s.i64_sub();
            return;
        }
        self.expr(s, a);
        match op {
            UnOp::FNeg => s.f64_neg(),
            UnOp::FAbs => s.f64_abs(),
            UnOp::FSqrt => s.f64_sqrt(),
            UnOp::FFloor => s.f64_floor(),
            UnOp::FCeil => s.f64_ceil(),
            UnOp::FTrunc => s.f64_trunc(),
            UnOp::FNearest => s.f64_nearest(),
            UnOp::FIsNan => {
                let t = self.scratch(ValType::F64);
                s.local_tee(t).local_get(t).f64_ne()
            }
            UnOp::FIsInf => s.f64_abs().f64_const(f64::INFINITY.into()).f64_eq(),
            UnOp::FIsFinite => s.f64_abs().f64_const(f64::INFINITY.into()).f64_lt(),
            UnOp::IToF => s.f64_convert_i64_s(),
            // Saturating: never traps; the lowering checked the range before.
            UnOp::FToI => s.i64_trunc_sat_f64_s(),
            UnOp::IAbs => {
                let t = self.scratch(ValType::I64);
                s.local_set(t)
                    .i64_const(0)
                    .local_get(t)
                    .i64_sub()
                    .local_get(t);
                s.local_get(t).i64_const(0).i64_lt_s().select()
            }
            UnOp::BToI => s.i64_extend_i32_u(),
            UnOp::Not => s.i32_eqz(),
            UnOp::INeg => s,
        };
    }
}

fn binop(s: &mut InstructionSink, op: BinOp) {
    use BinOp::*;
    match op {
        FAdd => s.f64_add(),
        FSub => s.f64_sub(),
        FMul => s.f64_mul(),
        FDiv => s.f64_div(),
        FCopysign => s.f64_copysign(),
        FEq => s.f64_eq(),
        FNe => s.f64_ne(),
        FLt => s.f64_lt(),
        FLe => s.f64_le(),
        FGt => s.f64_gt(),
        FGe => s.f64_ge(),
        IAdd => s.i64_add(),
        ISub => s.i64_sub(),
        IMul => s.i64_mul(),
        IEq => s.i64_eq(),
        INe => s.i64_ne(),
        ILt => s.i64_lt_s(),
        ILe => s.i64_le_s(),
        IGt => s.i64_gt_s(),
        IGe => s.i64_ge_s(),
        BAnd => s.i32_and(),
        BOr => s.i32_or(),
        BEq => s.i32_eq(),
    };
}

trait DropNothing {
    fn drop_nothing(&mut self);
}
impl DropNothing for InstructionSink<'_> {
    fn drop_nothing(&mut self) {}
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Calls in the predicate function (the first code entry).
    fn calls_in_predicate(wasm: &[u8]) -> usize {
        use wasmparser::{Operator, Parser, Payload};
        for p in Parser::new(0).parse_all(wasm) {
            if let Payload::CodeSectionEntry(body) = p.unwrap() {
                let mut ops = body.get_operators_reader().unwrap();
                let mut n = 0;
                while !ops.eof() {
                    n += matches!(ops.read().unwrap(), Operator::Call { .. }) as usize;
                }
                return n;
            }
        }
        0
    }

    #[test]
    fn squaring_is_a_multiply_and_other_powers_call_pow() {
        let pred = |y: f64| Module {
            object: "o".into(),
            predicate: Func {
                params: 3,
                locals: vec![Ty::F64; 3],
                body: vec![Stmt::Return(Ret::Value(vec![Expr::Bin(
                    BinOp::FGt,
                    Box::new(Expr::Call(Fun::Pow, vec![Expr::Local(0), Expr::F(y)])),
                    Box::new(Expr::F(1.0)),
                )]))],
            },
            bbox: None,
        };
        assert_eq!(calls_in_predicate(&generate(&pred(2.0))), 0);
        assert_eq!(calls_in_predicate(&generate(&pred(3.0))), 1);
        // The equality the shortcut rests on, at the awkward values.
        for x in [
            0.0,
            -0.0,
            1.0,
            -1.0,
            1e200,
            -1e-200,
            5e-324,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1.1,
            -3.7,
        ] {
            assert_eq!(
                stpr_ir::mathlib::pow(x, 2.0).to_bits(),
                (x * x).to_bits(),
                "{x}"
            );
        }
        assert!(stpr_ir::mathlib::pow(f64::NAN, 2.0).is_nan());
    }
}
